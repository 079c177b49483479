"""Tests of the structured H-infinity solver.

The structured H-infinity solver: a problem with an analytic optimum, a brute-force
cross-check, infeasibility, and the thesis's gain sets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadctl.tuning import (
    DelayTF,
    TuningProblem,
    analyze_thesis,
    attitude_loop,
    backstepping_pd,
    backstepping_pd_as_printed,
    build_loop,
    integral_backstepping_pid,
    integral_backstepping_pid_as_printed,
    preset_gains,
    rhp_root_count,
    thesis_weights,
    tune,
    tune_axis,
)
from quadctl.tuning.loops import PIDGains, attitude_plant
from quadctl.tuning.tuner import _Objective, default_grid
from quadctl.tuning.weights import Weight, WeightSet

# --- a problem with an analytic answer -------------------------------------------------
# Plant 1/s, P control u = k (r - y): S = s/(s + k), KS = k s/(s + k).
# W_S = wS/(s + eps):  ||W_S S|| = wS/(k + eps)  (peak at w = sqrt(eps k)),
# W_K = 1/kmax:        ||W_K KS|| = k/kmax       (the limit w -> inf).
# min_k max(.,.) is where they are equal: k* = (-eps + sqrt(eps^2 + 4 wS kmax))/2.
WS, EPS, KMAX = 2.0, 0.1, 10.0
K_STAR = (-EPS + math.sqrt(EPS**2 + 4 * WS * KMAX)) / 2
GAMMA_STAR = K_STAR / KMAX


def _analytic_problem() -> TuningProblem:
    ws = WeightSet(
        S=Weight(np.array([WS]), np.array([1.0, EPS]), "wS/(s+eps)"),
        T=None,
        KS=Weight(np.array([1.0]), np.array([KMAX]), "1/kmax"),
    )
    return TuningProblem(
        plant=DelayTF.rational([1.0], [1.0, 0.0]),
        delay=0.0,
        weights=ws,
        names=("k",),
        to_gains=lambda p: PIDGains(kp=float(p[0]), kd=0.0),
        bounds=((0.01, 1000.0),),
        w=default_grid(ws),
    )


def test_solver_finds_the_analytic_optimum() -> None:
    """k* = 4.4224, gamma* = 0.44224 (closed form above).

    Tolerances: gamma rtol 1e-5 and k rtol 1e-4. The objective's peak of W_S S is a
    parabolic fit on a 60-per-decade grid (relative error ~1e-6 at this smooth peak) and
    the grid ends 1e3 rad/s (KS limit under-estimated by (k/w)^2/2 ~ 1e-5); the reported
    gamma is recomputed with Brent-refined peaks.
    """
    res = tune(_analytic_problem(), tie_break=False)
    assert res.params["k"] == pytest.approx(K_STAR, rel=1e-4)
    assert res.gamma == pytest.approx(GAMMA_STAR, rel=1e-5)
    assert res.gammas["S"] == pytest.approx(res.gammas["KS"], rel=1e-4)  # both active


def test_tie_break_stays_within_its_slack() -> None:
    """Tie break stays within its slack.

    With the tie-break phase gamma may rise by at most tie_tol = 2e-4 (its definition),
    plus the 1e-5 grid error of the objective.
    """
    res = tune(_analytic_problem(), tie_break=True)
    assert GAMMA_STAR * (1 - 1e-5) <= res.gamma <= GAMMA_STAR * (1 + 2e-4 + 1e-5)


def test_multistart_matches_brute_force_on_the_backstepping_problem() -> None:
    """Multistart matches brute force on the backstepping problem.

    Attitude backstepping with delay and the thesis weights: the tuner's gamma is not
    worse than the best of a 45 x 45 log-grid search over [0.5, 50]^2 (+2e-3 for the
    grid-based objective), and that optimum lies at a1 = a2 (the fold of
    (a1, a2) -> (K_P, K_D), as in the thesis's Table 3.2).
    """
    ws = thesis_weights("backstepping", "attitude")
    pb = TuningProblem(
        attitude_plant(), 0.02, ws, ("a1", "a2"), lambda p: backstepping_pd(*p),
        ((0.01, 100.0),) * 2, default_grid(ws),
    )  # fmt: skip
    obj = _Objective(pb)
    grid = np.linspace(np.log(0.5), np.log(50.0), 45)
    brute = min(obj(np.array([x, y])) for x in grid for y in grid)
    res = tune(pb, tie_break=False)
    assert res.gamma <= brute + 2e-3
    assert res.params["a1"] == pytest.approx(res.params["a2"], rel=1e-2)


def test_no_stabilising_parameter_gives_infinite_gamma() -> None:
    """No stabilising parameter gives infinite gamma.

    With the (3.43) typo K_P = 1 - a1^2 and a1 >= 2 (K_P <= -3) every loop is unstable:
    the tuner must report gamma = inf, never a finite norm.
    """
    ws = thesis_weights("backstepping", "attitude")
    pb = TuningProblem(
        attitude_plant(), 0.02, ws, ("a1", "a2"), lambda p: backstepping_pd_as_printed(*p),
        ((2.0, 100.0),) * 2, default_grid(ws),
    )  # fmt: skip
    res = tune(pb, n_samples=16, n_starts=1)
    assert res.gamma == float("inf")


@pytest.mark.slow
def test_tuned_parameters_respect_bounds_and_improve_on_the_thesis() -> None:
    """Tuned parameters respect bounds and improve on the thesis.

    Integral backstepping, pitch: every parameter within [0.01, 100] (bounds are exact:
    the solver clips), and gamma <= the thesis Table 3.5 values' gamma (the thesis point
    is one of the seeds, so the tuner can only improve on it; 1e-9 for rounding).
    """
    at = tune_axis("integral-backstepping", "pitch", with_step=False)
    for v in at.result.params.values():
        assert 0.01 <= v <= 100.0
    assert at.result.gamma <= max(at.reference_gammas.values()) + 1e-9
    assert rhp_root_count(at.loop.phi).stable


THESIS_SETS = {
    "backstepping": ("roll", "pitch", "yaw", "x", "y", "z"),  # Tables 3.2, 3.3
    "integral-backstepping": ("roll", "pitch", "yaw", "x", "y", "z"),  # Tables 3.5, 3.3
}


@pytest.mark.parametrize("controller", sorted(THESIS_SETS))
def test_thesis_gain_sets_give_stable_loops(controller: str) -> None:
    """Thesis gain sets give stable loops.

    Tables 3.2, 3.3, 3.5 with the thesis's tuning model (0.02 s delay, motor lag,
    unit-gain inner loop for x/y) are stable on every axis, and so are the real cascades
    (analysed with the exact delay).
    """
    g = preset_gains(controller)
    for ax in THESIS_SETS[controller]:
        assert rhp_root_count(build_loop(controller, ax, g, inner="unit").phi).stable, ax
    res = analyze_thesis(controller, axes=("x", "y"))
    assert all(a.metrics.stable for a in res.values())


def test_thesis_sign_typos_destabilise() -> None:
    """Thesis sign typos destabilise.

    The printed (3.43)/(3.44) form K_P = 1 - a1^2 and (3.56) K_P = 1 + lam - a1 a2 make
    K_P negative for the thesis's values: the loops are unstable (the corrected laws, same
    numbers, are stable -- previous test).
    """
    for a, b in ((6.271, 6.271), (5.716, 5.716)):
        assert not rhp_root_count(attitude_loop(backstepping_pd_as_printed(a, b)).phi).stable
        assert rhp_root_count(attitude_loop(backstepping_pd(a, b)).phi).stable
    for a, b, lam in ((7.3033, 7.3007, 0.010), (2.0960, 6.3184, 20.613)):
        assert not rhp_root_count(
            attitude_loop(integral_backstepping_pid_as_printed(a, b, lam)).phi
        ).stable
        assert rhp_root_count(attitude_loop(integral_backstepping_pid(a, b, lam)).phi).stable


def test_cascade_margins_are_worse_than_the_unit_gain_model() -> None:
    """Cascade margins are worse than the unit gain model.

    The thesis's x gains (Table 3.3) look robust on the unit-gain model (PM ~ 80 deg)
    but the real cascade with the Table 3.2 attitude loop has a small phase margin
    (< 15 deg): the numbers differ by far more than any numerical error.
    """
    a = analyze_thesis("backstepping", axes=("x",))["x"]
    assert a.unit_metrics.margins.phase_margin > 70.0
    assert a.metrics.margins.phase_margin < 15.0
