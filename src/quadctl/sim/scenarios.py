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
from collections.abc import Callable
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
from quadctl.vehicle import VehicleParams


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


ScenarioBuilder = Callable[["ScenarioType", VehicleParams, "ScenarioParameters"], "Scenario"]
"""Makes a scenario from its record, the vehicle and its resolved parameters."""


@dataclass(frozen=True)
class ScenarioParameters:
    """The parameters a scenario is built with: the caller's, else its record's defaults."""

    duration: float
    """Simulated time [s]."""
    amplitude_deg: float | None = None
    """Step/sine amplitude or initial upset angle [deg]; None if the scenario reads none."""
    omega: float | None = None
    """Sine or figure-8 angular frequency [rad/s]; None if the scenario reads none."""


@dataclass(frozen=True)
class ScenarioType:
    """What a named scenario is, and how it is built.

    The one record the builder, runner, metrics, tables, figures and report read (never its
    name). A new scenario is one record passed to :func:`register_scenario`.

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
    build: ScenarioBuilder | None = None
    """Makes the scenario (None only for the file reference, built by :func:`file_scenario`)."""
    default_duration: float = 0.0
    """Simulated time when the caller gives none [s]."""
    default_amplitude_deg: float | None = None
    """Amplitude when the caller gives none [deg]; None: the scenario reads no amplitude."""
    default_omega: float | None = None
    """Angular frequency when the caller gives none [rad/s]; None: it reads no frequency."""
    criteria: ControlCriteria = DEFAULT_CRITERIA
    """Its envelope: thresholds of the lost_control / unstable statuses
    (:mod:`quadctl.sim.assess`)."""
    caption: str = ""
    """What the report says under its table (empty: nothing)."""

    @property
    def attitude_only(self) -> bool:
        """True if it flies the attitude loop alone."""
        return self.loop == "attitude"

    @property
    def parameters(self) -> tuple[str, ...]:
        """Which of ``amplitude_deg`` and ``omega`` it reads (those with a default)."""
        return tuple(
            name
            for name, default in (
                ("amplitude_deg", self.default_amplitude_deg),
                ("omega", self.default_omega),
            )
            if default is not None
        )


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

    def initial_state(self, vehicle: VehicleParams) -> PlantState:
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


_AXIS = {"roll": 0, "pitch": 1, "yaw": 2, "x": 0, "y": 1, "z": 2}
"""Index of each named axis in its vector (attitude: roll, pitch, yaw; position: x, y, z)."""

KINDS = ("step", "sine", "trajectory", "regulation")
"""The kinds of scenario (:attr:`ScenarioType.kind`)."""
LOOPS = ("attitude", "position")
"""The loops a scenario flies (:attr:`ScenarioType.loop`)."""

MAX_AMPLITUDE_DEG = 180.0
"""Largest |amplitude| of a step, sine or upset [deg]."""
OMEGA_RANGE = (1e-3, 100.0)
"""Allowed sine / figure-8 angular frequency [rad/s]."""
MAX_DURATION = 3600.0
"""Longest simulated time of a scenario [s] (``SimConfig`` enforces the same bound)."""


def scenario(rec: ScenarioType, p: ScenarioParameters, reference: Any, **settings: Any) -> Scenario:
    """Return the scenario of record ``rec`` flying ``reference`` for ``p.duration`` [s].

    Its name, loop, kind, axes (those of the record) and envelope come from the record;
    ``settings`` are the other :class:`Scenario` fields (``x0``, ``disturbance``,
    ``params``, ``step_time``). Builders end with it.
    """
    return Scenario(
        name=rec.name,
        reference=reference,
        duration=p.duration,
        attitude_only=rec.attitude_only,
        kind=rec.kind,
        axes=tuple(_AXIS[a] for a in rec.axes),
        criteria=rec.criteria,
        record=rec,
        **settings,
    )


def _excited(rec: ScenarioType, amplitude: float) -> np.ndarray:
    """Return ``amplitude`` [rad] on each excited axis of an attitude scenario, else 0, (3,)."""
    a = np.zeros(3)
    a[[_AXIS[n] for n in rec.axes]] = amplitude
    return a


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


STEP_TIME_S = 0.5
"""When the attitude steps happen [s]."""


def _step(rec: ScenarioType, vehicle: VehicleParams, p: ScenarioParameters) -> Scenario:
    """Build a step of ``p.amplitude_deg`` on the record's axes at :data:`STEP_TIME_S`."""
    del vehicle  # the attitude loop flies with thrust = weight, set by the loop
    amp = math.radians(p.amplitude_deg)
    ref = AttitudeSignal(
        step_amplitude=_excited(rec, amp),
        sine_amplitude=np.zeros(3),
        step_time=np.float64(STEP_TIME_S),
    )
    return scenario(rec, p, ref, params={"amplitude_deg": math.degrees(amp)}, step_time=STEP_TIME_S)


def _sine(rec: ScenarioType, vehicle: VehicleParams, p: ScenarioParameters) -> Scenario:
    """Build a sine of ``p.amplitude_deg`` at ``p.omega`` on the record's axes."""
    del vehicle
    amp = math.radians(p.amplitude_deg)
    ref = AttitudeSignal(
        step_amplitude=np.zeros(3), sine_amplitude=_excited(rec, amp), omega=np.float64(p.omega)
    )
    return scenario(rec, p, ref, params={"amplitude_deg": math.degrees(amp), "omega": p.omega})


HOVER_ALTITUDE_M = 2.0
"""Altitude of the hover, figure-8 and disturbance scenarios [m]."""
UPSET_ALTITUDE_M = 10.0
"""Altitude the upset starts from and recovers to [m]."""
FIGURE8_AMPLITUDE_M = 1.0
"""Amplitude of the figure-8 scenario [m] (x; y is half of it)."""
DISTURBANCE_ROTOR = 1
"""The rotor whose thrust the disturbance scenario biases."""
DISTURBANCE_FRACTION = 0.10
"""The bias, as a fraction of one rotor's hover thrust (weight / 4)."""
DISTURBANCE_START_S = 1.0
"""When the bias starts [s]."""


def _hover(rec: ScenarioType, vehicle: VehicleParams, p: ScenarioParameters) -> Scenario:
    """Hold :data:`HOVER_ALTITUDE_M`."""
    del vehicle
    return scenario(rec, p, _hold(HOVER_ALTITUDE_M))


def _figure8(rec: ScenarioType, vehicle: VehicleParams, p: ScenarioParameters) -> Scenario:
    """Fly the lemniscate of :data:`FIGURE8_AMPLITUDE_M` at ``p.omega``, 2 m up."""
    del vehicle
    ref = Figure8(
        amplitude=np.float64(FIGURE8_AMPLITUDE_M),
        omega=np.float64(p.omega),
        altitude=np.float64(HOVER_ALTITUDE_M),
    )
    params = {"omega": p.omega, "amplitude_m": FIGURE8_AMPLITUDE_M, "altitude_m": HOVER_ALTITUDE_M}
    return scenario(rec, p, ref, params=params)


def _upset(rec: ScenarioType, vehicle: VehicleParams, p: ScenarioParameters) -> Scenario:
    """Start at ``p.amplitude_deg`` of roll, rotors at hover, and recover to the hover."""
    ang = math.radians(p.amplitude_deg)
    pos = np.array([0.0, 0.0, -UPSET_ALTITUDE_M])
    x0 = hover_state(vehicle, pos_E=pos, euler=np.array([ang, 0.0, 0.0]))
    params = {"initial_roll_deg": math.degrees(ang), "altitude_m": UPSET_ALTITUDE_M}
    return scenario(rec, p, _hold(UPSET_ALTITUDE_M), x0=x0, params=params)


def _disturbance(rec: ScenarioType, vehicle: VehicleParams, p: ScenarioParameters) -> Scenario:
    """Hover under a thrust bias on one rotor (force and torque) from a start time."""
    dT = DISTURBANCE_FRACTION * float(vehicle.weight) / 4.0
    dist = rotor_bias_disturbance(
        DISTURBANCE_ROTOR, dT, float(vehicle.arm_length), t_start=DISTURBANCE_START_S
    )
    params = {"rotor": DISTURBANCE_ROTOR, "delta_thrust_N": dT, "t_start_s": DISTURBANCE_START_S}
    return scenario(rec, p, _hold(HOVER_ALTITUDE_M), disturbance=dist, params=params)


_NEAR = dataclasses.replace(DEFAULT_CRITERIA, position_envelope_m=2.0, altitude_envelope_m=0.5)
"""Hover and disturbance at 2 m of altitude: 2 m off the reference, or 0.5 m off its
altitude (a quarter of the height above the ground), is lost control."""
_FIGURE8 = dataclasses.replace(_NEAR, position_envelope_m=FIGURE8_AMPLITUDE_M)
"""The figure-8's envelope is its own size: a vehicle farther from its reference than the
figure's amplitude is no longer flying the figure (and 0.5 m of altitude, as :data:`_NEAR`)."""
_UPSET = dataclasses.replace(DEFAULT_CRITERIA, position_envelope_m=10.0, altitude_envelope_m=10.0)
"""The upset's fall while turning over is part of the manoeuvre: its envelope is the
altitude it starts from (leaving it means the ground anyway)."""

_FIGURE8_CAPTION = (
    "With the position loop closed the inner loop tracks the attitude set-points the "
    "position law computes: the set-point figure and the roll/pitch/yaw rms_deg columns are "
    "the thesis's geometric set-point tracking (4.5.1, Figs. 4.30-4.33), shown for every "
    "controller."
)


def attitude_scenario(
    name: str,
    kind: str,
    axes: tuple[str, ...],
    description: str,
    *,
    amplitude_deg: float = 30.0,
    omega: float = 2.0,
    duration: float | None = None,
) -> ScenarioType:
    """Record of a step or sine on attitude ``axes``, flown by the attitude loop alone.

    Defaults: ``amplitude_deg`` [deg], ``omega`` [rad/s] (sines), ``duration`` [s] (4 s for a
    step, 10 s for a sine).
    """
    step = kind == "step"
    return ScenarioType(
        name,
        description,
        kind,
        "attitude",
        axes,
        STEP_METRICS if step else SINE_METRICS,
        (),
        "attitude",
        build=_step if step else _sine,
        default_duration=duration or (4.0 if step else 10.0),
        default_amplitude_deg=amplitude_deg,
        default_omega=None if step else omega,
    )


def position_scenario(
    name: str, kind: str, description: str, build: ScenarioBuilder | None, **record: Any
) -> ScenarioType:
    """Record of a position scenario (x, y, z), its metrics and figures from its ``kind``.

    ``record`` holds the other :class:`ScenarioType` fields (defaults, envelope, caption).
    """
    trajectory = kind == "trajectory"
    return ScenarioType(
        name,
        description,
        kind,
        "position",
        ("x", "y", "z"),
        POSITION_METRICS,
        record.pop("run_metrics", ("position_rms_m",)),
        "trajectory" if trajectory else "regulation",
        ("roll", "pitch", "yaw") if trajectory else (),
        build=build,
        **record,
    )


SCENARIO_TYPES: dict[str, ScenarioType] = {
    t.name: t
    for t in (
        attitude_scenario(
            "pitch-step", "step", ("pitch",), "step of the amplitude (30 deg) on pitch at 0.5 s"
        ),
        attitude_scenario("roll-step", "step", ("roll",), "the same on roll"),
        attitude_scenario("yaw-step", "step", ("yaw",), "the same on yaw"),
        attitude_scenario(
            "roll-pitch-step", "step", ("roll", "pitch"), "the same on roll and pitch at once"
        ),
        attitude_scenario(
            "pitch-sine",
            "sine",
            ("pitch",),
            "sine of the amplitude (30 deg) at omega (2 rad/s) on pitch",
        ),
        attitude_scenario("yaw-sine", "sine", ("yaw",), "the same on yaw"),
        attitude_scenario(
            "pitch-yaw-sine",
            "sine",
            ("pitch", "yaw"),
            "10 deg sine at 2 rad/s on pitch and yaw together",
            amplitude_deg=10.0,
        ),
        position_scenario(
            "hover", "regulation", "hold 2 m altitude", _hover, default_duration=5.0, criteria=_NEAR
        ),
        position_scenario(
            "figure8",
            "trajectory",
            "lemniscate, A = 1 m, omega (1.35 rad/s), 2 m up",
            _figure8,
            default_duration=20.0,
            default_omega=1.35,
            criteria=_FIGURE8,
            caption=_FIGURE8_CAPTION,
        ),
        position_scenario(
            "upset",
            "regulation",
            "start at the amplitude (150 deg) of roll, recover",
            _upset,
            run_metrics=RECOVERY_METRICS,
            default_duration=6.0,
            default_amplitude_deg=150.0,
            criteria=_UPSET,
        ),
        position_scenario(
            "disturbance",
            "regulation",
            "hover under a thrust bias on rotor 1 (force + torque)",
            _disturbance,
            default_duration=15.0,
            criteria=_NEAR,
        ),
    )
}
"""Every named scenario's record, by name (the shipped ones, then any registered)."""

SCENARIOS = tuple(SCENARIO_TYPES)
"""The names of the shipped scenarios, in table order (:func:`scenario_names`: with the
registered ones)."""

FILE_REFERENCE = position_scenario(
    "reference", "trajectory", "a position reference read from a file", None
)
"""The record of a scenario flying a reference file (:func:`file_scenario`)."""


def scenario_names() -> tuple[str, ...]:
    """Return the names of every scenario, shipped and registered, in table order."""
    return tuple(SCENARIO_TYPES)


def register_scenario(rec: ScenarioType) -> ScenarioType:
    """Add scenario ``rec`` to :data:`SCENARIO_TYPES` (``simulate`` and campaigns then fly it).

    Parameters
    ----------
    rec
        The scenario's record: its name, loop, kind, axes, metrics, figures, builder,
        defaults and envelope (:func:`attitude_scenario` and :func:`position_scenario`
        fill the loop's usual metrics and figures).

    Returns
    -------
    ScenarioType
        ``rec``, registered.

    Raises
    ------
    ScenarioError
        A name already taken (or a reference file's), no builder, an unknown kind or loop,
        axes that are not the loop's, or a default outside the bounds the callers' are held to.
    """
    if rec.name in SCENARIO_TYPES or rec.name == FILE_REFERENCE.name or ":" in rec.name:
        raise ScenarioError(f"scenario name {rec.name!r} is taken (or names a reference file)")
    known_axes = ("roll", "pitch", "yaw") if rec.loop == "attitude" else ("x", "y", "z")
    problems = [
        (rec.build is None, "it has no builder"),
        (rec.kind not in KINDS, f"kind {rec.kind!r} is not one of {', '.join(KINDS)}"),
        (rec.loop not in LOOPS, f"loop {rec.loop!r} is not one of {', '.join(LOOPS)}"),
        (
            not rec.axes or not set(rec.axes) <= set(known_axes),
            f"axes {rec.axes} are not among {', '.join(known_axes)}",
        ),
    ]
    for bad, why in problems:
        if bad:
            raise ScenarioError(f"scenario {rec.name!r}: {why}")
    _check_parameters(rec.name, rec.default_amplitude_deg, rec.default_omega, rec.default_duration)
    SCENARIO_TYPES[rec.name] = rec
    return rec


def scenario_type(name: str) -> ScenarioType:
    """Return the record of the scenario called ``name``.

    ``reference`` or ``file:...`` names a reference file.
    """
    if name in SCENARIO_TYPES:
        return SCENARIO_TYPES[name]
    if name == FILE_REFERENCE.name or name.startswith("file:"):
        return FILE_REFERENCE
    raise ScenarioError(f"unknown scenario '{name}'; known: {', '.join(SCENARIO_TYPES)}")


def criteria_overrides() -> str:
    """Describe the scenarios' envelopes that differ from the defaults (for reports)."""
    groups: dict[ControlCriteria, list[str]] = {}
    for rec in SCENARIO_TYPES.values():
        if rec.criteria != DEFAULT_CRITERIA:
            groups.setdefault(rec.criteria, []).append(rec.name)
    return "; ".join(
        f"{' and '.join(names)}: position envelope {c.position_envelope_m:g} m, altitude "
        f"envelope {c.altitude_envelope_m:g} m"
        for c, names in groups.items()
    )


def parameters_used(name: str) -> tuple[str, ...]:
    """Which of ``amplitude_deg`` and ``omega`` scenario ``name`` reads (its record says)."""
    return scenario_type(name).parameters


def _positive(name: str, v: float | None, hi: float = math.inf, lo: float = 0.0) -> None:
    if v is not None and not (math.isfinite(v) and lo < v <= hi):
        bounds = f"in ({lo:g}, {hi:g}]" if math.isfinite(hi) else "positive finite"
        raise ScenarioError(f"'{name}' must be a {bounds} number, got {v:.6g}")


def _check_parameters(
    name: str, amplitude_deg: float | None, omega: float | None, duration: float | None
) -> None:
    """Refuse an ``omega`` [rad/s], ``duration`` [s] or ``amplitude_deg`` out of bounds."""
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


def resolve_parameters(
    rec: ScenarioType,
    amplitude_deg: float | None = None,
    omega: float | None = None,
    duration: float | None = None,
) -> ScenarioParameters:
    """Return the parameters scenario ``rec`` is built with: those given, else its defaults.

    Raises
    ------
    ScenarioError
        A parameter the scenario does not read, one out of bounds, or a roll/pitch set-point
        of an attitude-only scenario at or past the Euler singularity (90 deg).
    """
    used = rec.parameters
    for param, value in (("amplitude_deg", amplitude_deg), ("omega", omega)):
        if value is not None and param not in used:
            raise ScenarioError(
                f"scenario '{rec.name}' does not use '{param}' (it reads: "
                f"{', '.join(used) or 'neither amplitude nor omega'})"
            )
    _check_parameters(rec.name, amplitude_deg, omega, duration)
    p = ScenarioParameters(
        duration=rec.default_duration if duration is None else duration,
        amplitude_deg=rec.default_amplitude_deg if amplitude_deg is None else amplitude_deg,
        omega=rec.default_omega if omega is None else omega,
    )
    if (
        p.amplitude_deg is not None
        and rec.attitude_only
        and abs(p.amplitude_deg) >= 90.0
        and set(rec.axes) & {"roll", "pitch"}
    ):
        raise ScenarioError(
            f"a {abs(p.amplitude_deg):g} deg roll/pitch set-point passes through the Euler "
            "singularity (|angle| must be below 90 deg); use 'upset' to start far from hover"
        )
    return p


@float64
def build_scenario(
    name: str,
    vehicle: VehicleParams,
    *,
    amplitude_deg: float | None = None,
    omega: float | None = None,
    duration: float | None = None,
) -> Scenario:
    """Build scenario ``name`` for ``vehicle`` with its record's builder and defaults.

    Parameters
    ----------
    name
        One of :func:`scenario_names` (see the module table for the defaults).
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
        Unknown name or parameters it does not read or out of bounds.
    """
    rec = SCENARIO_TYPES.get(name)
    if rec is None or rec.build is None:
        shown = name if len(name) <= 40 else name[:40] + "..."
        raise ScenarioError(f"unknown scenario {shown!r}; known: {', '.join(scenario_names())}")
    return rec.build(rec, vehicle, resolve_parameters(rec, amplitude_deg, omega, duration))


SETTLE_AFTER_REFERENCE_S = 2.0
"""Default time flown after a file reference ends [s] (the reference then holds its end)."""


def file_scenario(
    path: str | Any,
    vehicle: VehicleParams,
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
    vehicle: VehicleParams,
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
