"""Structured mixed-sensitivity H-infinity tuning on the linearised simulated loop.

The thesis's problem (3.47) (docs/design.md, section 5), posed on the discrete-time model of
the loop the simulator flies (:mod:`quadctl.tuning.linearise`: delay exact in samples,
motor lag, rotor damping, mixer, controller rate) instead of the continuous-time
``1/(s^2 (1 + T_m s))`` model: over the chosen gains ``p`` of any controller,

    minimise  gamma(p) = max( ||W_S S||, ||W_T T||, ||W_K KS|| )   (on the unit circle)
    subject to  every pole of the axis's closed loop inside the unit circle,

with, per attitude axis, ``T`` = reference -> angle, ``S = 1 - T`` (reference -> error)
and ``KS`` = reference -> moment command per unit inertia (the thesis's units, so its
weights of Tables 3.1/3.4 apply unchanged). The weights are evaluated at ``w`` on
``[1e-2, pi/dt)`` rad/s. Gains are searched as ``log p`` in the bounds: a scrambled
Sobol sample, then Nelder-Mead from the best samples (derivative-free: gamma is a max of
peaks). Each evaluation re-linearises (the Jacobian is compiled once; the gains are
traced arguments).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc
from threadpoolctl import threadpool_limits

from quadctl.sim.config import SimConfig
from quadctl.tuning.errors import TuningError
from quadctl.tuning.linearise import linearise
from quadctl.tuning.sampled import (
    LOOPS,
    _closed_loop_response,
    analyse_axes,
    frequency_grid,
    unstable_poles,
)
from quadctl.tuning.weights import WeightSet

_INERTIA_INDEX = {"L": 0, "M": 1, "N": 2}


@dataclass(frozen=True)
class SampledTuning:
    """Outcome of :func:`tune_sampled_axis`.

    Attributes
    ----------
    gains
        The full gain set with the tuned values.
    params
        Tuned gain values by name.
    gamma, gammas
        ``max`` of the weighted norms and each requirement's norm at the optimum.
    before, after
        :class:`quadctl.tuning.sampled.AxisAnalysis` of the axis with the starting and the
        tuned gains.
    n_evals, seconds
        Objective evaluations and wall-clock time [s].
    """

    gains: Any
    params: dict[str, float]
    gamma: float
    gammas: dict[str, float]
    before: Any
    after: Any
    n_evals: int
    seconds: float


def _axis_row(loop: str, axis: str) -> tuple[str, str, str]:
    for ax, ch, ref, out in LOOPS[loop]:
        if ax == axis:
            return ch, ref, out
    raise TuningError(
        f"unknown axis '{axis}' of the {loop} loop; use one of {[a[0] for a in LOOPS[loop]]}"
    )


def weighted_norms(controller: Any, vehicle: Any, gains: Any, cfg: SimConfig, axis: str,  # noqa: ANN401
                   weights: WeightSet, w: np.ndarray) -> dict[str, float] | None:  # fmt: skip
    """Weighted peaks ``||W_X X||`` on ``w`` of one attitude axis; None if it is unstable."""
    ch, ref, out = _axis_row("attitude", axis)
    lin = linearise(controller, vehicle, gains, dataclasses.replace(cfg, attitude_only=True))
    if unstable_poles(lin, ch, tol=-1e-12):
        return None
    g = _closed_loop_response(lin, w, [ref], [out, f"cmd_{ch}"])
    t = g[:, 0, 0]
    resp = {"T": t, "S": 1.0 - t, "KS": g[:, 1, 0] / float(vehicle.inertia[_INERTIA_INDEX[ch]])}
    return {n: float(np.max(wt.mag(w) * np.abs(resp[n]))) for n, wt in weights.items()}


def tune_sampled_axis(
    controller: Any,  # noqa: ANN401
    vehicle: Any,  # noqa: ANN401
    base_gains: Any,  # noqa: ANN401
    axis: str,
    names: tuple[str, ...],
    weights: WeightSet,
    config: SimConfig | None = None,
    bounds: tuple[float, float] = (0.01, 100.0),
    n_samples: int | None = None,
    n_starts: int = 2,
    seed: int = 0,
    maxfev: int = 120,
) -> SampledTuning:
    """Tune the gains ``names`` of one attitude axis on the linearised simulated loop.

    Parameters
    ----------
    controller, vehicle, base_gains
        Registered controller (or ``Controller``), ``VehicleParams`` and the starting gain
        set (its other gains stay).
    axis
        ``"roll"``, ``"pitch"`` or ``"yaw"``.
    names
        Gain field names to tune (e.g. ``("a1", "a2")``).
    weights
        The requirements' weights (e.g. :func:`quadctl.tuning.weights.thesis_weights`).
    config
        Simulation settings (rate, delay); the attitude-only mode is set here.
    bounds
        Common ``(lo, hi)`` of every tuned gain (> 0).
    n_samples, n_starts, seed, maxfev
        Sobol sample size (default 8 per gain), Nelder-Mead runs, seed, budget per run.
    """
    t0 = time.perf_counter()
    cfg = config or SimConfig()
    _axis_row("attitude", axis)
    unknown = [n for n in names if n not in {f.name for f in dataclasses.fields(base_gains)}]
    if unknown or not names:
        raise TuningError(
            f"gains {unknown or names} are not tunable fields of {type(base_gains).__name__}"
        )
    lo, hi = math.log(bounds[0]), math.log(bounds[1])
    w = frequency_grid(cfg.control_period, per_decade=40)
    n_evals = 0

    def gains_at(x: np.ndarray) -> Any:  # noqa: ANN401
        return dataclasses.replace(
            base_gains, **{n: np.float64(math.exp(v)) for n, v in zip(names, x)}
        )

    def objective(x: np.ndarray) -> float:
        nonlocal n_evals
        n_evals += 1
        xc = np.clip(x, lo, hi)
        pk = weighted_norms(controller, vehicle, gains_at(xc), cfg, axis, weights, w)
        if pk is None:
            return float("inf")
        return max(pk.values()) + 10.0 * float(np.sum(np.abs(x - xc)))

    with threadpool_limits(limits=1, user_api="blas"):
        x0 = np.log([float(getattr(base_gains, n)) for n in names])
        d = len(names)
        sample = qmc.Sobol(d, scramble=True, seed=seed).random(n_samples or 8 * d)
        pts = [np.clip(x0, lo, hi)] + [lo + (hi - lo) * s for s in sample]
        vals = [objective(p) for p in pts]
        order = np.argsort(vals)
        best_x, best = pts[int(order[0])], float(vals[int(order[0])])
        for i in order[:n_starts]:
            if not math.isfinite(vals[int(i)]):
                continue
            r = minimize(objective, pts[int(i)], method="Nelder-Mead",
                         options={"maxfev": maxfev, "xatol": 1e-3, "fatol": 1e-4})  # fmt: skip
            if r.fun < best:
                best_x, best = np.clip(r.x, lo, hi), float(r.fun)
        if not math.isfinite(best):
            raise TuningError(f"no stabilising {names} found for the {axis} axis in {bounds}")
        tuned = gains_at(best_x)
        gammas = weighted_norms(controller, vehicle, tuned, cfg, axis, weights, w)
        att = dataclasses.replace(cfg, attitude_only=True)
        pick = {
            a.axis: a
            for a in analyse_axes(linearise(controller, vehicle, base_gains, att), "attitude")
        }
        before = pick[axis]
        after = {
            a.axis: a for a in analyse_axes(linearise(controller, vehicle, tuned, att), "attitude")
        }[axis]
    return SampledTuning(
        gains=tuned,
        params={n: float(getattr(tuned, n)) for n in names},
        gamma=max(gammas.values()),
        gammas=gammas,
        before=before,
        after=after,
        n_evals=n_evals,
        seconds=time.perf_counter() - t0,
    )
