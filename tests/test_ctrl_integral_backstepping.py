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


def test_integrators_limit_hold_and_reset(flyart):
    """Constant errors (1, -1, 0.5) rad from a level vehicle: band, hold, limit, cap, reset.

    Init() is the zero (reset) state. Roll and pitch integrate the error bounded to the
    0.1 rad band (0.001 rad s per 10 ms step). The yaw moment of a 0.5 rad error is beyond
    the yaw authority (0.1425 N m, from a linear programme on the mixer), so the yaw
    integrator is held (conditional integration). The derived yaw limit is 1.25 times the
    authority over Izz lam_psi a6 (0.0621 rad s with Table 3.5); a cap xi_max = 0.01 rad s
    stops roll and pitch there. Exact arithmetic: atol 1e-12 (the authority to the LP's 1e-6).
    """
    from quadctl.actuators.mixer import moment_authority
    from quadctl.controllers.integrators import integral_limit

    meas = Measurement(
        pos_E=jnp.zeros(3),
        vel_E=jnp.zeros(3),
        quat_wxyz=jnp.array([1.0, 0, 0, 0]),
        omega_B=jnp.zeros(3),
    )
    ref = dataclasses.replace(Hover(pos_E=jnp.zeros(3)).at(0.0), euler=jnp.array([1.0, -1.0, 0.5]))

    def stepper(g):
        return jax.jit(
            lambda s: ib.update(0.0, meas, ref, s, g, flyart, dt=0.01, attitude_only=True)
        )

    step = stepper(G)
    s = ib.init(G, flyart)
    assert np.all(np.asarray(s.xi_att) == 0) and np.all(np.asarray(s.xi_pos) == 0)
    out = step(s)
    assert abs(float(out.wrench[3])) > _authority_by_lp(flyart, 3)  # yaw beyond authority
    np.testing.assert_allclose(out.state.xi_att, [0.001, -0.001, 0.0], atol=1e-12)
    gain = np.asarray(flyart.inertia) * np.array([G.lam_phi, G.lam_theta, G.lam_psi])
    gain = gain * np.array([G.a2, G.a4, G.a6])
    limit = np.asarray(integral_limit(G.xi_max, moment_authority(flyart), gain))
    yaw_limit = 1.25 * _authority_by_lp(flyart, 3) / gain[2]
    assert yaw_limit == pytest.approx(0.0621, abs=3e-4)
    np.testing.assert_allclose(limit[2], yaw_limit, rtol=1e-6)
    capped = dataclasses.replace(G, xi_max=np.float64(0.01))
    step = stepper(capped)
    s = ib.init(capped, flyart)
    for _ in range(200):
        s = step(s).state
    np.testing.assert_allclose(s.xi_att, [0.01, -0.01, 0.0], atol=1e-12)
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
    bs = simulate("backstepping", ref, gains="thesis", config=cfg, disturbance=dist)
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


def test_position_integral_lyapunov_on_the_design_model_with_a_constant_force():
    """The position law on its design model, the double integrator, with a constant force.

    Per axis ``p_dd = acc* + d`` (d = F/m, an unknown constant), the law in continuous time
    with ``xi_dot = e`` (RK4, 1 ms, 20 s) from p - p_d = (0.8, -0.5, 0.3) m at rest. With
    the shifted integral ``xi~ = xi + d/(lam a')`` and ``e_v~ = e_v + d/a'`` (docs/controllers.md),
    ``V = (e^2 + e_v~^2 + lam xi~^2)/2`` obeys ``dV/dt = -a e^2 - a' e_v~^2`` exactly: V never
    increases between steps (1e-9 of V(0) for rounding), its derivative by jvp equals the
    formula at t = 0, 1, 2, 3, 4 s (rtol 1e-9), and the error ends below 1e-4 m although d
    is never measured. Tuned Table 3.3-like gains with lam = 1.
    """
    a = jnp.array([1.53, 1.53, 1.37])  # a9, a11, a7 of integral-backstepping-tuned
    a2 = jnp.array([0.62, 0.62, 1.37])  # a10, a12, a8
    lam = jnp.array([1.0, 1.0, 1.0])
    d = jnp.array([0.4, -0.25, 0.6])  # [m/s^2]
    ref = Hover(pos_E=jnp.zeros(3)).at(0.0)

    def f(y):
        pos, vel, xi = y
        acc = position_acceleration_integral(pos, vel, ref, xi, a, a2, lam) + d
        return (vel, acc, ref.pos_E - pos)

    def V(y):
        pos, vel, xi = y
        e = ref.pos_E - pos
        xs = xi + d / (lam * a2)
        ev = ref.vel_E + lam * xs + a * e - vel  # = e_v + d / a'
        return 0.5 * jnp.sum(e**2 + ev**2 + lam * xs**2)

    def vdot_formula(y):
        pos, vel, xi = y
        e = ref.pos_E - pos
        ev = ref.vel_E + lam * (xi + d / (lam * a2)) + a * e - vel
        return -jnp.sum(a * e**2 + a2 * ev**2)

    h = 1e-3

    @jax.jit
    def rk4(y):
        k1 = f(y)
        k2 = f(jax.tree_util.tree_map(lambda u, k: u + 0.5 * h * k, y, k1))
        k3 = f(jax.tree_util.tree_map(lambda u, k: u + 0.5 * h * k, y, k2))
        k4 = f(jax.tree_util.tree_map(lambda u, k: u + h * k, y, k3))
        return jax.tree_util.tree_map(
            lambda u, a1, b, c, e: u + h / 6 * (a1 + 2 * b + 2 * c + e), y, k1, k2, k3, k4
        )

    def step(y, _):
        y1 = rk4(y)
        return y1, V(y1)

    y0 = (jnp.array([0.8, -0.5, 0.3]), jnp.zeros(3), jnp.zeros(3))
    yT, vs = jax.lax.scan(step, y0, None, length=20000)
    vs = np.concatenate([[float(V(y0))], np.asarray(vs)])
    assert np.all(np.diff(vs) <= 1e-9 * vs[0])
    y = y0
    for _ in range(5):  # the derivative along the flow at t = 0, 1, 2, 3, 4 s
        _, vd = jax.jvp(V, (y,), (f(y),))
        np.testing.assert_allclose(float(vd), float(vdot_formula(y)), rtol=1e-9, atol=1e-14)
        y, _ = jax.lax.scan(step, y, None, length=1000)
    assert float(jnp.max(jnp.abs(yT[0]))) < 1e-4
