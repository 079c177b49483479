"""``SimConfig``: the static settings of a run (rates, delay, duration, logging, limits)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadctl.actuators.mixer import DEFAULT_PRIORITY, PRIORITIES
from quadctl.core.errors import QuadctlError
from quadctl.references.feedforward import MODES as FEEDFORWARD


class SimError(QuadctlError):
    """Impossible simulation settings."""


def _ratio(a: float, b: float, what: str) -> int:
    r = a / b
    n = round(r)
    if n < 1 or abs(r - n) > 1e-9 * max(1.0, r):
        raise SimError(f"{what} must be a positive integer multiple of the physics step ({b} s), got {a} s")
    return int(n)


PRECISIONS = ("float64", "float32")
"""Accepted values of :attr:`SimConfig.precision`."""

DEFAULT_LOG_DT = 0.005
"""Default logging period [s]: 200 Hz, what a plot needs; the step runs at the physics rate."""


@dataclass(frozen=True)
class SimConfig:
    """Static settings of a run; hashable, so a compiled rollout is reused per config."""

    duration: float = 10.0
    """Simulated time [s]."""
    dt: float = 1e-3
    """Physics (RK4) step [s]; 1 kHz by default."""
    control_dt: float | None = None
    """Controller period [s] (zero-order hold); default ``dt``."""
    sensor_delay: float = 0.01
    """Transport delay from plant to controller [s] (thesis 4.1.1); a multiple of ``dt``."""
    max_sensor_delay: float | None = None
    """Capacity of the delay line [s] for runs whose delay is drawn or spikes
    (``Perturbation``); default ``sensor_delay``. A multiple of ``dt``."""
    log_dt: float | None = None
    """Logging period [s] (decimation), a multiple of the controller period. Default
    (None): :data:`DEFAULT_LOG_DT` (200 Hz) rounded to a whole number of controller
    periods (every update when the controller is slower). Every controller update:
    ``log_dt = control_dt`` (or ``dt``)."""
    attitude_only: bool = False
    """Fly the attitude loop alone, thrust equal to the weight (thesis 4.2.1)."""
    impact_speed: float = 1.0
    """Downward speed at ground contact above which the run is flagged HIT_GROUND [m/s]."""
    max_rate: float = 200.0
    """|omega_B| beyond which the run is flagged DIVERGED [rad/s]."""
    max_speed: float = 200.0
    """|vel_E| beyond which the run is flagged DIVERGED [m/s]."""
    max_distance: float = 1.0e4
    """|pos_E| beyond which the run is flagged DIVERGED [m]."""
    mixer_priority: str = DEFAULT_PRIORITY
    """Saturation priority of the mixer: "attitude" (default: roll/pitch, then thrust, then
    yaw, as flight stacks do) or "thrust" (thrust, then roll/pitch, then yaw); see
    ``quadctl.actuators.mixer``."""
    feedforward: str = "rate+acc"
    """Which derivatives of the reference the controller is given (:data:`FEEDFORWARD`):
    "rate+acc" (all: velocity and acceleration, jerk and snap, the attitude set-point's
    rate and acceleration), "rate" (first derivatives only: the second and higher are
    zeroed, as the thesis does on its sines, 3.2.1) or "none" (every derivative zeroed:
    the laws see a reference that is constant at each instant, which reproduces the
    thesis's 0.2 s lag on the 2 rad/s sines). See :func:`quadctl.references.feedforward`."""

    precision: str = "float64"
    """Floating-point precision of the rollout: "float64" (default, the reference) or
    "float32" (about twice the batch throughput; every input is cast to float32 on entry,
    whatever the caller's JAX mode; its accuracy against float64 is in docs/benchmarks.md)."""

    def __post_init__(self) -> None:
        for name in ("duration", "dt", "impact_speed", "max_rate", "max_speed", "max_distance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise SimError(f"'{name}' must be a positive finite number, got {v!r}")
        if self.mixer_priority not in PRIORITIES:
            raise SimError(f"'mixer_priority' must be one of {PRIORITIES}, got {self.mixer_priority!r}")
        if self.feedforward not in FEEDFORWARD:
            raise SimError(f"'feedforward' must be one of {FEEDFORWARD}, got {self.feedforward!r}")
        if self.precision not in PRECISIONS:
            raise SimError(f"'precision' must be one of {PRECISIONS}, got {self.precision!r}")
        if not (math.isfinite(self.sensor_delay) and self.sensor_delay >= 0):
            raise SimError(f"'sensor_delay' must be >= 0, got {self.sensor_delay!r}")
        # trigger the ratio checks early, with clear messages
        _ = self.substeps, self.delay_steps, self.delay_buffer_steps, self.log_every, self.n_log

    @property
    def control_period(self) -> float:
        """Controller period [s]."""
        return self.dt if self.control_dt is None else self.control_dt

    @property
    def substeps(self) -> int:
        """Physics steps per controller update."""
        return _ratio(self.control_period, self.dt, "control_dt")

    @property
    def delay_steps(self) -> int:
        """Sensor delay in physics steps (exact)."""
        if self.sensor_delay == 0:
            return 0
        return _ratio(self.sensor_delay, self.dt, "sensor_delay")

    @property
    def delay_buffer_steps(self) -> int:
        """Length of the delay line in physics steps: the largest delay a run can have."""
        if self.max_sensor_delay is None:
            return self.delay_steps
        if not (math.isfinite(self.max_sensor_delay) and self.max_sensor_delay >= 0):
            raise SimError(f"'max_sensor_delay' must be >= 0, got {self.max_sensor_delay!r}")
        extra = 0 if self.max_sensor_delay == 0 else _ratio(self.max_sensor_delay, self.dt, "max_sensor_delay")
        return max(self.delay_steps, extra)

    @property
    def log_every(self) -> int:
        """Controller updates per log sample."""
        if self.log_dt is None:
            return max(1, round(DEFAULT_LOG_DT / self.control_period))
        return _ratio(self.log_dt, self.control_period, "log_dt (in controller periods)")

    @property
    def n_log(self) -> int:
        """Number of log samples; the run covers ``n_log * log_every`` controller periods."""
        period = self.control_period * self.log_every
        return max(1, math.ceil(self.duration / period - 1e-9))
