"""H-infinity norms with exact delay, cross-checked against python-control.

With slycot installed (test extra), python-control's ``linfnorm`` (SLICOT AB13DD) gives an
independent reference on the Pade-approximated loop; without it the reference is
python-control's frequency response on a dense grid.
"""

from __future__ import annotations

import importlib.util
import warnings

import control
import numpy as np
import pytest

from quadctl.tuning import (
    attitude_loop,
    backstepping_pd,
    backstepping_pd_as_printed,
    hinf_norm,
    integral_backstepping_pid,
)
from quadctl.tuning.norms import grid_peak, log_grid
from quadctl.tuning.quasipoly import DelayTF
from quadctl.tuning.weights import thesis_weights

HAVE_SLYCOT = importlib.util.find_spec("slycot") is not None
needs_slycot = pytest.mark.skipif(not HAVE_SLYCOT, reason="slycot not installed (test extra)")

PADE = 8  # Pade order of the reference models: error < 1e-12 in phase below 100 rad/s
LOOPS = {
    "bs-thesis": attitude_loop(backstepping_pd(6.271, 6.271)),
    "ibs-thesis-yaw": attitude_loop(integral_backstepping_pid(2.0960, 6.3184, 20.613)),
}


def _pade_tf(tf: DelayTF) -> control.TransferFunction:
    num, den = tf.pade(PADE)
    return control.tf(num, den)


def _weighted(name: str, lp, ws):
    f = lp.closed_loop(name)
    wt = getattr(ws, name)
    return f, wt, _pade_tf(f) * control.tf(wt.num, wt.den)


@needs_slycot
@pytest.mark.parametrize("loop", sorted(LOOPS))
@pytest.mark.parametrize("req", ["S", "T", "KS"])
def test_weighted_norms_match_slycot_linfnorm(loop: str, req: str) -> None:
    """||W F||_inf with the exact delay vs SLICOT AB13DD on the Pade(8) model.

    Tolerance rtol 1e-6: AB13DD is run at tol 1e-10; our peak is Brent-refined to
    xatol 1e-9 in log w; the Pade(8) phase error at the peak frequencies (< 20 rad/s,
    w tau < 0.4) is below 1e-15, so the two must agree to the refinement accuracy.
    The loops are stable, so L-infinity = H-infinity here.
    """
    lp = LOOPS[loop]
    ws = thesis_weights("backstepping", "attitude")
    f, wt, g = _weighted(req, lp, ws)
    ref, _ = control.linfnorm(g, tol=1e-10)
    ours = hinf_norm(f, wt).value
    assert ours == pytest.approx(ref, rel=1e-6)


@pytest.mark.parametrize("loop", sorted(LOOPS))
def test_norms_match_python_control_frequency_response(loop: str) -> None:
    """Norms match python control frequency response.

    Without slycot: our refined peak vs python-control's frequency response of the Pade
    model on a 4000-point grid. Ours must be >= the grid maximum (it refines it), minus
    1e-9 for rounding, and within 1e-3 of it (the relative loss of a 4000-point grid
    on a peak of this sharpness).
    """
    lp = LOOPS[loop]
    ws = thesis_weights("backstepping", "attitude")
    w = np.geomspace(1e-2, 1e4, 4000)
    for req in ("S", "T", "KS"):
        f, wt, g = _weighted(req, lp, ws)
        ref = float(np.max(control.frequency_response(g, w).magnitude))
        ours = hinf_norm(f, wt).value
        assert ours >= ref * (1 - 1e-9)
        assert ours == pytest.approx(ref, rel=1e-3)


def test_unstable_loop_has_infinite_hinf_norm_not_linf() -> None:
    """Unstable loop has infinite hinf norm not linf.

    The (3.43) typo (K_P = 1 - a1^2 < 0) closes an unstable loop: ``hinf_norm`` is inf,
    while python-control's ``system_norm(..., 'inf')`` returns a finite L-infinity norm
    for the same (Pade) system without complaint -- the pitfall the tuner must avoid.
    """
    lp = attitude_loop(backstepping_pd_as_printed(6.271, 6.271))
    r = hinf_norm(lp.T)
    assert r.value == float("inf") and not r.stability.stable
    g = _pade_tf(lp.T)
    assert np.max(np.real(g.poles())) > 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        linf = control.system_norm(g, p="inf", method="scipy")
    assert np.isfinite(linf)
    if HAVE_SLYCOT:
        assert np.isfinite(control.linfnorm(g)[0])


def test_grid_peak_refines_a_sharp_resonance() -> None:
    """Grid peak refines a sharp resonance.

    1/(s^2 + 2 zeta s + 1), zeta = 1e-3: peak 1/(2 zeta sqrt(1 - zeta^2)) at
    w = sqrt(1 - 2 zeta^2). A 60-per-decade grid alone misses it by ~25 %; after the
    Brent refinement the error must be below 1e-8 relative (xatol 1e-9 in log w).
    """
    z = 1e-3
    tf = DelayTF.rational([1.0], [1.0, 2 * z, 1.0])
    w = log_grid(1.3e-2, 1.1e2, 60)  # no grid point near w = 1
    exact = 1.0 / (2 * z * np.sqrt(1 - z**2))
    assert np.max(np.abs(tf.freqresp(w))) < 0.9 * exact
    v, wp = grid_peak(lambda x: np.abs(tf.freqresp(x)), w)
    assert v == pytest.approx(exact, rel=1e-8)
    assert wp == pytest.approx(np.sqrt(1 - 2 * z**2), rel=1e-6)


def test_high_frequency_limit_is_the_supremum() -> None:
    """High frequency limit is the supremum.

    F = s/(s + 1) has its supremum 1 only in the limit w -> inf (as |W_K KS| -> K_P/A_K
    in the attitude loop). On a grid ending at 100 rad/s the grid alone gives 1 - 5e-5;
    the far-out point of ``hinf_norm`` (1e4 x the grid end) brings it within 1e-8.
    """
    tf = DelayTF.rational([1.0, 0.0], [1.0, 1.0])
    r = hinf_norm(tf, w=log_grid(1e-2, 1e2, 60))
    assert r.value == pytest.approx(1.0, rel=1e-8)
