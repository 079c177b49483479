"""Linear baseline PID: linearisation gains and the closed loop against its linear design."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from quadctl.controllers import pid
from quadctl.controllers.gains import BacksteppingGains, PIDGains
from quadctl.references import AttitudeStep, Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig

jax.config.update("jax_enable_x64", True)

G = PIDGains()


def test_attitude_law_is_linear_pid(flyart):
    """dM/dxi = I ki, dM/dphi_d = I kp, dM/dphi_dot_d = I kd, and dM/domega = -I kd.

    At a random non-zero state (no gyroscopic or damping terms: the law is linear). rtol 1e-14.
    """
    kp, kd, ki = pid._gain_vectors(G)[:3]
    rng = np.random.default_rng(0)
    euler, omega = rng.uniform(-0.5, 0.5, 3), rng.uniform(-3, 3, 3)
    eta_d, rate_d, xi = rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3), rng.uniform(-0.1, 0.1, 3)

    def law(xi, eta_d, rate_d, omega):
        return pid.attitude_moments(euler, omega, eta_d, rate_d, xi, kp, kd, ki, flyart)

    jac = [np.asarray(jax.jacfwd(law, argnums=i)(xi, eta_d, rate_d, omega)) for i in range(4)]
    inertia = np.asarray(flyart.inertia)
    for j, k in zip(jac, (ki, kp, kd, -kd)):
        np.testing.assert_allclose(j, np.diag(inertia * np.asarray(k)), rtol=1e-14, atol=1e-18)


def test_gains_are_the_backstepping_linearisation(flyart):
    """Kp = 1 + a1 a2 and kd + (-(dL/dp)/Ixx) = a1 + a2 of Table 3.2.

    So at hover the PID loop is the backstepping loop (3.44) with the damping left in the plant. The
    preset stores kd to 4 decimals: rtol 1e-4.
    """
    b = BacksteppingGains()
    d_over_i = np.asarray(flyart.damping) / np.asarray(flyart.inertia)
    for kp, kd, a, a2, di in (
        (G.kp_phi, G.kd_phi, b.a1, b.a2, d_over_i[0]),
        (G.kp_theta, G.kd_theta, b.a3, b.a4, d_over_i[1]),
        (G.kp_psi, G.kd_psi, b.a5, b.a6, d_over_i[2]),
    ):
        np.testing.assert_allclose(kp, 1 + a * a2, rtol=1e-12)
        np.testing.assert_allclose(kd - di, a + a2, rtol=1e-4)


def test_small_angle_position_mapping(flyart):
    """At yaw 0 the position law commands theta_d = -a_x/g, phi_d = a_y/g, T = m (g - a_z).

    A yaw of 90 deg rotates the mapping (a_x North -> roll left). Exact: atol 1e-14.
    """
    kp = jnp.ones(3)
    z3 = jnp.zeros(3)
    ref = dataclasses.replace(Hover(pos_E=jnp.zeros(3)).at(0.0), pos_E=jnp.array([0.1, -0.2, 0.05]))
    for psi, expect in ((0.0, (-0.2 / 9.81, -0.1 / 9.81)), (np.pi / 2, (-0.1 / 9.81, 0.2 / 9.81))):
        thrust, tilt = pid.position_command(
            z3, z3, ref, z3, jnp.asarray(psi), kp, z3, z3, flyart.mass, 1.0
        )
        np.testing.assert_allclose(tilt, expect, atol=1e-14)
        np.testing.assert_allclose(thrust, float(flyart.mass) * (9.81 - 0.05), atol=1e-14)


def test_tilt_feedforward_is_the_set_points_derivatives(flyart, moving_reference):
    """The fed-forward tilt rate and acceleration are d/dt and d2/dt2 of the tilt acc_d asks for.

    A reference with acceleration (sin t, cos 2t, 0.3 sin t) m/s^2 (jerk and snap its
    derivatives) and yaw 0.4 t + 0.1 t^2, zero tracking error (the set-point is then the
    mapping of acc_d alone, at psi = the reference yaw). Central differences, h = 1e-4 s:
    rate to 1e-8 rad/s, acceleration to 1e-6 rad/s^2 (truncation ~h^2, round-off ~1e-16/h^2).
    Clipped at tilt_max: both zero.
    """
    z3, kp = jnp.zeros(3), jnp.ones(3)
    ref_at = moving_reference

    def tilt(t):
        r = ref_at(t)
        return np.asarray(
            pid.position_command(z3, z3, r, z3, r.yaw, kp, z3, z3, flyart.mass, 1.0)[1]
        )

    h = 1e-4
    for t in (0.3, 1.1, 2.7):
        rate_fd = (tilt(t + h) - tilt(t - h)) / (2 * h)
        acc_fd = (tilt(t + h) - 2 * tilt(t) + tilt(t - h)) / h**2
        r = ref_at(t)
        rate, acc = pid.tilt_feedforward(r, r.yaw, jnp.asarray(tilt(t)), jnp.asarray(1.0))
        np.testing.assert_allclose(rate, rate_fd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(acc, acc_fd, rtol=0, atol=1e-6)
        clipped = pid.tilt_feedforward(r, r.yaw, jnp.asarray(tilt(t)), jnp.asarray(1e-3))
        np.testing.assert_array_equal(np.asarray(clipped), np.zeros((2, 2)))


def _linear_pitch_step(vehicle, t, amp, t_step):
    """Pitch response of the linear design model.

    PID, plant Iyy q_dot = M + (dM/dq) q, first-order moment lag tau (the linearised motor), no
    delay. Exact matrix exponential.
    """
    inertia, damp, tau = (
        float(vehicle.inertia[1]),
        float(vehicle.damping[1]),
        float(vehicle.motor_time_constant),
    )
    kp, kd, ki = float(G.kp_theta), float(G.kd_theta), float(G.ki_theta)
    # x = (theta, q, xi, m); u = theta_d
    A = np.array(
        [
            [0, 1, 0, 0],
            [0, damp / inertia, 0, 1 / inertia],
            [-1, 0, 0, 0],
            [-inertia * kp / tau, -inertia * kd / tau, inertia * ki / tau, -1 / tau],
        ]
    )
    B = np.array([0, 0, 1, inertia * kp / tau])
    Ab = np.zeros((5, 5))
    Ab[:4, :4], Ab[:4, 4] = A, B * amp
    out = np.zeros_like(t)
    for i, ti in enumerate(t):
        if ti > t_step:
            out[i] = (scipy.linalg.expm(Ab * (ti - t_step)) @ np.array([0, 0, 0, 0, 1.0]))[0]
    return out


def test_closed_loop_matches_linear_design(flyart):
    """A 1 deg pitch step flown by the full simulator against the linear design model.

    Sensor delay 0; the full simulator has the quaternion plant,
    mixer, rotor-speed lag, 1 kHz controller with zero-order hold) against the linear
    design model. The difference is 0.16 % of the step at 0.1, 1 and 10 deg alike, i.e. it
    comes from the zero-order hold (~0.5 ms of delay), not from the nonlinearities
    (Omega^2, gyroscopic terms): bound 0.5 % of the step.
    """
    amp = np.radians(1.0)
    cfg = SimConfig(duration=2.0, attitude_only=True, sensor_delay=0.0, log_dt=0.01)
    r = simulate(
        "pid",
        AttitudeStep(amplitude=np.array([0.0, amp, 0.0]), step_time=np.float64(0.2)),
        config=cfg,
        gains="thesis",  # the linear design's preset
    )
    assert r.status_name == "ok"
    lin = _linear_pitch_step(flyart, r.t, amp, 0.2)
    assert np.abs(r.euler[:, 1] - lin).max() < 0.005 * amp
    assert np.abs(r.euler[:, [0, 2]]).max() < 1e-9  # no coupling into roll/yaw
