"""Structured (fixed-structure) mixed-sensitivity H-infinity tuning: the thesis's systune step.

Problem (thesis 3.3, (3.47); docs/design.md, section 5): over the law's own parameters ``p``
(e.g. ``a1, a2`` of backstepping or ``a1, a2, lam`` of integral backstepping), with the
controller structure of :mod:`quadctl.tuning.laws`,

    minimise  gamma(p) = max( ||W_S S||_inf, ||W_T T||_inf, ||W_K KS||_inf )
    subject to  the closed loop (with the exact delay) is stable,  lo <= p <= hi.

Solver:

* The parameters are optimised as ``log p`` (positivity), clipped to ``[log lo, log hi]``
  with a penalty outside, so the search is unconstrained.
* ``gamma`` is non-smooth (a max of peaks whose frequency moves).  Each evaluation takes
  every weighted peak on a dense log grid and refines it by a parabola in ``(log w, log|.|)``
  through the grid maximum and its neighbours; an unstable loop (decided exactly,
  :mod:`quadctl.tuning.stability`) scores ``+inf``, never a finite norm.
* Global phase: a scrambled Sobol sample of the log-box; local phase: Nelder-Mead
  (derivative-free, copes with the kinks of the max) from the best few samples and any
  user seeds, then a restart from the best point.
* The result is re-evaluated with :func:`quadctl.tuning.norms.hinf_norm` (Brent refinement
  of every peak), which gives the reported gamma per requirement.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from quadctl.controllers.base import TunableGain
from quadctl.tuning.errors import TuningError
from quadctl.tuning.loops import Loop, PIDGains
from quadctl.tuning.norms import GRID_PER_DECADE, hinf_norm, log_grid
from quadctl.tuning.quasipoly import DelayTF, QuasiPoly
from quadctl.tuning.stability import rhp_root_count
from quadctl.tuning.weights import WeightSet

DEFAULT_BOUNDS = (TunableGain.lower, TunableGain.upper)
"""Default bounds of every Lyapunov parameter a_i, lambda [1/s or 1/s^2]."""


@dataclass(frozen=True)
class TuningProblem:
    """A structured tuning problem on one loop.

    Attributes
    ----------
    plant
        Plant ``P(s)`` of the loop (control -> output), possibly with delays.
    delay
        Measurement delay tau [s].
    weights
        The requirements' weights.
    names
        Parameter names (e.g. ``("a1", "a2")``).
    to_gains
        Map from the parameter vector (same order as ``names``) to the 2-DOF PID gains.
    bounds
        ``(lo, hi)`` per parameter, strictly positive.
    w
        Frequency grid [rad/s] for the objective.
    seeds
        Optional starting points (parameter vectors) added to the sampled ones.
    """

    plant: DelayTF
    delay: float
    weights: WeightSet
    names: tuple[str, ...]
    to_gains: Callable[[np.ndarray], PIDGains]
    bounds: tuple[tuple[float, float], ...]
    w: np.ndarray
    seeds: tuple[tuple[float, ...], ...] = ()

    def __post_init__(self) -> None:
        """Refuse the disturbance rejection D: this model has no disturbance input."""
        if self.weights.D is not None:
            raise TuningError(
                "requirement D (disturbance rejection) is tuned on the linearised simulated "
                "loop only: use --model sim, or drop [D] from the weights file"
            )

    def loop(self, params: np.ndarray, name: str = "") -> Loop:
        """Return the closed loop at ``params``."""
        return Loop(self.plant, self.to_gains(np.asarray(params, float)), self.delay, name)


def default_grid(weights: WeightSet, per_decade: int = GRID_PER_DECADE) -> np.ndarray:
    """Grid from 1e-2 x the lowest to 1e3 x the highest weight frequency [rad/s].

    The weight frequencies are w_B, w_BT, w_BK of first-order weights, or the pole/zero
    magnitudes of user weights.  Below ``1e-2 w_B`` every weighted map of these loops is
    flat or falling, and by ``1e3 w_BK`` it has reached its high-frequency limit.
    """
    freqs = []
    for name, wt in weights.items():
        sp = weights.specs.get(name)
        if sp is not None:
            freqs.append(sp.w)
            continue
        for c in (wt.num, wt.den):
            r = np.abs(np.roots(c)) if len(c) > 1 else np.zeros(0)
            freqs.extend(r[r > 0].tolist())
    lo, hi = min(freqs, default=1.0), max(freqs, default=1.0)
    return log_grid(lo * 1e-2, max(hi, 1.0) * 1e3, per_decade)


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    params
        Tuned parameters by name.
    gains
        The corresponding 2-DOF PID gains.
    gamma
        ``max`` of the requirement norms (``inf`` if no stabilising point was found).
    gammas
        Norm of each requirement (``"S"``, ``"T"``, ``"KS"``) at the optimum.
    w_peaks
        Frequency [rad/s] of each requirement's peak.
    n_evals
        Objective evaluations used.
    seconds
        Wall-clock time of the tuning [s].
    at_bound
        Parameter names that ended on a bound.
    """

    params: dict[str, float]
    gains: PIDGains
    gamma: float
    gammas: dict[str, float]
    w_peaks: dict[str, float]
    n_evals: int
    seconds: float
    at_bound: tuple[str, ...] = field(default=())


class _Objective:
    """Fast evaluation of ``gamma(log p)`` on a fixed grid (plant response precomputed)."""

    def __init__(self, problem: TuningProblem) -> None:
        self.p = problem
        w = problem.w
        s = 1j * w
        self.s = s
        self.pn = problem.plant.num(s)
        self.pd = problem.plant.den(s)
        self.d = np.exp(-s * problem.delay)
        self.wmag = [(n, wt.mag(w)) for n, wt in problem.weights.items()]
        self.h = float(np.log(w[1] / w[0]))
        self.lo = np.log([b[0] for b in problem.bounds])
        self.hi = np.log([b[1] for b in problem.bounds])
        self.delay_q = QuasiPoly.poly([1.0], problem.delay)
        self.n_evals = 0

    def _peak(self, m: np.ndarray) -> float:
        i = int(np.argmax(m))
        if 0 < i < m.size - 1:
            y0, y1, y2 = np.log(m[i - 1 : i + 2])
            den = y0 - 2.0 * y1 + y2
            if den < 0.0:
                return float(np.exp(y1 - (y0 - y2) ** 2 / (8.0 * den)))
        return float(m[i])

    def peaks(self, params: np.ndarray) -> list[float] | None:
        """Weighted grid peaks of each requirement, or None if the loop is not stable."""
        self.n_evals += 1
        g = self.p.to_gains(params)
        crn, cyn, cd = g.polys()
        s = self.s
        c_rn, c_yn, c_d = np.polyval(crn, s), np.polyval(cyn, s), np.polyval(cd, s)
        phi = self.pd * c_d + self.pn * c_yn * self.d
        phi_q = (
            self.p.plant.den * QuasiPoly.poly(cd)
            + self.p.plant.num * QuasiPoly.poly(cyn) * self.delay_q
        )
        if not rhp_root_count(phi_q, self.p.w, phi).stable:
            return None
        t = self.pn * c_rn / phi
        resp = {"T": t, "S": 1.0 - t, "KS": self.pd * c_rn / phi}
        return [self._peak(wm * np.abs(resp[n])) for n, wm in self.wmag]

    cap: float | None = None
    """Phase 2 (tie-break): minimise the sum of the norms subject to max <= cap."""

    def __call__(self, x: np.ndarray) -> float:
        xc = np.clip(x, self.lo, self.hi)
        pk = self.peaks(np.exp(xc))
        if pk is None:
            return float("inf")
        penalty = 10.0 * float(np.sum(np.abs(x - xc)))
        if self.cap is None:
            return max(pk) + penalty
        return sum(pk) + 1e3 * max(0.0, max(pk) - self.cap) + penalty


def tune(
    problem: TuningProblem,
    n_starts: int = 4,
    n_samples: int | None = None,
    seed: int = 0,
    maxfev: int | None = None,
    tie_break: bool = True,
    tie_tol: float = 2e-4,
) -> TuningResult:
    """Solve a structured mixed-sensitivity problem (module docstring for the method).

    Parameters
    ----------
    problem
        The problem.
    n_starts
        Number of Nelder-Mead runs started from the best Sobol samples.
    n_samples
        Sobol sample size (a power of two; default 16 per parameter, rounded up).
    seed
        Seed of the scrambled Sobol sequence (the result is deterministic given it).
    maxfev
        Evaluation budget of each Nelder-Mead run (default 150 per parameter).
    tie_break
        After minimising gamma, minimise the *sum* of the requirement norms while keeping
        ``gamma <= (1 + tie_tol) gamma*``.  The min-max is often degenerate (e.g. the
        position loop, where ``|W_T T|`` is pinned at ``1/M_T`` by ``T(0) = 1``); this picks
        the point of the optimal set that also improves the inactive requirements.
    tie_tol
        Relative slack on gamma allowed by the tie-break phase.

    Returns
    -------
    TuningResult
        ``gamma = inf`` and the best sample if no stabilising parameter was found.
    """
    t0 = time.perf_counter()
    obj = _Objective(problem)
    d = len(problem.names)
    if n_samples is None:
        n_samples = 16 * d
    m = int(np.ceil(np.log2(max(n_samples, 2))))
    u = qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)
    xs = obj.lo + u * (obj.hi - obj.lo)
    seeds = [np.log(np.clip(np.asarray(sd, float), *zip(*problem.bounds))) for sd in problem.seeds]
    if seeds:
        xs = np.vstack([np.array(seeds), xs])
    fs = np.array([obj(x) for x in xs])
    order = np.argsort(fs)
    starts = [xs[i] for i in order[:n_starts] if np.isfinite(fs[i])]
    starts += [x for x, f in zip(xs[: len(seeds)], fs[: len(seeds)]) if np.isfinite(f)]
    maxfev = maxfev or 150 * d
    best_x, best_f = xs[order[0]], float(fs[order[0]])
    for x0 in starts:
        res = _nelder_mead(obj, x0, 0.4, maxfev)
        if res.fun < best_f:
            best_x, best_f = res.x, float(res.fun)
    if np.isfinite(best_f):
        res = _nelder_mead(obj, best_x, 0.05, maxfev)
        if res.fun < best_f:
            best_x, best_f = res.x, float(res.fun)
    if tie_break and np.isfinite(best_f):
        obj.cap = best_f * (1.0 + tie_tol)
        f_best2 = obj(best_x)
        res = _nelder_mead(obj, best_x, 0.2, maxfev)
        if res.fun < f_best2:
            best_x = res.x
        obj.cap = None
    xc = np.clip(best_x, obj.lo, obj.hi)
    params = np.exp(xc)
    loop = problem.loop(params)
    gammas, w_peaks = {}, {}
    st = rhp_root_count(loop.phi, problem.w)
    for name, wt in problem.weights.items():
        r = hinf_norm(loop.closed_loop(name), wt, problem.w, stability=st)
        gammas[name], w_peaks[name] = r.value, r.w_peak
    at_bound = tuple(
        n
        for n, x, lo, hi in zip(problem.names, xc, obj.lo, obj.hi)
        if abs(x - lo) < 1e-3 or abs(x - hi) < 1e-3
    )
    return TuningResult(
        params=dict(zip(problem.names, params.tolist())),
        gains=problem.to_gains(params),
        gamma=max(gammas.values()) if st.stable else float("inf"),
        gammas=gammas,
        w_peaks=w_peaks,
        n_evals=obj.n_evals,
        seconds=time.perf_counter() - t0,
        at_bound=at_bound,
    )


def _nelder_mead(obj: _Objective, x0: np.ndarray, step: float, maxfev: int):  # noqa: ANN202
    d = x0.size
    simplex = np.vstack([x0] + [x0 + step * np.eye(d)[i] for i in range(d)])
    return minimize(
        obj,
        x0,
        method="Nelder-Mead",
        options={
            "initial_simplex": simplex,
            "xatol": 1e-5,
            "fatol": 1e-7,
            "maxfev": maxfev,
        },
    )
