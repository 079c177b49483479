"""Per-axis tuning and analysis of the quadctl controllers (the API behind the CLI).

* :func:`build_loop` -- the linear loop of one axis for any gain set (the thesis's
  included), the position loop either with the unit-gain inner loop of the thesis or
  closed around the real attitude loop (``inner="cascade"``).
* :func:`tune_axis` / :func:`tune_loop` -- structured H-infinity tuning of the
  backstepping and integral-backstepping parameters (Tables 3.2, 3.3, 3.5).
* :func:`analyze` -- metrics of every axis of a gain set.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from quadctl.tuning.errors import TuningError
from quadctl.tuning.laws import axis_pid, controller_record, pid_from_params, structure_of
from quadctl.tuning.loops import (
    ATTITUDE_AXES,
    INNER_AXIS,
    MOTOR_TIME_CONSTANT,
    POSITION_AXES,
    THESIS_DELAY,
    Loop,
    PIDGains,
    attitude_loop,
    position_loop,
    position_plant,
)
from quadctl.tuning.metrics import LoopMetrics, loop_metrics
from quadctl.tuning.quasipoly import DelayTF
from quadctl.tuning.tuner import TuningProblem, TuningResult, default_grid, tune
from quadctl.tuning.weights import WeightSet, thesis_weights

if TYPE_CHECKING:
    from quadctl.vehicle import VehicleParams

LOOPS = {"attitude": ATTITUDE_AXES, "position": POSITION_AXES}


def check_tunable(controller: str) -> None:
    """Raise TuningError unless the registry's record of ``controller`` has tunable gains."""
    from quadctl.controllers import tunable_controller_names

    if not controller_record(controller).tunable:
        raise TuningError(
            f"controller '{controller}' cannot be tuned here; "
            f"use one of {tunable_controller_names()}"
        )


def check_delay(delay: float) -> float:
    """Validate a delay [s]: finite and >= 0 (raises TuningError)."""
    if isinstance(delay, bool) or not isinstance(delay, (int, float)) or not math.isfinite(delay):
        raise TuningError(f"delay must be a finite number of seconds, got {delay!r}")
    if delay < 0.0:
        raise TuningError(f"delay must be >= 0 s, got {delay}")
    if delay > 1.0:
        raise TuningError(f"delay {delay} s is implausibly large for these loops (max 1 s)")
    return float(delay)


def preset_gains(controller: str) -> dict[str, float]:
    """Return the preset gain set of ``controller`` as a name -> value dict."""
    from quadctl.controllers.gains import gains_to_dict

    return gains_to_dict(controller_record(controller).default_gains())


def build_loop(
    controller: str,
    axis: str,
    gains: dict[str, float],
    *,
    delay: float = THESIS_DELAY,
    inner: str = "cascade",
    vehicle: VehicleParams | None = None,
    motor_time_constant: float = MOTOR_TIME_CONSTANT,
) -> Loop:
    """Build the linear loop of one axis of ``controller`` with gain set ``gains``.

    Parameters
    ----------
    controller
        A registered controller name.
    axis
        ``roll``, ``pitch``, ``yaw`` (attitude) or ``x``, ``y``, ``z`` (position).
    gains
        Gain name -> value (a full gain set, e.g. :func:`preset_gains`).
    delay
        Sensor delay [s], on every measured state.
    inner
        Position loops only: ``"cascade"`` closes x/y around the real attitude loop (pitch
        for x, roll for y, same gain set); ``"unit"`` takes it as unit gain (thesis 3.3.1).
    vehicle
        Vehicle parameters (laws whose gains are not per unit inertia/mass).
    motor_time_constant
        Motor lag [s].
    """
    pid = axis_pid(controller, axis, gains, vehicle)
    if axis in ATTITUDE_AXES:
        return attitude_loop(pid, delay, motor_time_constant, name=f"{controller} {axis}")
    if inner not in ("cascade", "unit"):
        raise TuningError(f"inner loop must be 'cascade' or 'unit', got '{inner}'")
    inner_loop = None
    if inner == "cascade" and axis in INNER_AXIS:
        inner_loop = build_loop(
            controller, INNER_AXIS[axis], gains, delay=delay, vehicle=vehicle,
            motor_time_constant=motor_time_constant,
        )  # fmt: skip
    return position_loop(
        axis, pid, inner_loop, delay, motor_time_constant, name=f"{controller} {axis} ({inner})"
    )


@dataclass(frozen=True)
class AxisTuning:
    """The tuning of one axis and the metrics that go with it.

    Attributes
    ----------
    axis
        Axis name.
    result
        The solver's result (tuned parameters, gamma per requirement).
    weights
        The weights used.
    loop
        The loop the tuning was done on (unit-gain inner loop for position by default).
    metrics
        Metrics of ``loop``.
    cascade_metrics
        Position x/y tuned on the unit-gain model: metrics of the real cascade (outer loop
        closed around the attitude loop), which that model hides; None otherwise.
    reference
        The reference (thesis) parameters of the axis.
    reference_gammas
        gamma per requirement of the reference parameters under the same weights.
    reference_metrics, reference_cascade_metrics
        The same metrics for the reference parameters.
    """

    axis: str
    result: TuningResult
    weights: WeightSet
    loop: Loop
    metrics: LoopMetrics
    cascade_metrics: LoopMetrics | None
    reference: dict[str, float]
    reference_gammas: dict[str, float]
    reference_metrics: LoopMetrics
    reference_cascade_metrics: LoopMetrics | None


def _bounds_for(
    names: tuple[str, ...], bounds: tuple[float, float]
) -> tuple[tuple[float, float], ...]:
    lo, hi = bounds
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise TuningError(f"parameter bounds must satisfy 0 < lo < hi, got {bounds}")
    return tuple((lo, hi) for _ in names)


def _record_bounds(controller: str, axis: str) -> tuple[tuple[float, float], ...]:
    gains = controller_record(controller).tunable.get(axis, ())
    return tuple(_bounds_for((g.name,), (g.lower, g.upper))[0] for g in gains)


def tune_axis(
    controller: str,
    axis: str,
    *,
    weights: WeightSet | None = None,
    delay: float = THESIS_DELAY,
    inner: str = "unit",
    base_gains: dict[str, float] | None = None,
    bounds: tuple[float, float] | None = None,
    n_starts: int = 4,
    seed: int = 0,
    with_step: bool = True,
    vehicle: VehicleParams | None = None,
) -> AxisTuning:
    """Tune the gains of one axis that the controller's record declares tunable.

    Parameters
    ----------
    controller
        A registered controller with tunable gains (backstepping, integral backstepping).
    axis
        Attitude or position axis name.
    weights
        Requirement weights (default: :func:`quadctl.tuning.weights.thesis_weights`).
    delay
        Sensor delay [s] (thesis: 0.02 s).
    inner
        Position loop: ``"unit"`` (thesis) or ``"cascade"`` (tune on the real cascade).
    base_gains
        Gain set providing the reference/seed parameters and, for the cascade, the inner
        attitude gains (default: the thesis preset).
    bounds
        ``(lo, hi)`` of every parameter [1/s or 1/s^2]; default the bounds of each tunable
        gain in the controller's record.
    n_starts
        Nelder-Mead starts (see :func:`quadctl.tuning.tuner.tune`).
    seed
        Sobol seed.
    with_step
        Compute step-response metrics.
    vehicle
        Vehicle parameters, for laws whose linearisation needs them.
    """
    check_tunable(controller)
    delay = check_delay(delay)
    names = structure_of(controller, axis)
    base = dict(preset_gains(controller) if base_gains is None else base_gains)
    loop_kind = "attitude" if axis in ATTITUDE_AXES else "position"
    ws = weights if weights is not None else thesis_weights(controller, loop_kind)
    plant = _tuning_plant(controller, axis, base, delay, inner, vehicle)

    def to_gains(p: np.ndarray) -> PIDGains:
        return pid_from_params(controller, axis, {**base, **dict(zip(names, p))}, vehicle)

    ref = tuple(float(base[n]) for n in names)
    problem = TuningProblem(
        plant=plant,
        delay=delay,
        weights=ws,
        names=names,
        to_gains=to_gains,
        bounds=_record_bounds(controller, axis) if bounds is None else _bounds_for(names, bounds),
        w=default_grid(ws),
        seeds=(ref,),
    )
    res = _ordered_like(tune(problem, n_starts=n_starts, seed=seed), names, ref)
    tuned = {**base, **res.params}
    loop = problem.loop(np.array([res.params[n] for n in names]), f"{controller} {axis}")
    ref_loop = problem.loop(np.array(ref), f"{controller} {axis} (reference)")
    from quadctl.tuning.norms import hinf_norm

    ref_gammas = {
        n: hinf_norm(ref_loop.closed_loop(n), wt, problem.w).value for n, wt in ws.items()
    }
    m = loop_metrics(loop, with_step=with_step)
    m_ref = loop_metrics(ref_loop, with_step=with_step)
    casc = casc_ref = None
    if loop_kind == "position" and axis in INNER_AXIS and inner == "unit":
        casc, casc_ref = (
            loop_metrics(
                build_loop(controller, axis, g, delay=delay, inner="cascade", vehicle=vehicle),
                with_step=with_step,
            )
            for g in (tuned, base)
        )
    return AxisTuning(
        axis, res, ws, loop, m, casc, dict(zip(names, ref)), ref_gammas, m_ref, casc_ref
    )


def _tuning_plant(
    controller: str,
    axis: str,
    base: dict[str, float],
    delay: float,
    inner: str,
    vehicle: VehicleParams | None,
) -> DelayTF:
    """Return the plant an axis is tuned on, its sensor delay ``delay`` [s].

    The attitude plant, or the position plant with its inner loop (unit, or the cascade of
    ``base``'s attitude gains).
    """
    if axis in ATTITUDE_AXES:
        return attitude_loop(pid_from_params(controller, axis, base, vehicle), delay).plant
    if inner not in ("cascade", "unit"):
        raise TuningError(f"inner loop must be 'cascade' or 'unit', got '{inner}'")
    inner_loop = (
        build_loop(controller, INNER_AXIS[axis], base, delay=delay, vehicle=vehicle)
        if inner == "cascade" and axis in INNER_AXIS
        else None
    )
    return position_plant(axis, inner_loop)


def _ordered_like(
    res: TuningResult, names: tuple[str, ...], ref: tuple[float, ...]
) -> TuningResult:
    """Order a tuned pair like the reference set (the PD depends on a1 a2, a1 + a2 only)."""
    if len(names) != 2:
        return res
    (n1, n2), (v1, v2) = names, (res.params[names[0]], res.params[names[1]])
    if (v1 >= v2) == (ref[0] >= ref[1]):
        return res
    swap = {n1: n2, n2: n1}
    return dataclasses.replace(
        res, params={n1: v2, n2: v1}, at_bound=tuple(swap[n] for n in res.at_bound)
    )


@dataclass(frozen=True)
class LoopTuning:
    """All tuned axes of one loop.

    Attributes
    ----------
    controller, loop
        Controller and loop (``attitude`` / ``position``).
    delay
        Sensor delay [s].
    inner
        ``"unit"`` or ``"cascade"`` (position loop).
    axes
        Axis name -> :class:`AxisTuning`.
    gains
        The full gain set: ``base_gains`` with the tuned parameters written in.
    reference_label
        How reports name the reference gain set (``"thesis"`` for the preset).
    """

    controller: str
    loop: str
    delay: float
    inner: str
    axes: dict[str, AxisTuning]
    gains: dict[str, float]
    reference_label: str = "thesis"


def tune_loop(
    controller: str,
    loop: str,
    *,
    axes: tuple[str, ...] | None = None,
    weights: dict[str, WeightSet] | None = None,
    delay: float = THESIS_DELAY,
    inner: str = "unit",
    base_gains: dict[str, float] | None = None,
    seed: int = 0,
    reference_label: str | None = None,
    vehicle: VehicleParams | None = None,
) -> LoopTuning:
    """Tune every (or the given) axis of a loop; see :func:`tune_axis`.

    Parameters
    ----------
    controller
        A registered controller with tunable gains.
    loop
        ``"attitude"`` or ``"position"``.
    axes
        Axes to tune (default: all of the loop).
    weights
        Axis name -> weights (default: the thesis weights for every axis).
    delay
        Sensor delay [s].
    inner
        Position loop inner model, ``"unit"`` or ``"cascade"``.
    base_gains
        Reference and inner-loop gain set (default: thesis preset).
    seed
        Sobol seed.
    reference_label
        Name of the reference set in reports (default ``"thesis"`` without ``base_gains``,
        ``"given"`` with).
    vehicle
        Vehicle parameters, for laws whose linearisation needs them.
    """
    if loop not in LOOPS:
        raise TuningError(f"unknown loop '{loop}'; use 'attitude' or 'position'")
    check_tunable(controller)
    axes = LOOPS[loop] if axes is None else axes
    for ax in axes:
        if ax not in LOOPS[loop]:
            raise TuningError(
                f"axis '{ax}' is not in the {loop} loop; use one of {list(LOOPS[loop])}"
            )
    base = dict(preset_gains(controller) if base_gains is None else base_gains)
    out = {}
    gains = dict(base)
    for ax in axes:
        ws = None if weights is None else weights[ax]
        at = tune_axis(
            controller, ax, weights=ws, delay=delay, inner=inner, base_gains=base, seed=seed,
            vehicle=vehicle,
        )  # fmt: skip
        out[ax] = at
        gains.update(at.result.params)
    label = reference_label or ("thesis" if base_gains is None else "given")
    return LoopTuning(controller, loop, delay, inner, out, gains, label)


@dataclass(frozen=True)
class AxisAnalysis:
    """Metrics of one axis of a gain set.

    Attributes
    ----------
    axis
        Axis name.
    kp, kd, ki
        Linearised gains per unit inertia/mass.
    metrics
        Metrics of the loop (position: the real cascade for x/y).
    unit_metrics
        Position x/y only: metrics with the inner loop taken as unit gain (thesis model).
    """

    axis: str
    kp: float
    kd: float
    ki: float
    metrics: LoopMetrics
    unit_metrics: LoopMetrics | None

    @property
    def margins(self) -> Any:
        """Classical margins of the loop (``metrics.margins``; None if it is unstable)."""
        return self.metrics.margins


def analyze_thesis(
    controller: str,
    gains: dict[str, float] | None = None,
    *,
    delay: float = THESIS_DELAY,
    vehicle: VehicleParams | None = None,
    axes: tuple[str, ...] | None = None,
) -> dict[str, AxisAnalysis]:
    """Linear-loop metrics of every axis on the thesis's model (default: the preset gains).

    The continuous-time per-axis model with the exact delay (thesis 3.3), as
    ``quadctl analyze --model thesis``; :func:`quadctl.analyze` defaults to the simulated
    loop instead (``model="sim"``), as ``quadctl analyze`` does.

    Parameters
    ----------
    controller
        A registered controller name.
    gains
        Gain set (name -> value); default the preset of ``controller``.
    delay
        Sensor delay [s].
    vehicle
        Vehicle parameters (default the ``flyart`` preset).
    axes
        Axes to analyse (default all six).
    """
    controller_record(controller)  # TuningError if not registered
    delay = check_delay(delay)
    g = preset_gains(controller) if gains is None else gains
    if vehicle is None:
        from quadctl.vehicle import load_vehicle

        vehicle = load_vehicle("flyart")
    out = {}
    for ax in axes or ATTITUDE_AXES + POSITION_AXES:
        pid = axis_pid(controller, ax, g, vehicle)
        lp = build_loop(controller, ax, g, delay=delay, inner="cascade", vehicle=vehicle)
        unit = None
        if ax in INNER_AXIS:
            unit_loop = build_loop(controller, ax, g, delay=delay, inner="unit", vehicle=vehicle)
            unit = loop_metrics(unit_loop)
        out[ax] = AxisAnalysis(ax, pid.kp, pid.kd, pid.ki, loop_metrics(lp), unit)
    return out
