"""Coupled integral backstepping (thesis 3.5): exact-dynamics Lyapunov property, dW/dt, singular."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers import coupled_integral_backstepping as cib
from quadctl.controllers.gains import CoupledIntegralBacksteppingGains
from quadctl.core.lie import euler_rates_matrix_inv, euler_zyx_to_quat_wxyz
from quadctl.core.signals import Measurement
from quadctl.core.status import Status
from quadctl.references import Hover

jax.config.update("jax_enable_x64", True)

G = CoupledIntegralBacksteppingGains()


def _wrap(a):
    return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def _exact_attitude_dynamics(eta, omega, moments, vehicle):
    """eta_dot = W(eta) omega (2.14), I omega_dot + omega x I omega = M + D omega (2.32)."""
    inertia = vehicle.inertia
    eta_dot = euler_rates_matrix_inv(eta[0], eta[1]) @ omega
    omega_dot = (moments + vehicle.damping * omega - jnp.cross(omega, inertia * omega)) / inertia
    return eta_dot, omega_dot


@pytest.mark.parametrize("seed", range(8))
def test_lyapunov_derivative_on_exact_dynamics(flyart, seed):
    """dV/dt = -e^T A1 e - e2^T A2 e2 on the exact (coupled) attitude dynamics, rtol 1e-9.

    Random states with |phi| < 70 deg, |theta| < 70 deg, large body rates, a quadratic
    reference eta_d(t); V = (e^T e + e2^T e2 + xi^T Lam xi)/2 with e2 built from W omega;
    dV/dt by jvp along (eta_dot, omega_dot, e, 1) of the exact model.
    """
    rng = np.random.default_rng(seed)
    a_odd, a_even, lam = rng.uniform(0.5, 12, 3), rng.uniform(0.5, 12, 3), rng.uniform(0.01, 10, 3)
    eta = np.concatenate([rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3, 1)])
    omega, xi = rng.uniform(-4, 4, 3), rng.uniform(-0.5, 0.5, 3)
    c0, c1, c2 = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)

    def lyap(eta, omega, xi, t):
        e = _wrap(c0 + c1 * t + 0.5 * c2 * t**2 - eta)
        e2 = c1 + c2 * t + lam * xi + a_odd * e - euler_rates_matrix_inv(eta[0], eta[1]) @ omega
        return 0.5 * (e @ e + e2 @ e2 + xi @ (lam * xi))

    mom = cib.attitude_moments(eta, omega, c0, c1, c2, xi, a_odd, a_even, lam, flyart)
    eta_dot, omega_dot = _exact_attitude_dynamics(jnp.asarray(eta), jnp.asarray(omega), mom, flyart)
    e = _wrap(c0 - eta)
    _, vdot = jax.jvp(lyap, (eta, omega, xi, 0.0), (eta_dot, omega_dot, e, 1.0))
    e2 = c1 + lam * xi + a_odd * e - eta_dot
    expected = -(a_odd * e) @ e - (a_even * e2) @ e2
    np.testing.assert_allclose(float(vdot), float(expected), rtol=1e-9)


def test_W_dot_matches_finite_difference():
    """dW/dt (jvp) against a central difference of W along eta_dot = W omega.

    H = 1e-5, truncation ~h^2 |W'''| ~ 1e-9, so rtol 1e-7 on the largest entry.
    """
    rng = np.random.default_rng(7)
    for _ in range(5):
        eta = np.concatenate([rng.uniform(-1.2, 1.2, 2), [0.3]])
        omega = rng.uniform(-3, 3, 3)
        W, W_dot, eta_dot = cib.W_and_rate(jnp.asarray(eta), jnp.asarray(omega))
        h = 1e-5
        plus = euler_rates_matrix_inv(eta[0] + h * eta_dot[0], eta[1] + h * eta_dot[1])
        minus = euler_rates_matrix_inv(eta[0] - h * eta_dot[0], eta[1] - h * eta_dot[1])
        fd = (plus - minus) / (2 * h)
        np.testing.assert_allclose(W_dot, fd, atol=1e-7 * float(np.abs(fd).max()))
        np.testing.assert_allclose(W @ omega, eta_dot, rtol=1e-15)


def test_moments_feedback_linearise_exactly(flyart):
    """On the exact plant the law gives eta_ddot = eta_ddot* (the design target) at a random state.

    Eta_ddot by jvp of W(eta) omega along (eta_dot, omega_dot). rtol 1e-10.
    """
    rng = np.random.default_rng(3)
    a_odd, a_even, lam = rng.uniform(1, 10, 3), rng.uniform(1, 10, 3), rng.uniform(0.1, 5, 3)
    eta, omega, xi = np.array([0.4, -0.9, 1.0]), rng.uniform(-2, 2, 3), rng.uniform(-0.3, 0.3, 3)
    eta_d, rate_d, acc_d = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
    mom = cib.attitude_moments(eta, omega, eta_d, rate_d, acc_d, xi, a_odd, a_even, lam, flyart)
    eta_dot, omega_dot = _exact_attitude_dynamics(jnp.asarray(eta), jnp.asarray(omega), mom, flyart)
    _, eta_ddot = jax.jvp(
        lambda q, w: euler_rates_matrix_inv(q[0], q[1]) @ w, (eta, omega), (eta_dot, omega_dot)
    )
    e = _wrap(eta_d - eta)
    e2 = rate_d + lam * xi + a_odd * e - eta_dot
    target = acc_d + (1 + lam - a_odd**2) * e + (a_odd + a_even) * e2 - lam * a_odd * xi
    np.testing.assert_allclose(eta_ddot, target, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("theta_deg", [84.0, 89.9, 90.0, -90.0])
@pytest.mark.slow
def test_singularity_reported_not_nan(flyart, theta_deg):
    """Fed theta = 89.9 deg (or exactly 90) the law says SINGULAR.

    It returns the finite fallback wrench (weight, zero moments); at 84 deg (< theta_max = 85) it is
    OK. Gradients w.r.t. the measurement are finite in every case (no NaN in the unselected branch).
    """
    quat = euler_zyx_to_quat_wxyz(jnp.array([0.2, np.radians(theta_deg), -0.4]))
    ref = Hover(pos_E=jnp.array([0.0, 0.0, -2.0])).at(0.0)
    state = cib.init(G, flyart)

    def wrench(quat, omega, attitude_only):
        meas = Measurement(
            pos_E=jnp.array([0.1, 0.0, -2.0]), vel_E=jnp.zeros(3), quat_wxyz=quat, omega_B=omega
        )
        return cib.update(0.0, meas, ref, state, G, flyart, dt=1e-3, attitude_only=attitude_only)

    omega = jnp.array([0.5, -1.0, 0.3])
    for attitude_only in (True, False):
        out = wrench(quat, omega, attitude_only)
        assert np.all(np.isfinite(out.wrench)) and np.all(np.isfinite(out.state.xi_att))
        if abs(theta_deg) > np.degrees(float(G.theta_max)):
            assert int(out.status) == Status.SINGULAR
            np.testing.assert_allclose(
                out.wrench, [float(flyart.weight), 0.0, 0.0, 0.0], atol=1e-15
            )
        else:
            assert int(out.status) == Status.OK
        grads = jax.grad(lambda q, w: jnp.sum(wrench(q, w, attitude_only).wrench), argnums=(0, 1))(
            quat, omega
        )
        assert all(np.all(np.isfinite(g)) for g in grads)


def test_theta_max_is_a_gain(flyart):
    """The detection threshold follows gains.theta_max (here 60 deg): 70 deg is SINGULAR."""
    g = dataclasses.replace(G, theta_max=np.float64(np.radians(60.0)))
    meas = Measurement(
        pos_E=jnp.zeros(3),
        vel_E=jnp.zeros(3),
        quat_wxyz=euler_zyx_to_quat_wxyz(jnp.array([0.0, np.radians(70.0), 0.0])),
        omega_B=jnp.zeros(3),
    )
    out = cib.update(
        0.0,
        meas,
        Hover(pos_E=jnp.zeros(3)).at(0.0),
        cib.init(g, flyart),
        g,
        flyart,
        dt=1e-3,
        attitude_only=True,
    )
    assert int(out.status) == Status.SINGULAR
