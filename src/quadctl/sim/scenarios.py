"""Named scenarios (thesis chapter 4 and flight far from hover), as data for ``simulate``.

=================  ==============  ====================================================
name               loop            what
=================  ==============  ====================================================
pitch-step         attitude only   step of ``amplitude`` (30 deg) on pitch at 0.5 s
roll-step          attitude only   the same on roll
yaw-step           attitude only   the same on yaw
roll-pitch-step    attitude only   the same on roll and pitch at once (couples the axes:
                                   E != I, gyroscopic terms), where linear laws degrade
pitch-sine         attitude only   ``amplitude`` (30 deg) sine at ``omega`` (2 rad/s)
yaw-sine           attitude only   the same on yaw
pitch-yaw-sine     attitude only   10 deg sine at 2 rad/s on pitch and yaw together
hover              position        hold 2 m altitude
figure8            position        lemniscate, A = 1 m, ``omega`` (1.35 rad/s), 2 m up
upset              position        start at ``amplitude`` (150 deg) of roll, recover
disturbance        position        hover under a thrust bias on rotor 1 (force + torque)
=================  ==============  ====================================================

Attitude-only runs start on the ground (z = 0) with thrust equal to the weight, as the
thesis's attitude tests do (4.2.1): the ground holds the translation, the attitude is free.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import jax.numpy as jnp
import numpy as np

from quadctl.core.conventions import ROTOR_LAYOUT
from quadctl.core.errors import QuadctlError
from quadctl.core.precision import float64
from quadctl.dynamics.rigid_body import Disturbance
from quadctl.dynamics.state import PlantState, flying_start, hover_state
from quadctl.references import Figure8, Hover
from quadctl.references.attitude import AttitudeSignal
from quadctl.references.piecewise import FIT_TOLERANCE_M, FIT_TOLERANCE_RAD
from quadctl.sim.assess import DEFAULT_CRITERIA, ControlCriteria


class ScenarioError(QuadctlError):
    """Unknown scenario or impossible scenario parameters."""


STEP_METRICS = (
    "rise_time_s",
    "overshoot_pct",
    "settling_time_s",
    "steady_state_error_deg",
    "rms_deg",
    "peak_deg",
)
"""Per-axis metrics of a step (the excited axes)."""
SINE_METRICS = ("rms_deg", "peak_deg", "phase_lag_s", "amplitude_ratio")
"""Per-axis metrics of a sine (the excited axes)."""
POSITION_METRICS = ("rms_m", "peak_m")
"""Per-axis metrics of a position scenario (x, y, z)."""
RECOVERY_METRICS = (
    "position_rms_m",
    "recovered",
    "time_to_level_s",
    "altitude_lost_m",
    "final_position_error_m",
)
"""Whole-run metrics of a recovery from far off hover."""


@dataclass(frozen=True)
class ScenarioType:
    """What a named scenario is.

    The one record the runner, metrics, tables, figures and report read (never its name).

    Runs of one controller batch into one compiled rollout when their references share a
    pytree structure and leaf shapes and they fly the same loop (:meth:`Scenario.batch_key`).
    """

    name: str
    """Name used by ``simulate --scenario`` and campaigns."""
    description: str
    """One line for tables and ``--help``."""
    kind: str
    """``"step"``, ``"sine"``, ``"trajectory"`` or ``"regulation"``: which metrics apply."""
    loop: str
    """``"attitude"`` (attitude loop alone, thrust = weight) or ``"position"``."""
    axes: tuple[str, ...]
    """The axes its tables and figures show: the excited ones (roll, pitch, yaw) of an
    attitude scenario, x, y, z of a position one."""
    axis_metrics: tuple[str, ...]
    """Metrics reported per axis of ``axes``."""
    run_metrics: tuple[str, ...]
    """Metrics reported once per run (besides saturation time and status)."""
    figures: str
    """Which figures show it: ``"attitude"``, ``"trajectory"`` or ``"regulation"``."""
    setpoint_axes: tuple[str, ...] = ()
    """Attitude axes whose set-point tracking its tables also show (thesis Fig. 4.33)."""

    @property
    def attitude_only(self) -> bool:
        """True if it flies the attitude loop alone."""
        return self.loop == "attitude"


def _attitude(name: str, kind: str, axes: tuple[str, ...], description: str) -> ScenarioType:
    metrics = STEP_METRICS if kind == "step" else SINE_METRICS
    return ScenarioType(name, description, kind, "attitude", axes, metrics, (), "attitude")


def _position(
    name: str, kind: str, description: str, run_metrics: tuple[str, ...] = ("position_rms_m",)
) -> ScenarioType:
    figures = "trajectory" if kind == "trajectory" else "regulation"
    setpoints = ("roll", "pitch", "yaw") if kind == "trajectory" else ()
    return ScenarioType(
        name,
        description,
        kind,
        "position",
        ("x", "y", "z"),
        POSITION_METRICS,
        run_metrics,
        figures,
        setpoints,
    )


SCENARIO_TYPES: dict[str, ScenarioType] = {
    t.name: t
    for t in (
        _attitude(
            "pitch-step", "step", ("pitch",), "step of the amplitude (30 deg) on pitch at 0.5 s"
        ),
        _attitude("roll-step", "step", ("roll",), "the same on roll"),
        _attitude("yaw-step", "step", ("yaw",), "the same on yaw"),
        _attitude(
            "roll-pitch-step", "step", ("roll", "pitch"), "the same on roll and pitch at once"
        ),
        _attitude(
            "pitch-sine",
            "sine",
            ("pitch",),
            "sine of the amplitude (30 deg) at omega (2 rad/s) on pitch",
        ),
        _attitude("yaw-sine", "sine", ("yaw",), "the same on yaw"),
        _attitude(
            "pitch-yaw-sine",
            "sine",
            ("pitch", "yaw"),
            "10 deg sine at 2 rad/s on pitch and yaw together",
        ),
        _position("hover", "regulation", "hold 2 m altitude"),
        _position("figure8", "trajectory", "lemniscate, A = 1 m, omega (1.35 rad/s), 2 m up"),
        _position(
            "upset",
            "regulation",
            "start at the amplitude (150 deg) of roll, recover",
            RECOVERY_METRICS,
        ),
        _position(
            "disturbance", "regulation", "hover under a thrust bias on rotor 1 (force + torque)"
        ),
    )
}
"""Every named scenario's record, by name."""

FILE_REFERENCE = _position("reference", "trajectory", "a position reference read from a file")
"""The record of a scenario flying a reference file (:func:`file_scenario`)."""


def scenario_type(name: str) -> ScenarioType:
    """Return the record of the scenario called ``name``.

    ``reference`` or ``file:...`` names a reference file.
    """
    if name in SCENARIO_TYPES:
        return SCENARIO_TYPES[name]
    if name == FILE_REFERENCE.name or name.startswith("file:"):
        return FILE_REFERENCE
    raise ScenarioError(f"unknown scenario '{name}'; known: {', '.join(SCENARIO_TYPES)}")


@dataclass(frozen=True)
class Scenario:
    """A reference, an initial state, a disturbance and the settings to fly them."""

    name: str
    reference: Any
    duration: float
    attitude_only: bool
    kind: str
    """"step", "sine", "trajectory" or "regulation": decides the metrics and plots."""
    axes: tuple[int, ...]
    """Excited axes (0, 1, 2 = roll, pitch, yaw for attitude; x, y, z for position)."""
    x0: PlantState | None = None
    disturbance: Disturbance | None = None
    params: dict[str, Any] = field(default_factory=dict)
    step_time: float = 0.0
    criteria: ControlCriteria = DEFAULT_CRITERIA
    """Thresholds of the lost_control / unstable statuses (:mod:`quadctl.sim.assess`)."""
    record: ScenarioType | None = None
    """What kind of scenario this is (:data:`SCENARIO_TYPES`); set by the builders."""

    @property
    def type(self) -> ScenarioType:
        """The scenario's record (:func:`scenario_type` of its name if none was set)."""
        return self.record if self.record is not None else scenario_type(self.name)

    def initial_state(self, vehicle: Any) -> PlantState:
        """Return the state the run starts from: its own ``x0``, or a flying start.

        The flying start (:func:`quadctl.dynamics.state.flying_start`) is level, rotors at
        hover, at the reference's position and velocity at t = 0.
        """
        return self.x0 if self.x0 is not None else flying_start(vehicle, self.reference)

    def batch_key(self) -> tuple:
        """Return the key under which runs fly in one batched rollout.

        The same loop, and references of one pytree structure and leaf shapes (so that they stack).
        """
        import jax

        leaves, tree = jax.tree_util.tree_flatten(self.reference)
        return (self.attitude_only, tree, tuple(np.shape(x) for x in leaves))


SCENARIOS = tuple(SCENARIO_TYPES)
"""The names of the scenarios, in table order."""

_AXIS = {"roll": 0, "pitch": 1, "yaw": 2}

MAX_AMPLITUDE_DEG = 180.0
"""Largest |amplitude| of a step, sine or upset [deg]."""
OMEGA_RANGE = (1e-3, 100.0)
"""Allowed sine / figure-8 angular frequency [rad/s]."""
MAX_DURATION = 3600.0
"""Longest simulated time of a scenario [s] (``SimConfig`` enforces the same bound)."""

_NEAR = dataclasses.replace(DEFAULT_CRITERIA, position_envelope_m=2.0, altitude_envelope_m=0.5)
"""Hover and disturbance at 2 m of altitude: 2 m off the reference, or 0.5 m off its
altitude (a quarter of the height above the ground), is lost control."""


FIGURE8_AMPLITUDE_M = 1.0
"""Amplitude of the figure-8 scenario [m] (x; y is half of it)."""
_FIGURE8 = dataclasses.replace(_NEAR, position_envelope_m=FIGURE8_AMPLITUDE_M)
"""The figure-8's envelope is its own size: a vehicle farther from its reference than the
figure's amplitude is no longer flying the figure (and 0.5 m of altitude, as :data:`_NEAR`)."""
_UPSET = dataclasses.replace(DEFAULT_CRITERIA, position_envelope_m=10.0, altitude_envelope_m=10.0)
"""The upset's fall while turning over is part of the manoeuvre: its envelope is the
altitude it starts from (leaving it means the ground anyway)."""


def criteria_overrides() -> str:
    """Describe the scenarios' envelopes that differ from the defaults (for reports)."""
    rows = (("hover and disturbance", _NEAR), ("figure-8", _FIGURE8), ("upset", _UPSET))
    return "; ".join(
        f"{names}: position envelope {c.position_envelope_m:g} m, altitude envelope "
        f"{c.altitude_envelope_m:g} m"
        for names, c in rows
    )


def parameters_used(name: str) -> tuple[str, ...]:
    """Which of ``amplitude_deg`` and ``omega`` scenario ``name`` reads."""
    if name.endswith("-sine"):
        return ("amplitude_deg", "omega")
    if name.endswith("-step") or name == "upset":
        return ("amplitude_deg",)
    if name == "figure8":
        return ("omega",)
    return ()


def _positive(name: str, v: float | None, hi: float = math.inf, lo: float = 0.0) -> None:
    if v is not None and not (math.isfinite(v) and lo < v <= hi):
        bounds = f"in ({lo:g}, {hi:g}]" if math.isfinite(hi) else "positive finite"
        raise ScenarioError(f"'{name}' must be a {bounds} number, got {v:.6g}")


def _excited(rec: ScenarioType, amplitude: float) -> tuple[tuple[int, ...], np.ndarray]:
    """Return the excited axes of an attitude scenario and ``amplitude`` [rad] on each, (3,)."""
    axes = tuple(_AXIS[n] for n in rec.axes)
    a = np.zeros(3)
    a[list(axes)] = amplitude
    return axes, a


def _hold(altitude: float) -> Hover:
    """Hover at (0, 0, -altitude) [m], yaw 0."""
    return Hover(pos_E=np.array([0.0, 0.0, -altitude]), yaw=np.float64(0.0))


@float64
def rotor_bias_disturbance(
    rotor: int, delta_thrust: float, arm_length: float, t_start: float = 0.0
) -> Disturbance:
    """Disturbance of an extra thrust ``delta_thrust`` [N] on rotor ``rotor`` (1..4).

    The rotor at r = (sx b/√2, sy b/√2, 0) pushes along -z_B, so the body feels
    ``force_B = (0, 0, -dT)`` and ``torque_B = r × force_B = (-sy dT b/√2, sx dT b/√2, 0)``.
    """
    sx, sy, _ = ROTOR_LAYOUT[rotor - 1]
    lever = arm_length / math.sqrt(2.0)
    return Disturbance(
        force_E=jnp.zeros(3),
        torque_B=jnp.array([-sy * delta_thrust * lever, sx * delta_thrust * lever, 0.0]),
        force_B=jnp.array([0.0, 0.0, -delta_thrust]),
        t_start=jnp.asarray(t_start),
    )


@float64
def build_scenario(
    name: str,
    vehicle: Any,
    *,
    amplitude_deg: float | None = None,
    omega: float | None = None,
    duration: float | None = None,
) -> Scenario:
    """Build scenario ``name`` for ``vehicle`` (see the module table for the defaults).

    Parameters
    ----------
    name
        One of :data:`SCENARIOS`.
    vehicle
        ``VehicleParams`` (sets hover, the disturbance lever arm).
    amplitude_deg
        Step/sine amplitude or initial upset angle [deg]; for ``figure8`` the lemniscate
        amplitude is in metres and is not set here.
    omega
        Sine or figure-8 angular frequency [rad/s].
    duration
        Simulated time [s].

    Raises
    ------
    ScenarioError
        Unknown name or non-positive parameters.
    """
    if name not in SCENARIO_TYPES:
        shown = name if len(name) <= 40 else name[:40] + "..."
        raise ScenarioError(f"unknown scenario {shown!r}; known: {', '.join(SCENARIOS)}")
    for param, value in (("amplitude_deg", amplitude_deg), ("omega", omega)):
        if value is not None and param not in parameters_used(name):
            raise ScenarioError(
                f"scenario '{name}' does not use '{param}' (it reads: "
                f"{', '.join(parameters_used(name)) or 'neither amplitude nor omega'})"
            )
    if omega is not None and not (
        math.isfinite(omega) and OMEGA_RANGE[0] <= omega <= OMEGA_RANGE[1]
    ):
        raise ScenarioError(
            f"'omega' must be in [{OMEGA_RANGE[0]:g}, {OMEGA_RANGE[1]:g}] rad/s, got {omega:.6g}"
        )
    _positive("duration", duration, MAX_DURATION)
    if amplitude_deg is not None and not (
        math.isfinite(amplitude_deg) and abs(amplitude_deg) <= MAX_AMPLITUDE_DEG
    ):
        raise ScenarioError(
            f"'amplitude' must be within +-{MAX_AMPLITUDE_DEG:g} deg, got {amplitude_deg:.6g}"
        )
    rec = SCENARIO_TYPES[name]
    if (
        amplitude_deg is not None
        and rec.attitude_only
        and abs(amplitude_deg) >= 90.0
        and set(rec.axes) & {"roll", "pitch"}
    ):
        raise ScenarioError(
            f"a {abs(amplitude_deg):g} deg roll/pitch set-point passes through the Euler "
            f"singularity "
            "(|angle| must be below 90 deg); use 'upset' to start far from hover"
        )
    if rec.kind == "step":
        amp = math.radians(30.0 if amplitude_deg is None else amplitude_deg)
        axes, a = _excited(rec, amp)
        return Scenario(
            name=name,
            reference=AttitudeSignal(
                step_amplitude=a, sine_amplitude=np.zeros(3), step_time=np.float64(0.5)
            ),
            duration=duration or 4.0,
            attitude_only=True,
            kind=rec.kind,
            axes=axes,
            params={"amplitude_deg": math.degrees(amp)},
            step_time=0.5,
            record=rec,
        )
    if rec.kind == "sine":
        two = len(rec.axes) == 2
        amp = math.radians((10.0 if two else 30.0) if amplitude_deg is None else amplitude_deg)
        w = 2.0 if omega is None else omega
        axes, a = _excited(rec, amp)
        return Scenario(
            name=name,
            reference=AttitudeSignal(
                step_amplitude=np.zeros(3),
                sine_amplitude=a,
                omega=np.float64(w),
            ),
            duration=duration or 10.0,
            attitude_only=True,
            kind=rec.kind,
            axes=axes,
            params={"amplitude_deg": math.degrees(amp), "omega": w},
            record=rec,
        )
    if name == "hover":
        return Scenario(
            name,
            _hold(2.0),
            duration or 5.0,
            False,
            rec.kind,
            (0, 1, 2),
            criteria=_NEAR,
            record=rec,
        )
    if name == "figure8":
        w = 1.35 if omega is None else omega
        ref = Figure8(
            amplitude=np.float64(FIGURE8_AMPLITUDE_M), omega=np.float64(w), altitude=np.float64(2.0)
        )
        return Scenario(
            name,
            ref,
            duration or 20.0,
            False,
            rec.kind,
            (0, 1, 2),
            params={"omega": w, "amplitude_m": FIGURE8_AMPLITUDE_M, "altitude_m": 2.0},
            criteria=_FIGURE8,
            record=rec,
        )
    if name == "upset":
        ang = math.radians(150.0 if amplitude_deg is None else amplitude_deg)
        pos = np.array([0.0, 0.0, -10.0])
        x0 = hover_state(vehicle, pos_E=pos, euler=np.array([ang, 0.0, 0.0]))
        return Scenario(
            name,
            _hold(10.0),
            duration or 6.0,
            False,
            rec.kind,
            (0, 1, 2),
            x0=x0,
            record=rec,
            params={"initial_roll_deg": math.degrees(ang), "altitude_m": 10.0},
            criteria=_UPSET,
        )
    # disturbance: 10 % of the hover thrust of one rotor added on rotor 1, from t = 1 s
    dT = 0.10 * float(vehicle.weight) / 4.0
    dist = rotor_bias_disturbance(1, dT, float(vehicle.arm_length), t_start=1.0)
    return Scenario(
        name,
        _hold(2.0),
        duration or 15.0,
        False,
        rec.kind,
        (0, 1, 2),
        disturbance=dist,
        params={"rotor": 1, "delta_thrust_N": dT, "t_start_s": 1.0},
        criteria=_NEAR,
        record=rec,
    )


SETTLE_AFTER_REFERENCE_S = 2.0
"""Default time flown after a file reference ends [s] (the reference then holds its end)."""


def file_scenario(
    path: str | Any,
    vehicle: Any,
    *,
    kind: str = "waypoints",
    duration: float | None = None,
    tolerance_m: float = FIT_TOLERANCE_M,
    tolerance_rad: float = FIT_TOLERANCE_RAD,
) -> Scenario:
    """Return a position scenario flying the reference in ``path`` (see references/files.py).

    The vehicle starts hovering at the reference's first point and yaw; the run lasts until
    the reference ends, plus :data:`SETTLE_AFTER_REFERENCE_S` if it ends at rest (a
    smoothing spline of samples may not, and holding its end point would be a step of its
    velocity), unless ``duration`` [s] is given. ``params`` records the file, its kind, its
    segments and, for samples, the fit error of the smoothing spline.

    Raises
    ------
    ReferenceFileError
        A defect of the file, naming its line.
    ScenarioError
        A non-positive duration.
    """
    from quadctl.references.files import load_reference
    from quadctl.references.piecewise import evaluate

    _positive("duration", duration)
    loaded = load_reference(path, kind, tolerance_m=tolerance_m, tolerance_rad=tolerance_rad)
    start = evaluate(loaded.reference, np.array([loaded.reference.t_start]))[0]
    x0 = hover_state(
        vehicle, pos_E=start[0, :3], euler=np.array([0.0, 0.0, start[0, 3]]), vel_E=start[1, :3]
    )
    params = loaded.describe()
    end = evaluate(loaded.reference, np.array([loaded.reference.t_end]))[0]
    at_rest = bool(np.all(np.abs(end[1:4]) < 1e-9))  # minimum snap ends at rest; samples may not
    settle = SETTLE_AFTER_REFERENCE_S if at_rest else 0.0
    return Scenario(
        name=f"file:{loaded.path.name}",
        reference=loaded.reference,
        duration=duration or loaded.t_end + settle,
        attitude_only=False,
        kind=FILE_REFERENCE.kind,
        axes=(0, 1, 2),
        x0=x0,
        record=FILE_REFERENCE,
        params={**params, "waypoints": loaded.positions.tolist()}
        if kind == "waypoints"
        else params,
    )


def scenario_for_source(
    vehicle: Any,
    *,
    name: str | None = None,
    reference_file: str | Any | None = None,
    kind: str = "waypoints",
    duration: float | None = None,
    amplitude_deg: float | None = None,
    omega: float | None = None,
    tolerance_m: float = FIT_TOLERANCE_M,
    tolerance_rad: float = FIT_TOLERANCE_RAD,
) -> Scenario:
    """Return the scenario a run flies: from ``reference_file`` if given, else ``name``.

    The one place where ``quadctl simulate`` and a campaign's runs choose between a reference
    file (:func:`file_scenario`: ``kind``, ``duration``, the fit tolerances [m], [rad]) and a
    named scenario (:func:`build_scenario`: ``amplitude_deg``, ``omega`` [rad/s], ``duration``
    [s]).
    """
    if reference_file is not None:
        return file_scenario(
            reference_file,
            vehicle,
            kind=kind,
            duration=duration,
            tolerance_m=tolerance_m,
            tolerance_rad=tolerance_rad,
        )
    if name is None:
        raise ScenarioError("a run names a scenario or a reference file")
    return build_scenario(
        name, vehicle, amplitude_deg=amplitude_deg, omega=omega, duration=duration
    )
