"""Backstepping: Lyapunov property on model (3.20), PD linearisation (3.44), step response."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers.backstepping import attitude_moments
from quadctl.controllers.gains import BacksteppingGains
from quadctl.references import AttitudeStep
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.sim.metrics import step_metrics


def _model_320(eta_dot, moments, vehicle):
    """Decoupled attitude model (3.20): eta_ddot from eta_dot used as (p, q, r)."""
    inertia = vehicle.inertia
    p, q, r = eta_dot
    gyro = jnp.array(
        [
            (inertia[1] - inertia[2]) * q * r,
            (inertia[2] - inertia[0]) * p * r,
            (inertia[0] - inertia[1]) * p * q,
        ]
    )
    return (gyro + vehicle.damping * eta_dot + moments) / inertia


@pytest.mark.parametrize("seed", range(5))
def test_lyapunov_derivative_on_model_320(flyart, seed):
    rng = np.random.default_rng(seed)
    a_odd, a_even = rng.uniform(0.5, 8, 3), rng.uniform(0.5, 8, 3)
    eta, eta_dot = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
    eta_d, rate_d, acc_d = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3)
    mom = attitude_moments(eta, eta_dot, eta_d, rate_d, acc_d, a_odd, a_even, flyart)
    eta_ddot = _model_320(eta_dot, mom, flyart)
    e1 = eta_d - eta
    e1[2] = (e1[2] + np.pi) % (2 * np.pi) - np.pi
    e2 = eta_dot - rate_d - a_odd * e1
    de1 = rate_d - eta_dot
    de2 = eta_ddot - acc_d - a_odd * de1
    vdot = e1 * de1 + e2 * de2  # per axis
    expected = -a_odd * e1**2 - a_even * e2**2
    np.testing.assert_allclose(np.asarray(vdot), expected, rtol=1e-10, atol=1e-12)


def test_linearisation_is_pd_344(flyart):
    # Zero rates and zero reference derivatives: dL/dphi_d = K_P = I(1 + a1 a2),
    # dL/dp = -(K_D) = -I(a1 + a2) minus the damping compensation dL/dp (2.40).
    g = BacksteppingGains()
    a_odd = jnp.array([g.a1, g.a3, g.a5])
    a_even = jnp.array([g.a2, g.a4, g.a6])
    z = jnp.zeros(3)

    def law(eta_d, omega):
        return attitude_moments(z, omega, eta_d, z, z, a_odd, a_even, flyart)

    kp = jax.jacfwd(law, argnums=0)(z, z)
    kd = -jax.jacfwd(law, argnums=1)(z, z)
    inertia = np.asarray(flyart.inertia)
    np.testing.assert_allclose(
        np.diag(kp), inertia * (1 + np.asarray(a_odd) * np.asarray(a_even)), rtol=1e-13
    )
    np.testing.assert_allclose(
        np.diag(kd),
        inertia * (np.asarray(a_odd) + np.asarray(a_even)) + np.asarray(flyart.damping),
        rtol=1e-13,
    )
    assert np.abs(kp - np.diag(np.diag(kp))).max() == 0.0  # decoupled at hover


def test_pitch_step_30deg_table_32():
    cfg = SimConfig(duration=4.0, attitude_only=True)
    r = simulate(
        "backstepping",
        AttitudeStep(amplitude=np.array([0.0, np.radians(30), 0.0])),
        gains="thesis",
        config=cfg,
    )
    assert r.status_name == "ok"
    m = step_metrics(r.t, r.euler[:, 1], 0.5, 0.0, np.radians(30))
    # thesis 4.2.1: 90 % in about 0.5 s, final value in about 1 s
    assert m["rise_time_s"] < 0.7
    assert m["settling_time_s"] < 1.5
    assert m["overshoot_pct"] < 5.0
    assert abs(m["steady_state_error"]) < np.radians(0.05)
    # roll and yaw stay put (decoupled axes): below 0.01 deg
    assert np.abs(np.degrees(r.euler[:, [0, 2]])).max() < 0.01


def test_position_mode_set_point_derivatives_are_those_of_the_reference_tilt(
    flyart, moving_reference
):
    """The tilt fed to the inner loop, its rate and acceleration, along a moving reference.

    reference_tilt(acc, psi) is thrust_and_tilt's set-point when the measured attitude equals
    it (to 1e-12 rad). tilt_feedforward's rate and acceleration match central differences of
    reference_tilt along a reference with acceleration (sin t, cos 2t, 0.3 sin t) m/s^2 and
    yaw 0.4 t + 0.1 t^2 (h = 1e-4 s: to 1e-8 rad/s and 1e-6 rad/s^2); clipped axes get zero.
    """
    from quadctl.controllers.euler_common import reference_tilt, thrust_and_tilt, tilt_feedforward

    ref_at = moving_reference

    def tilt(t):
        r = ref_at(t)
        return np.asarray(reference_tilt(r.acc_E, r.yaw))

    h = 1e-4
    for t in (0.3, 1.1, 2.7):
        r = ref_at(t)
        att = jnp.array([*tilt(t), r.yaw])
        _, law = thrust_and_tilt(r.acc_E, att, flyart.mass, jnp.asarray(1.0))
        np.testing.assert_allclose(law, tilt(t), rtol=0, atol=1e-12)
        rate, acc = tilt_feedforward(r, jnp.asarray(tilt(t)), jnp.asarray(1.0))
        np.testing.assert_allclose(rate, (tilt(t + h) - tilt(t - h)) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(acc, (tilt(t + h) - 2 * tilt(t) + tilt(t - h)) / h**2, atol=1e-6)
        clipped = tilt_feedforward(r, jnp.asarray(tilt(t)), jnp.asarray(1e-3))
        np.testing.assert_array_equal(np.asarray(clipped), np.zeros((2, 2)))
