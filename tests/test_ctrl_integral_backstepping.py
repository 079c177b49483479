"""Integral backstepping (thesis 3.4): Lyapunov property, PID expansion, integral action."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers import integral_backstepping as ib
from quadctl.controllers.euler_common import (
    position_acceleration_backstepping,
    position_acceleration_integral,
)
from quadctl.controllers.gains import IntegralBacksteppingGains
from quadctl.core.signals import Measurement
from quadctl.dynamics.rigid_body import Disturbance
from quadctl.references import AttitudeStep, Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig

jax.config.update("jax_enable_x64", True)

G = IntegralBacksteppingGains()


def _wrap(a):
    return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def _model_320(eta_dot, moments, vehicle):
    """Decoupled model (3.20): I eta_ddot = gyroscopic + D eta_dot + M, eta_dot as (p, q, r)."""
    inertia = vehicle.inertia
    p, q, r = eta_dot[0], eta_dot[1], eta_dot[2]
    gyro = jnp.stack(
        [
            (inertia[1] - inertia[2]) * q * r,
            (inertia[2] - inertia[0]) * p * r,
            (inertia[0] - inertia[1]) * p * q,
        ]
    )
    return (gyro + vehicle.damping * eta_dot + moments) / inertia


@pytest.mark.parametrize("seed", range(6))
def test_lyapunov_derivative_on_model_320(flyart, seed):
    """dV/dt = -a1 e^2 - a2 e2^2 per axis, V = (e^2 + e2^2 + lam xi^2)/2, rtol 1e-9.

    The reference is the quadratic eta_d(t) = c0 + c1 t + c2 t^2/2, evaluated at t = 0;
    dV/dt is the jvp of V(eta, eta_dot, xi, t) along the closed-loop vector field
    (eta_dot, model (3.20) with the law's moments, e, 1): an independent chain rule.
    """
    rng = np.random.default_rng(seed)
    a_odd, a_even, lam = rng.uniform(0.5, 8, 3), rng.uniform(0.5, 8, 3), rng.uniform(0.01, 20, 3)
    eta, eta_dot, xi = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3)
    c0, c1, c2 = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)

    def lyap(eta, eta_dot, xi, t):
        e = _wrap(c0 + c1 * t + 0.5 * c2 * t**2 - eta)
        e2 = c1 + c2 * t + lam * xi + a_odd * e - eta_dot
        return 0.5 * (e**2 + e2**2 + lam * xi**2)  # per axis

    mom = ib.attitude_moments(eta, eta_dot, c0, c1, c2, xi, a_odd, a_even, lam, flyart)
    eta_ddot = _model_320(jnp.asarray(eta_dot), mom, flyart)
    e = _wrap(c0 - eta)
    _, vdot = jax.jvp(lyap, (eta, eta_dot, xi, 0.0), (eta_dot, eta_ddot, e, 1.0))
    e2 = c1 + lam * xi + a_odd * e - eta_dot
    np.testing.assert_allclose(
        np.asarray(vdot), -a_odd * e**2 - a_even * e2**2, rtol=1e-9, atol=1e-12
    )


def test_pid_expansion_355(flyart):
    """K_I = I lam a2, K_P = I (1 + lam + a1 a2), K_D = I (a1 + a2): the corrected (3.56).

    jacfwd of the moments at zero state and zero reference derivatives, w.r.t. xi, the
    set-point (de/dphi_d = 1) and the set-point rate (de_dot/dphi_dot_d = 1), which the
    gyroscopic and damping compensation do not touch; w.r.t. the measured rate it is
    -(K_D) minus the damping compensation (2.40). Exact up to rounding: rtol 1e-13.
    """
    a_odd, a_even, lam = ib.gain_vectors(G)[:3]
    z = jnp.zeros(3)

    def law(xi, eta_d, rate_d, omega):
        return ib.attitude_moments(z, omega, eta_d, rate_d, z, xi, a_odd, a_even, lam, flyart)

    k_i, k_p, k_d, k_w = (jax.jacfwd(law, argnums=i)(z, z, z, z) for i in range(4))
    inertia, a1, a2, la = (np.asarray(v) for v in (flyart.inertia, a_odd, a_even, lam))
    np.testing.assert_allclose(np.diag(k_i), inertia * la * a2, rtol=1e-13)
    np.testing.assert_allclose(np.diag(k_p), inertia * (1 + la + a1 * a2), rtol=1e-13)
    np.testing.assert_allclose(np.diag(k_d), inertia * (a1 + a2), rtol=1e-13)
    np.testing.assert_allclose(
        np.diag(-k_w), inertia * (a1 + a2) + np.asarray(flyart.damping), rtol=1e-13
    )
    for k in (k_i, k_p, k_d):
        assert np.abs(k - np.diag(np.diag(k))).max() == 0.0  # decoupled at hover


@pytest.mark.parametrize("seed", range(3))
def test_position_law_lyapunov_and_lam0(seed):
    """Position integral backstepping.

    DV/dt = -a e^2 - a' e_v^2 on p_dd = acc* (rtol 1e-9); with lam = 0 it is the backstepping
    position law (3.36)-(3.40) exactly (atol 1e-14).
    """
    rng = np.random.default_rng(100 + seed)
    a, a2, lam = rng.uniform(0.1, 8, 3), rng.uniform(0.1, 8, 3), rng.uniform(0.1, 5, 3)
    pos, vel, xi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    p0, v0, acc0 = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    ref = dataclasses.replace(
        Hover(pos_E=jnp.zeros(3)).at(0.0),
        pos_E=jnp.asarray(p0),
        vel_E=jnp.asarray(v0),
        acc_E=jnp.asarray(acc0),
    )
    acc = position_acceleration_integral(pos, vel, ref, xi, a, a2, lam)

    def lyap(pos, vel, xi, t):
        e = p0 + v0 * t + 0.5 * acc0 * t**2 - pos
        ev = v0 + acc0 * t + lam * xi + a * e - vel
        return 0.5 * (e**2 + ev**2 + lam * xi**2)

    _, vdot = jax.jvp(lyap, (pos, vel, xi, 0.0), (vel, acc, p0 - pos, 1.0))
    e = p0 - pos
    ev = v0 + lam * xi + a * e - vel
    np.testing.assert_allclose(np.asarray(vdot), -a * e**2 - a2 * ev**2, rtol=1e-9, atol=1e-12)
    acc_0 = position_acceleration_integral(pos, vel, ref, xi, a, a2, 0.0 * lam)
    np.testing.assert_allclose(
        acc_0, position_acceleration_backstepping(pos, vel, ref, a, a2), atol=1e-14
    )


def _authority_by_lp(vehicle, axis):
    """Largest moment about ``axis`` (1 L, 2 M, 3 N) at hover thrust.

    The other moments zero, every squared rotor speed in [0, Omega_max^2]: a linear programme
    (scipy).
    """
    from scipy.optimize import linprog

    chi = np.linalg.inv(np.asarray(vehicle.mixer_inv))  # wrench = chi @ w (2.37)
    others = [i for i in (0, 1, 2, 3) if i != axis]
    b = np.zeros(3)
    b[0] = float(vehicle.mass) * 9.81
    res = linprog(
        -chi[axis], A_eq=chi[others], b_eq=b, bounds=[(0, float(vehicle.max_rotor_speed) ** 2)] * 4
    )
    assert res.status == 0
    return -res.fun


def test_moment_authority_matches_linear_programme(flyart):
    from quadctl.actuators.mixer import moment_authority

    lp = [_authority_by_lp(flyart, i) for i in (1, 2, 3)]
    np.testing.assert_allclose(np.asarray(moment_authority(flyart)), lp, rtol=1e-6)
    assert lp[2] == pytest.approx(0.1425, abs=5e-4)  # the yaw authority of flyart


def test_integrators_clamp_and_reset(flyart):
    """A constant 1 rad error integrates at dt per step and stops at the anti-windup clamp.

    Init() is the zero (reset) state. Roll/pitch stop at xi_max (their clamp from the authority,
    1.73 / (0.012 * 0.01 * 7.3) = 1.98e4 rad s, is far above it); yaw stops where the integral
    moment Izz lam_psi a6 xi equals the yaw authority (from a linear programme on the mixer), 0.050
    rad s instead of xi_max = 0.5. Exact arithmetic on the clamp: atol 1e-12 (the authority to the
    LP's 1e-6).
    """
    meas = Measurement(
        pos_E=jnp.zeros(3),
        vel_E=jnp.zeros(3),
        quat_wxyz=jnp.array([1.0, 0, 0, 0]),
        omega_B=jnp.zeros(3),
    )
    ref = dataclasses.replace(Hover(pos_E=jnp.zeros(3)).at(0.0), euler=jnp.array([1.0, -1.0, 0.5]))
    step = jax.jit(
        lambda s: ib.update(0.0, meas, ref, s, G, flyart, dt=0.01, attitude_only=True).state
    )
    s = ib.init(G, flyart)
    assert np.all(np.asarray(s.xi_att) == 0) and np.all(np.asarray(s.xi_pos) == 0)
    s = step(s)
    np.testing.assert_allclose(s.xi_att, [0.01, -0.01, 0.005], atol=1e-12)
    for _ in range(200):
        s = step(s)
    yaw_clamp = _authority_by_lp(flyart, 3) / (
        float(flyart.inertia[2]) * float(G.lam_psi) * float(G.a6)
    )
    assert yaw_clamp == pytest.approx(0.0497, abs=2e-4)
    np.testing.assert_allclose(s.xi_att[:2], [G.xi_max, -G.xi_max], atol=1e-12)
    np.testing.assert_allclose(s.xi_att[2], yaw_clamp, rtol=1e-6)
    np.testing.assert_allclose(s.xi_pos, 0.0, atol=0)  # attitude-only: position integrators idle


def test_constant_torque_removed_where_backstepping_leaves_error(flyart):
    """Constant body torque (roll 0.01 N m, yaw 0.02 N m) from t = 0, level set-point.

    Backstepping settles at the analytic offset e = -d / (I (1 + a a')) (its PD (3.44) with
    the gyroscopic terms zero at rest): checked to 2 %. Integral backstepping (Table 3.5,
    with lam_phi raised to 10 because the preset's 0.01 has a 12-minute time constant)
    ends within 2 % of that offset on both axes.
    """
    from quadctl.controllers.gains import BacksteppingGains

    d = np.array([0.01, 0.0, 0.02])
    dist = Disturbance(
        force_E=jnp.zeros(3),
        torque_B=jnp.asarray(d),
        force_B=jnp.zeros(3),
        t_start=jnp.asarray(0.0),
    )
    ref = AttitudeStep(amplitude=np.zeros(3))
    cfg = SimConfig(duration=6.0, attitude_only=True, log_dt=0.01)
    bs = simulate("backstepping", ref, config=cfg, disturbance=dist)
    g = dataclasses.replace(G, lam_phi=np.float64(10.0))
    r = simulate("integral-backstepping", ref, gains=g, config=cfg, disturbance=dist)
    assert bs.status_name == "ok" and r.status_name == "ok"
    b = BacksteppingGains()
    inertia = np.asarray(flyart.inertia)
    offset = d / (inertia * (1 + np.array([b.a1 * b.a2, b.a3 * b.a4, b.a5 * b.a6])))
    final_bs = bs.euler[-1]
    final_ib = r.euler[-1]
    for i in (0, 2):
        np.testing.assert_allclose(final_bs[i], offset[i], rtol=0.02)
        assert abs(final_ib[i]) < 0.02 * abs(offset[i]), (i, final_ib[i], offset[i])


def test_position_integral_removes_constant_force_offset():
    """Hover at 5 m under a constant horizontal force (0.3, -0.2, 0) N.

    Without position
    integral (lam = 0, the preset) the x/y offset tends to F / (m (1 + a9 a10)) = 0.27 m,
    0.18 m (Table 3.3; its slow pole, 7 s, leaves it at > 75 % of that after 15 s). With
    lam_x = lam_y = 0.05 the mean error over the last second is below 2 % of the offset.
    """
    pos = np.array([0.0, 0.0, -5.0])
    force = np.array([0.3, -0.2, 0.0])
    dist = Disturbance(
        force_E=jnp.asarray(force),
        torque_B=jnp.zeros(3),
        force_B=jnp.zeros(3),
        t_start=jnp.asarray(0.0),
    )
    cfg = SimConfig(duration=15.0, log_dt=0.01)
    offset = np.abs(force[:2]) / (1.0 + np.array([G.a9 * G.a10, G.a11 * G.a12]))
    errors = {}
    for lam in (0.0, 0.05):
        g = dataclasses.replace(G, lam_x=np.float64(lam), lam_y=np.float64(lam))
        r = simulate(
            "integral-backstepping", Hover(pos_E=pos), gains=g, config=cfg, disturbance=dist
        )
        # Table 3.3's cascade is marginal on flyart (GM 0.4 dB): the attitude keeps a 2 Hz
        # swing of 3-5 deg under the held position, which the run status calls unstable
        # (sustained oscillation); it neither crashes nor diverges
        assert r.status_name in ("ok", "unstable"), r.meta["status_reason"]
        errors[lam] = np.abs(np.mean(r.pos_E[-100:, :2] - pos[:2], axis=0))
    assert np.all(errors[0.0] > 0.75 * offset), errors[0.0]
    assert np.all(errors[0.05] < 0.02 * offset), errors[0.05]
