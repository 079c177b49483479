"""Tests of the tuning step's loop models.

Loop models of the tuning step: quasi-polynomial algebra, closed-form frequency
responses, the laws' linearisations, weights (thesis 3.3, docs/design.md, sections 4-5).
"""

from __future__ import annotations

import numpy as np
import pytest

from quadctl.tuning import (
    DelayTF,
    QuasiPoly,
    attitude_loop,
    backstepping_pd,
    integral_backstepping_pid,
    position_loop,
)
from quadctl.tuning.laws import axis_pid
from quadctl.tuning.loops import MOTOR_TIME_CONSTANT, PIDGains
from quadctl.tuning.weights import complementary_weight, control_weight, sensitivity_weight

TM = MOTOR_TIME_CONSTANT
W = np.array([0.01, 0.3, 1.0, 3.7, 10.0, 42.0, 300.0])  # rad/s, spans the loops' bands


def test_quasipoly_algebra_matches_direct_evaluation() -> None:
    """(2s + 1) e^{-0.1 s} * (s - 3) + s^2 evaluated two ways.

    Tolerance rtol 1e-13: the same arithmetic in a different order (float64 rounding).
    """
    a = QuasiPoly.poly([2.0, 1.0], 0.1)
    b = QuasiPoly.poly([1.0, -3.0])
    c = QuasiPoly.poly([1.0, 0.0, 0.0])
    q = a * b + c
    s = 1j * W
    direct = (2 * s + 1) * np.exp(-0.1 * s) * (s - 3) + s**2
    np.testing.assert_allclose(q(s), direct, rtol=1e-13)
    # the delayed term (2s+1)(s-3) has the degree of the delay-free s^2: neutral type
    assert not q.is_retarded


def test_retarded_and_neutral_types_are_told_apart() -> None:
    """s^2 + (2s+1) e^{-s} is retarded; s^2 + s^2 e^{-s} is neutral (exact structural test)."""
    assert (QuasiPoly.poly([1.0, 0.0, 0.0]) + QuasiPoly.poly([2.0, 1.0], 1.0)).is_retarded
    assert not (QuasiPoly.poly([1.0, 0.0, 0.0]) + QuasiPoly.poly([1.0, 0.0, 0.0], 1.0)).is_retarded


def test_equal_delays_merge_and_cancel() -> None:
    """P e^{-s h} - p e^{-s h} is the zero quasi-polynomial (exact: identical coefficients)."""
    p = QuasiPoly.poly([1.0, 2.0], 0.3)
    assert (p - p).is_zero


def test_pade_of_pure_delay_tracks_exact_phase() -> None:
    """(6,6) Pade of e^{-0.02 s} vs exact at w <= 100 rad/s.

    Tolerance 1e-9 absolute: the Pade error of order (w tau)^13 / const is below 1e-10
    for w tau <= 2.
    """
    d = DelayTF.delay(0.02)
    num, den = d.pade(6)
    s = 1j * np.array([1.0, 10.0, 50.0, 100.0])
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), d(s), atol=1e-9)


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_attitude_loop_frequency_responses_closed_form(tau: float) -> None:
    """S, T, KS, L of the PD loop against the formulas of loops.py written out by hand.

    P = 1/(s^2 (1 + Tm s)), u = K_P (r - y_m) - K_D s y_m, y_m = e^{-s tau} y.
    Tolerance rtol 1e-12: both sides are direct float64 evaluations of the same rational
    expression (different association only).
    """
    kp, kd = 40.325441, 12.542
    lp = attitude_loop(PIDGains(kp, kd), delay=tau)
    s = 1j * W
    p = 1.0 / (s**2 * (1.0 + TM * s))
    dly = np.exp(-s * tau)
    den = 1.0 + p * (kp + kd * s) * dly
    t = p * kp / den
    np.testing.assert_allclose(lp.T.freqresp(W), t, rtol=1e-12)
    np.testing.assert_allclose(lp.S.freqresp(W), 1.0 - t, rtol=1e-12)
    np.testing.assert_allclose(lp.KS.freqresp(W), kp / den, rtol=1e-12)
    np.testing.assert_allclose(lp.L.freqresp(W), p * (kp + kd * s) * dly, rtol=1e-12)
    np.testing.assert_allclose(lp.So.freqresp(W), 1.0 / den, rtol=1e-12)


def test_low_frequency_error_leads_by_the_delay() -> None:
    """Low frequency error leads by the delay.

    The loop regulates the *measured* output, so the true output leads it by tau:
    S = 1 - T ~ (K_D/K_P - tau) s for the PD and ~ -tau s with integral action (derived
    by expanding Phi - P_n C_rn in powers of s).

    Tolerances: rtol 2e-3, the size of the neglected next term at the test frequency
    (PD: (..)/(..) w ~ 1e-5; PID: (K_D - K_P tau)/(K_I tau) w = 9e3 w ~ 1e-3 at w = 1e-7),
    far above the float64 cancellation error (~1e-7 relative).
    """
    tau = 0.02
    pd = backstepping_pd(6.271, 6.271)
    w = np.array([1e-6])
    np.testing.assert_allclose(
        attitude_loop(pd, delay=tau).S.freqresp(w)[0], (pd.kd / pd.kp - tau) * 1j * w[0], rtol=2e-3
    )
    g = integral_backstepping_pid(7.3033, 7.3007, 0.01)
    lp = attitude_loop(g, delay=tau)
    w = np.array([1e-7])
    np.testing.assert_allclose(lp.S.freqresp(w)[0], -tau * 1j * w[0], rtol=2e-3)
    assert abs(lp.T.freqresp(w)[0] - 1.0) < 1e-6  # T(0) = 1 (integral action)


def test_ks_high_frequency_limit_is_kp() -> None:
    """KS = C_r / (1 + L) -> K_P as w -> inf (L -> 0, K_I/(K_P s) -> 0).

    Tolerance rtol 1e-6 at 1e6 rad/s: |L| ~ K_D/(Tm w^2) ~ 2e-10 and K_I/(K_P w) ~ 1e-9.
    """
    g = integral_backstepping_pid(7.3033, 7.3007, 0.01)
    lp = attitude_loop(g, delay=0.02)
    np.testing.assert_allclose(abs(lp.KS.freqresp(np.array([1e6]))[0]), g.kp, rtol=1e-6)


def test_cascade_plant_is_inner_T_over_s2() -> None:
    """X plant with the real inner loop = T_pitch(s)/s^2 (rtol 1e-12, same arithmetic)."""
    inner = attitude_loop(backstepping_pd(6.271, 6.271))
    outer = position_loop("x", backstepping_pd(0.014, 7.88), inner)
    s = 1j * W
    np.testing.assert_allclose(outer.plant(s), inner.T(s) / s**2, rtol=1e-12)
    unit = position_loop("x", backstepping_pd(0.014, 7.88), None)
    np.testing.assert_allclose(unit.plant(s), 1.0 / s**2, rtol=1e-14)
    z = position_loop("z", backstepping_pd(6.983, 0.01), inner)  # inner ignored for z
    np.testing.assert_allclose(z.plant(s), 1.0 / (s**2 * (1 + TM * s)), rtol=1e-14)


def test_backstepping_pd_gains_eq_3_44() -> None:
    """K_P = 1 + a1 a2, K_D = a1 + a2 (exact arithmetic on these inputs, rtol 1e-15)."""
    g = backstepping_pd(6.271, 6.271)
    assert g.kp == pytest.approx(1 + 6.271**2, rel=1e-15)
    assert g.kd == pytest.approx(12.542, rel=1e-15)
    assert g.ki == 0.0
    h = integral_backstepping_pid(2.0960, 6.3184, 20.613)
    assert (h.kp, h.kd, h.ki) == pytest.approx(
        (1 + 20.613 + 2.096 * 6.3184, 8.4144, 20.613 * 6.3184), rel=1e-15
    )


def test_geometric_linearisation_divides_by_inertia_and_mass(flyart) -> None:
    """K_P = kR/Ixx, K_D = kw/Ixx; position kx/m, kv/m (rtol 1e-15: one division)."""
    g = {"kR1": 1.0, "kw1": 0.1, "kR2": 1.0, "kw2": 0.1, "kR3": 1.0, "kw3": 0.1,
         "kx": 3.0, "kvx": 2.0, "ky": 3.0, "kvy": 2.0, "kz": 3.0, "kvz": 2.0}  # fmt: skip
    r = axis_pid("geometric", "roll", g, flyart)
    assert (r.kp, r.kd) == pytest.approx((1.0 / 0.012, 0.1 / 0.012), rel=1e-15)
    y = axis_pid("geometric", "yaw", g, flyart)
    assert y.kp == pytest.approx(1.0 / 0.022, rel=1e-15)
    x = axis_pid("geometric", "x", g, flyart)
    assert (x.kp, x.kd) == pytest.approx((3.0, 2.0), rel=1e-15)


def test_first_order_weights_limits_and_crossings() -> None:
    """First order weights limits and crossings.

    |W_S(0)| = 1/A, |W_S(inf)| = 1/M, |W_S(j wB)| = sqrt(1/M^2 + 1)/sqrt(1 + A^2);
    |1/W_T| = M at DC, A at HF; |1/W_K| = M at DC, A at HF.

    Tolerances: rtol 1e-12 for exact evaluations; 1e-6 for the limits taken at
    1e-9 / 1e9 rad/s (next term of relative size w/wB or wB/w).
    """
    ws = sensitivity_weight(3.0, 2.0, 1e-3)
    assert ws.mag(np.array([1e-9]))[0] == pytest.approx(1e3, rel=1e-6)
    assert ws.mag(np.array([1e9]))[0] == pytest.approx(0.5, rel=1e-6)
    assert ws.mag(np.array([3.0]))[0] == pytest.approx(
        np.sqrt(0.25 + 1) / np.sqrt(1 + 1e-6), rel=1e-12
    )
    wt = complementary_weight(7.0, 1.25, 1e-3)
    assert 1 / wt.mag(np.array([1e-9]))[0] == pytest.approx(1.25, rel=1e-6)
    assert 1 / wt.mag(np.array([1e12]))[0] == pytest.approx(1e-3, rel=1e-6)
    wk = control_weight(18.09, 150.0, 45.0)
    assert 1 / wk.mag(np.array([1e-9]))[0] == pytest.approx(150.0, rel=1e-6)
    assert 1 / wk.mag(np.array([1e12]))[0] == pytest.approx(45.0, rel=1e-6)
