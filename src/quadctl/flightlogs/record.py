"""``FlightRecord``: one flight as quadctl's frames and units see it, and its errors."""

from __future__ import annotations

import dataclasses

import numpy as np

from quadctl.core.errors import QuadctlError


class FlightLogError(QuadctlError):
    """A flight log cannot be read; the message names the file and the row or byte."""


@dataclasses.dataclass(frozen=True)
class Defect:
    """One defect found in a log's data (held samples, saturation, battery sag)."""

    kind: str
    """``held``, ``gyro_saturated``, ``motor_saturated`` or ``battery_sag``."""
    channel: str
    """The channel it concerns (``gyro``, ``motor 3``, ``battery``, ...)."""
    fraction: float
    """Fraction of the samples it affects [-]."""
    detail: str
    """One line for a human: what, how much, where."""


@dataclasses.dataclass(frozen=True, eq=False)
class FlightRecord:
    """A recorded flight; N samples. A channel the log does not hold is ``None``."""

    source: str
    """File name, for messages and headers."""
    format: str
    """``nanobench-csv`` or ``crazyflie-usdlog``."""
    time_s: np.ndarray
    """Sample times [s], (N,), strictly increasing, starting at 0."""
    rotor_pwm: np.ndarray
    """Motor commands [PWM counts 0-65535], (N, 4), in quadctl's rotor order (1 front left,
    2 front right, 3 rear right, 4 rear left;
    :func:`quadctl.flightlogs.frames.crazyflie_motors_to_quadctl`)."""
    rate_B: np.ndarray | None = None
    """Body rates (p, q, r) [rad/s], FRD, (N, 3)."""
    specific_force_B: np.ndarray | None = None
    """Accelerometer specific force [m/s^2], FRD, (N, 3); hovering about (0, 0, -g)."""
    pos_E: np.ndarray | None = None
    """Position [m], NED, (N, 3)."""
    vel_E: np.ndarray | None = None
    """Velocity [m/s], NED, (N, 3)."""
    quat_wxyz: np.ndarray | None = None
    """Attitude, body FRD to NED, scalar first, unit, (N, 4)."""
    battery_v: np.ndarray | None = None
    """Battery voltage [V], (N,)."""
    setpoint_pos_E: np.ndarray | None = None
    """Position setpoint [m], NED, (N, 3)."""
    setpoint_yaw: np.ndarray | None = None
    """Yaw setpoint [rad] about NED z, (N,)."""
    start_time_s: float = 0.0
    """Clock of the log at ``time_s = 0`` [s] (host or vehicle clock)."""
    defects: tuple[Defect, ...] = ()
    """Defects found in the data (:mod:`quadctl.flightlogs.defects`)."""

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time_s.shape[0])

    @property
    def dt(self) -> float:
        """Median sample interval [s]."""
        return float(np.median(np.diff(self.time_s))) if self.n > 1 else 0.0

    @property
    def has_pose(self) -> bool:
        """Whether position, velocity and attitude are all logged."""
        return self.pos_E is not None and self.vel_E is not None and self.quat_wxyz is not None

    def slice(self, start: int, stop: int) -> FlightRecord:
        """Return samples ``start:stop`` (times kept as they are)."""

        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[start:stop]

        return dataclasses.replace(
            self,
            **{
                f.name: cut(getattr(self, f.name))
                for f in dataclasses.fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)
            },
        )
