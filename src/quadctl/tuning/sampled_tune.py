"""Structured mixed-sensitivity H-infinity tuning on the linearised simulated loop.

The thesis's problem (3.47) (docs/design.md, section 5), posed on the discrete-time model of
the loop the simulator flies (:mod:`quadctl.tuning.linearise`: delay exact in samples,
motor lag, rotor damping, mixer, controller rate) instead of the continuous-time
``1/(s^2 (1 + T_m s))`` model: over the chosen gains ``p`` of any controller,

    minimise  gamma(p) = max( ||W_S S||, ||W_T T||, ||W_K KS|| [, ||W_D SG||] )  (unit circle)
    subject to  every pole of the axis's closed loop inside the unit circle,
                ||S_i|| <= 2 at the channel that drives the axis (input sensitivity),

per axis, in the thesis's units so that its weights (Tables 3.1, 3.4) apply unchanged:

=========  ====================  =========================  ======================================
axis       loop (mode)           T (reference -> output)    KS (reference -> control)
=========  ====================  =========================  ======================================
roll       attitude only         ref_phi -> phi             ref_phi -> L / Ixx      [1/s^2]
pitch      attitude only         ref_theta -> theta         ref_theta -> M / Iyy
yaw        attitude only         ref_psi -> psi             ref_psi -> N / Izz
x          position, attitude    ref_x -> x                 ref_x -> -g theta_d     [1/s^2]
           loop closed inside                               (the acceleration set-point, 3.40)
y          position              ref_y -> y                 ref_y -> g phi_d
z          position              ref_z -> z                 ref_z -> T / m
=========  ====================  =========================  ======================================

and ``S = 1 - T`` (reference -> error). The optional disturbance rejection ``SG``
(:mod:`quadctl.tuning.weights`) is the map from the axis's external disturbance to its
output, per unit of the acceleration the disturbance causes [s^2]:

=========  ===========================  ==============================
axis       disturbance                  SG
=========  ===========================  ==============================
roll       moment d_L [N m]             phi / (d_L / Ixx)
pitch      moment d_M                   theta / (d_M / Iyy)
yaw        moment d_N                   psi / (d_N / Izz)
x, y, z    force d_fx, d_fy, d_fz [N]   x / (d_fx / m), ...  (NED)
=========  ===========================  ==============================

It is imposed only on an axis whose tuned gains include its integral action: ``SG(0) = 0``
with the gains, and ``SG(0) != 0`` once one of them is zero (:func:`integral_gains`);
elsewhere no gain can meet its low-frequency bound, and it is dropped (the result says so).
The weights are evaluated at ``w`` on
``[1e-2, pi/dt)`` rad/s. Gains are searched as ``log p`` within each gain's bounds (the
controller record's :class:`~quadctl.controllers.base.TunableGain`): a scrambled Sobol
sample of the box, Nelder-Mead from the best few samples that lie in distinct places
(derivative-free: gamma is a max of peaks), then a restart from the best point. Each
evaluation re-linearises (the Jacobian is compiled once; the gains are traced arguments).
:func:`tune_sampled_controller` tunes every axis in turn, attitude first, so that each
position axis is tuned around the tuned attitude loop.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc
from threadpoolctl import threadpool_limits

from quadctl.core.conventions import GRAVITY
from quadctl.sim.config import SimConfig
from quadctl.tuning.errors import TuningError
from quadctl.tuning.linearise import linearise
from quadctl.tuning.sampled import (
    LOOPS,
    _closed_loop_response,
    analyse_axes,
    frequency_grid,
    loop_config,
    unstable_poles,
)
from quadctl.tuning.weights import WeightSet
from quadctl.vehicle.params import VehicleParams

TUNING_ORDER = ("roll", "pitch", "yaw", "z", "x", "y")
"""Axes in the order :func:`tune_sampled_controller` tunes them: the inner loop first."""

_CONTROL = {
    # axis: (output whose response to the reference is the control, scale to thesis units)
    "roll": ("cmd_L", lambda v: 1.0 / float(v.inertia[0])),
    "pitch": ("cmd_M", lambda v: 1.0 / float(v.inertia[1])),
    "yaw": ("cmd_N", lambda v: 1.0 / float(v.inertia[2])),
    "x": ("theta_d", lambda v: -GRAVITY),  # a_x = -g theta (NED: nose up accelerates South)
    "y": ("phi_d", lambda v: GRAVITY),  # a_y = g phi (right side down accelerates East)
    "z": ("cmd_T", lambda v: 1.0 / float(v.mass)),
}

_DISTURBANCE = {
    # axis: (external disturbance input, scale of SG to [s^2]: output per unit acceleration)
    "roll": ("d_L", lambda v: float(v.inertia[0])),
    "pitch": ("d_M", lambda v: float(v.inertia[1])),
    "yaw": ("d_N", lambda v: float(v.inertia[2])),
    "x": ("d_fx", lambda v: float(v.mass)),
    "y": ("d_fy", lambda v: float(v.mass)),
    "z": ("d_fz", lambda v: float(v.mass)),
}


def axis_loop(axis: str) -> str:
    """Return the loop an axis is tuned in: ``"attitude"`` (roll, pitch, yaw) or ``"position"``."""
    if axis in ("roll", "pitch", "yaw"):
        return "attitude"
    if axis in ("x", "y", "z"):
        return "position"
    raise TuningError(f"unknown axis '{axis}'; use one of {list(TUNING_ORDER)}")


@dataclass(frozen=True)
class SampledTuning:
    """Outcome of :func:`tune_sampled_axis`.

    Attributes
    ----------
    axis
        The tuned axis.
    gains
        The full gain set with the tuned values.
    params
        Tuned gain values by name.
    gamma, gammas
        ``max`` of the weighted norms and each requirement's norm at the optimum.
    gamma_before
        ``gamma`` of the starting gains (inf: unstable).
    before, after
        :class:`quadctl.tuning.sampled.AxisAnalysis` of the axis with the starting and the
        tuned gains.
    weights
        The requirements' weights as imposed (D dropped where the axis has no integral
        action its gains tune).
    notes
        What the tuner decided beside the optimum (e.g. a requirement dropped, and why).
    n_evals, seconds
        Objective evaluations and wall-clock time [s].
    """

    axis: str
    gains: Any
    params: dict[str, float]
    gamma: float
    gammas: dict[str, float]
    gamma_before: float
    before: Any
    after: Any
    weights: WeightSet
    n_evals: int
    seconds: float
    notes: tuple[str, ...] = ()


def _axis_row(axis: str) -> tuple[str, str, str, str]:
    loop = axis_loop(axis)
    for ax, ch, ref, out in LOOPS[loop]:
        if ax == axis:
            return loop, ch, ref, out
    raise TuningError(f"unknown axis '{axis}'")  # pragma: no cover - LOOPS holds every axis


MAX_INPUT_SENSITIVITY = 2.0
"""Bound on the input sensitivity peak ``||S_i||`` at the broken channel [-]: 6 dB of gain
and 29 deg of phase margin at the actuator (Skogestad and Postlethwaite, 2.4.3), imposed on
every tuned axis beside the weighted requirements."""


def axis_norms(
    controller: Any,
    vehicle: VehicleParams,
    gains: Any,
    cfg: SimConfig,
    axis: str,
    weights: WeightSet,
    w: np.ndarray,
) -> tuple[dict[str, float], float] | None:
    """Weighted peaks ``||W_X X||`` on ``w`` and ``||S_i||`` of one axis; None if unstable."""
    loop, ch, _, _ = _axis_row(axis)
    lin = linearise(controller, vehicle, gains, loop_config(cfg, loop))
    if unstable_poles(lin, ch, tol=-1e-12):
        return None
    resp, s_in = axis_responses(lin, axis, vehicle, w)
    peaks = {n: float(np.max(wt.mag(w) * np.abs(resp[n]))) for n, wt in weights.items()}
    return peaks, float(np.max(np.abs(s_in)))


def axis_responses(lin: Any, axis: str, vehicle: VehicleParams,
                   w: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:  # fmt: skip
    """Frequency responses of one axis's requirements on ``w`` [rad/s], in the module's units.

    Parameters
    ----------
    lin
        The linearised loop (:class:`quadctl.tuning.linearise.LinearLoop`) in the axis's mode.
    axis
        The axis (module table).
    vehicle
        Its ``inertia`` [kg m^2] and ``mass`` [kg] scale KS and SG to the thesis's units.
    w
        Frequencies [rad/s].

    Returns
    -------
    dict, numpy.ndarray
        ``"S"``, ``"T"``, ``"KS"``, ``"D"`` (the map SG [s^2]) -> complex response, and the
        input sensitivity ``S_i`` at the axis's channel.
    """
    _, ch, ref, out = _axis_row(axis)
    control, scale = _CONTROL[axis]
    dist, dist_scale = _DISTURBANCE[axis]
    g = _closed_loop_response(lin, w, [ref, f"u_{ch}", dist], [out, control, f"cmd_{ch}"])
    t = g[:, 0, 0]
    resp = {
        "T": t,
        "S": 1.0 - t,
        "KS": g[:, 1, 0] * scale(vehicle),
        "D": g[:, 0, 2] * dist_scale(vehicle),  # SG [s^2]
    }
    return resp, 1.0 + g[:, 2, 1]  # S_i: u -> cmd + u


def static_rejection(lin: Any, axis: str, vehicle: VehicleParams) -> float:
    """``|SG(0)|`` of one axis [s^2]: the steady output per unit of a constant disturbance.

    Zero (to round-off, :data:`INTEGRAL_TOLERANCE`) where the loop ``lin`` integrates the
    axis's error; ``1/k_p`` for a PD on a double integrator (module table).
    """
    resp, _ = axis_responses(lin, axis, vehicle, np.array([0.0, 1e-2]))
    dc, low = np.abs(resp["D"])
    return 0.0 if dc <= INTEGRAL_TOLERANCE * low else float(dc)


INTEGRAL_TOLERANCE = 1e-9
"""``|SG(0)|`` below this fraction of ``|SG(j 0.01)|`` counts as zero (round-off of an
integrator; a proportional loop's ``SG(0)`` is of the order of ``SG(j 0.01)``)."""


def integral_gains(controller: Any, vehicle: VehicleParams, gains: Any, cfg: SimConfig, axis: str,
                   names: tuple[str, ...]) -> tuple[str, ...]:  # fmt: skip
    """Return the gains among ``names`` that give ``axis`` its integral action.

    Those whose zeroing turns ``SG(0) = 0`` (:func:`static_rejection`) into a non-zero
    value; none if the loop does not integrate the axis's error with ``gains``.
    """
    lcfg = loop_config(cfg, axis_loop(axis))

    def sg0(g: Any) -> float:
        return static_rejection(linearise(controller, vehicle, g, lcfg), axis, vehicle)

    if sg0(gains) != 0.0:
        return ()
    return tuple(n for n in names if sg0(dataclasses.replace(gains, **{n: np.float64(0.0)})) != 0.0)


def weighted_norms(controller: Any, vehicle: VehicleParams, gains: Any, cfg: SimConfig, axis: str,
                   weights: WeightSet, w: np.ndarray) -> dict[str, float] | None:  # fmt: skip
    """Weighted peaks ``||W_X X||`` on ``w`` of one axis (module table); None if unstable."""
    r = axis_norms(controller, vehicle, gains, cfg, axis, weights, w)
    return None if r is None else r[0]


def _bounds(controller: Any, axis: str, names: tuple[str, ...],
            bounds: tuple[float, float] | None) -> list[tuple[float, float]]:  # fmt: skip
    """Per-gain ``(lo, hi)``: ``bounds`` if given, else the record's, else (0.01, 100)."""
    if bounds is not None:
        return [bounds] * len(names)
    declared = {
        g.name: (g.lower, g.upper) for g in getattr(controller, "tunable", {}).get(axis, ())
    }
    return [declared.get(n, (0.01, 100.0)) for n in names]


def _distinct(points: list[np.ndarray], order: np.ndarray, n: int, sep: float) -> list[int]:
    """Return the indices of the ``n`` best points (by ``order``) ``sep`` apart (log space)."""
    picked: list[int] = []
    for i in order:
        if all(np.max(np.abs(points[int(i)] - points[j])) >= sep for j in picked):
            picked.append(int(i))
        if len(picked) == n:
            break
    return picked


def tune_sampled_axis(
    controller: Any,
    vehicle: VehicleParams,
    base_gains: Any,
    axis: str,
    names: tuple[str, ...],
    weights: WeightSet,
    config: SimConfig | None = None,
    bounds: tuple[float, float] | None = None,
    n_samples: int | None = None,
    n_starts: int = 2,
    seed: int = 0,
    maxfev: int = 120,
    per_decade: int = 40,
    max_input_sensitivity: float | None = MAX_INPUT_SENSITIVITY,
) -> SampledTuning:
    """Tune the gains ``names`` of one axis on the linearised simulated loop.

    Parameters
    ----------
    controller, vehicle, base_gains
        Registered controller (or ``Controller``), ``VehicleParams`` and the starting gain
        set (its other gains stay).
    axis
        ``"roll"``, ``"pitch"``, ``"yaw"`` (attitude-only loop) or ``"x"``, ``"y"``,
        ``"z"`` (position loop, the attitude loop of ``base_gains`` closed inside).
    names
        Gain field names to tune (e.g. ``("a1", "a2")``).
    weights
        The requirements' weights (e.g. :func:`quadctl.tuning.weights.thesis_weights`).
    config
        Simulation settings (rates, sensor delay); the loop's mode is set here.
    bounds
        Common ``(lo, hi)`` of every tuned gain (> 0); default each gain's declared bounds
        (the record's ``tunable``), else ``(0.01, 100)``.
    n_samples, n_starts, seed, maxfev
        Sobol sample size (default the power of two at or above 16 per gain), Nelder-Mead
        runs from distinct samples, seed, budget per run.
    per_decade
        Frequency points per decade of the search's norm grid; the reported ``gammas`` are
        taken on the analysis grid (:data:`quadctl.tuning.sampled.POINTS_PER_DECADE`).
    max_input_sensitivity
        Bound on ``||S_i||`` at the axis's broken channel (:data:`MAX_INPUT_SENSITIVITY`),
        imposed by a penalty (where this axis's gains cannot meet it, e.g. behind a fragile
        inner loop, the smallest violation wins); None: no bound (the thesis's problem).

    Raises
    ------
    TuningError
        Unknown axis or gain names, bad bounds, or no stabilising point found.
    """
    t0 = time.perf_counter()
    cfg = config or SimConfig()
    box = _checked_box(controller, axis, names, bounds, base_gains)
    lo, hi = np.log([b[0] for b in box]), np.log([b[1] for b in box])
    w = frequency_grid(cfg.control_period, per_decade=per_decade)
    n_evals = 0

    def gains_at(x: np.ndarray) -> Any:
        return dataclasses.replace(
            base_gains, **{n: np.float64(math.exp(v)) for n, v in zip(names, x)}
        )

    notes: list[str] = []
    if weights.D is not None:
        x_in = np.clip(np.log([max(float(getattr(base_gains, n)), 1e-300) for n in names]), lo, hi)
        weights, note = _disturbance_weight(controller, vehicle, gains_at(x_in), cfg, axis,
                                            names, weights)  # fmt: skip
        notes.append(note)

    def objective(x: np.ndarray) -> float:
        nonlocal n_evals
        n_evals += 1
        xc = np.clip(x, lo, hi)
        r = axis_norms(controller, vehicle, gains_at(xc), cfg, axis, weights, w)
        if r is None:
            return float("inf")
        pk, s_in = r
        robust = (
            10.0 * max(0.0, s_in / max_input_sensitivity - 1.0) if max_input_sensitivity else 0.0
        )
        return max(pk.values()) + robust + 10.0 * float(np.sum(np.abs(x - xc)))

    with threadpool_limits(limits=1, user_api="blas"):
        x0 = np.log([float(getattr(base_gains, n)) for n in names])
        best_x, best, gamma_before = _search(
            objective, x0, lo, hi, n_samples, n_starts, seed, maxfev
        )
        if not math.isfinite(best):
            raise TuningError(f"no stabilising {list(names)} found for the {axis} axis in {box}")
        tuned = gains_at(best_x)
        result = _assessed(controller, vehicle, base_gains, tuned, cfg, axis, weights,
                           gamma_before)  # fmt: skip
    return dataclasses.replace(
        result,
        params={n: float(getattr(tuned, n)) for n in names},
        n_evals=n_evals,
        seconds=time.perf_counter() - t0,
        notes=tuple(notes),
    )


def _assessed(
    controller: Any,
    vehicle: VehicleParams,
    base_gains: Any,
    tuned: Any,
    cfg: SimConfig,
    axis: str,
    weights: WeightSet,
    gamma_before: float,
) -> SampledTuning:
    """Judge the tuned gains against the starting ones on the analysis grid.

    The weighted norms of both (``gamma_before`` stays inf if the start was outside the
    box) and the axis's analysis (margins, bandwidth) before and after; the search's
    figures (parameters, evaluations, time, notes) are left for the caller.
    """
    fine = frequency_grid(cfg.control_period)
    gammas = weighted_norms(controller, vehicle, tuned, cfg, axis, weights, fine)
    assert gammas is not None  # best is finite: the tuned loop is stable
    if math.isfinite(gamma_before):
        pk = weighted_norms(controller, vehicle, base_gains, cfg, axis, weights, fine)
        gamma_before = max(pk.values()) if pk else float("inf")
    loop = axis_loop(axis)
    lcfg = loop_config(cfg, loop)
    before = _pick(analyse_axes(linearise(controller, vehicle, base_gains, lcfg), loop), axis)
    after = _pick(analyse_axes(linearise(controller, vehicle, tuned, lcfg), loop), axis)
    return SampledTuning(
        axis=axis,
        gains=tuned,
        params={},
        gamma=max(gammas.values()),
        gammas=gammas,
        gamma_before=float(gamma_before),
        before=before,
        after=after,
        weights=weights,
        n_evals=0,
        seconds=0.0,
        notes=(),
    )


def _checked_box(
    controller: Any, axis: str, names: tuple[str, ...], bounds: Any, base_gains: Any
) -> list[tuple[float, float]]:
    """Return the ``(lo, hi)`` of each tuned gain, refusing unknown axes, names or bounds."""
    _axis_row(axis)
    fields = {f.name for f in dataclasses.fields(base_gains)}
    unknown = [n for n in names if n not in fields]
    if unknown or not names:
        raise TuningError(
            f"gains {unknown or list(names)} are not tunable fields of {type(base_gains).__name__}"
        )
    box = _bounds(controller, axis, names, bounds)
    if any(not (0.0 < lo < hi and math.isfinite(hi)) for lo, hi in box):
        raise TuningError(f"tuning bounds must satisfy 0 < lo < hi < inf, got {box}")
    return box


def _disturbance_weight(
    controller: Any,
    vehicle: VehicleParams,
    start: Any,
    cfg: SimConfig,
    axis: str,
    names: tuple[str, ...],
    weights: WeightSet,
) -> tuple[WeightSet, str]:
    """Keep the disturbance weight D only where a tuned gain integrates the axis's error.

    ``start`` are the starting gains; returns the weights and a note saying why.
    """
    integral = integral_gains(controller, vehicle, start, cfg, axis, names)
    if integral:
        return weights, f"D imposed: integral action through {', '.join(integral)}"
    lin0 = linearise(controller, vehicle, start, loop_config(cfg, axis_loop(axis)))
    sg0 = static_rejection(lin0, axis, vehicle)
    why = f"SG(0) = {sg0:.3g} s^2 at the start" if sg0 else "SG(0) = 0 through gains not tuned here"
    return (
        dataclasses.replace(weights, D=None),
        f"D not imposed: no tuned gain integrates the {axis} error ({why})",
    )


def _search(
    objective: Any,
    x0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n_samples: int | None,
    n_starts: int,
    seed: int,
    maxfev: int,
) -> tuple[np.ndarray, float, float]:
    """Minimise ``objective`` over the log-gain box [lo, hi] from ``x0``.

    A scrambled Sobol sample, Nelder-Mead from the best distinct points, one restart from
    the best. Returns the best point, its value and the starting point's value (inf if
    ``x0`` lies outside the box).
    """
    d = len(x0)
    n = n_samples or 2 ** math.ceil(math.log2(16 * d))
    sample = qmc.Sobol(d, scramble=True, seed=seed).random(n)
    pts = [np.clip(x0, lo, hi)] + [lo + (hi - lo) * s for s in sample]
    vals = [objective(p) for p in pts]
    gamma_before = vals[0] if np.allclose(pts[0], x0) else float("inf")
    order = np.argsort(vals)
    best_x, best = pts[int(order[0])], float(vals[int(order[0])])
    finite = np.array([i for i in order if math.isfinite(vals[int(i)])], dtype=int)
    starts = _distinct(pts, finite, n_starts, sep=0.1 * float(np.max(hi - lo)))
    opts = {"maxfev": maxfev, "xatol": 1e-3, "fatol": 1e-5}
    for i in starts:
        r = minimize(objective, pts[i], method="Nelder-Mead", options=opts)
        if r.fun < best:
            best_x, best = np.clip(r.x, lo, hi), float(r.fun)
    if math.isfinite(best):  # restart: Nelder-Mead stalls on the kinks of a max
        r = minimize(objective, best_x, method="Nelder-Mead", options=opts)
        if r.fun < best:
            best_x, best = np.clip(r.x, lo, hi), float(r.fun)
    return best_x, best, gamma_before


def _pick(rows: list[Any], axis: str) -> Any:
    return next(r for r in rows if r.axis == axis)


def tunable_gains(controller: Any, axis: str) -> tuple[str, ...]:
    """Return the gain names ``controller``'s record declares tunable on ``axis``.

    Raises
    ------
    TuningError
        If it declares none there.
    """
    names = tuple(g.name for g in getattr(controller, "tunable", {}).get(axis, ()))
    if not names:
        raise TuningError(
            f"controller '{controller.name}' declares no tunable gains on the {axis} axis "
            "(its record's `tunable`); name them with --params"
        )
    return names


def tune_sampled_controller(
    controller: Any,
    vehicle: VehicleParams,
    base_gains: Any,
    weights: Mapping[str, WeightSet],
    config: SimConfig | None = None,
    axes: tuple[str, ...] = TUNING_ORDER,
    params: Mapping[str, tuple[str, ...]] | None = None,
    seed: int = 0,
    **options: Any,
) -> list[SampledTuning]:
    """Tune every axis of ``axes`` in :data:`TUNING_ORDER`, each from the gains tuned before.

    Parameters
    ----------
    controller, vehicle, base_gains
        As :func:`tune_sampled_axis`.
    weights
        Axis -> the weights of its requirements.
    config
        Simulation settings (rates, delay).
    axes
        The axes to tune (any subset of :data:`TUNING_ORDER`).
    params
        Axis -> gain names; default the record's tunable gains of the axis.
    seed, options
        Passed on to :func:`tune_sampled_axis`.

    Returns
    -------
    list of SampledTuning
        One per axis, in tuning order; the last one's ``gains`` hold every tuned gain.
    """
    out: list[SampledTuning] = []
    gains = base_gains
    for axis in (a for a in TUNING_ORDER if a in axes):
        names = (params or {}).get(axis) or tunable_gains(controller, axis)
        r = tune_sampled_axis(
            controller, vehicle, gains, axis, names, weights[axis], config, seed=seed, **options
        )
        out.append(r)
        gains = r.gains
    return out
