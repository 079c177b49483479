"""Plant: equilibria, analytic motions, conservation, convergence order, Euler reference."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.core.lie import euler_zyx_to_R, quat_wxyz_to_euler_zyx, quat_wxyz_to_R
from quadctl.dynamics.euler_reference import euler_state_derivative
from quadctl.dynamics.rigid_body import ground_projection, no_disturbance, plant_derivative
from quadctl.dynamics.state import PlantState, hover_state
from quadctl.sim.integrators import rk4_step

G = 9.81


def _rollout(x, throttle, vehicle, dt, n):
    dist = no_disturbance()

    def body(x, _):
        return rk4_step(plant_derivative, 0.0, x, dt, throttle, vehicle, dist), None

    return jax.lax.scan(body, x, None, length=n)[0]


def _throttle_for(speed, vehicle):
    return jnp.full(4, 1.0) * speed / vehicle.motor_gain


def test_hover_is_equilibrium(flyart):
    x = hover_state(flyart, pos_E=jnp.array([0.0, 0.0, -5.0]))
    dx = plant_derivative(
        0.0, x, _throttle_for(flyart.hover_rotor_speed, flyart), flyart, no_disturbance()
    )
    for leaf in jax.tree_util.tree_leaves(dx):
        # m g ~ 10 N balanced exactly up to rounding of sqrt: |acc| < 1e-12 m/s^2
        np.testing.assert_allclose(np.asarray(leaf), 0.0, atol=1e-12)


def test_free_fall(flyart):
    # rotors stopped: z(t) = z0 + g t^2 / 2; RK4 is exact for a quadratic (atol 1e-9 m).
    x = hover_state(flyart, pos_E=jnp.array([0.0, 0.0, -100.0]))
    x = dataclasses.replace(x, rotor_speed=jnp.zeros(4))
    xt = _rollout(x, jnp.zeros(4), flyart, 1e-3, 2000)
    assert float(xt.pos_E[2]) == pytest.approx(-100.0 + 0.5 * G * 2.0**2, abs=1e-9)
    assert float(xt.vel_E[2]) == pytest.approx(G * 2.0, abs=1e-9)


def _torque_free_vehicle(v):
    return dataclasses.replace(v, solidity=np.float64(0.0))  # no rotor damping


def test_torque_free_conserves_momentum_and_energy(flyart):
    v = _torque_free_vehicle(flyart)
    w0 = jnp.array([3.0, -2.0, 5.0])
    x = dataclasses.replace(
        hover_state(v, pos_E=jnp.array([0.0, 0.0, -1e3])), omega_B=w0, rotor_speed=jnp.zeros(4)
    )
    xt = _rollout(x, jnp.zeros(4), v, 1e-3, 5000)
    inertia = np.asarray(v.inertia)
    h0 = np.asarray(quat_wxyz_to_R(x.quat_wxyz)) @ (inertia * np.asarray(w0))
    h1 = np.asarray(quat_wxyz_to_R(xt.quat_wxyz)) @ (inertia * np.asarray(xt.omega_B))
    # inertial angular momentum and kinetic energy: RK4 at 1 kHz over 5 s, relative 1e-8
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-8 * np.linalg.norm(h0))
    e0 = 0.5 * np.sum(inertia * np.asarray(w0) ** 2)
    e1 = 0.5 * np.sum(inertia * np.asarray(xt.omega_B) ** 2)
    assert e1 == pytest.approx(e0, rel=1e-8)
    R = np.asarray(quat_wxyz_to_R(xt.quat_wxyz))
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-12  # quaternion renormalised -> orthonormal


@pytest.mark.slow
def test_rk4_converges_at_fourth_order(flyart):
    # Torque-free rotation (smooth); reference at dt = 2^-12 s. Slope within ±0.3 of 4.
    v = _torque_free_vehicle(flyart)
    x = dataclasses.replace(
        hover_state(v), omega_B=jnp.array([4.0, -3.0, 6.0]), rotor_speed=jnp.zeros(4)
    )
    T = 1.0

    def final_omega(k):
        n = 2**k
        return np.asarray(_rollout(x, jnp.zeros(4), v, T / n, n).omega_B)

    ref = final_omega(12)
    errs = [np.linalg.norm(final_omega(k) - ref) for k in (5, 6, 7)]
    slopes = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    for s in slopes:
        assert abs(s - 4.0) < 0.3, slopes


def test_quaternion_plant_matches_euler_reference(flyart):
    # Unequal rotor speeds (all four channels excited) away from theta = ±90 deg.
    speeds = flyart.hover_rotor_speed * jnp.array([1.02, 0.99, 1.01, 0.985])
    v = dataclasses.replace(flyart, motor_time_constant=np.float64(1e9))  # rotor speeds ~constant
    euler0 = jnp.array([0.2, -0.3, 0.5])
    x = PlantState(
        pos_E=jnp.array([0.0, 0.0, -50.0]),
        vel_E=jnp.array([1.0, -0.5, 0.2]),
        quat_wxyz=__import__("quadctl.core.lie", fromlist=["x"]).euler_zyx_to_quat_wxyz(euler0),
        omega_B=jnp.array([0.3, -0.2, 0.1]),
        rotor_speed=speeds,
    )
    throttle = speeds / v.motor_gain
    dt, n = 1e-3, 1000
    xq = _rollout(x, throttle, v, dt, n)
    R0 = euler_zyx_to_R(euler0)
    ye = jnp.concatenate([R0.T @ x.vel_E, x.pos_E, x.omega_B, euler0])

    def body(y, _):
        def f(t, y):
            return euler_state_derivative(y, speeds, v)

        return rk4_step(f, 0.0, y, dt), None

    ye = jax.lax.scan(body, ye, None, length=n)[0]
    # both RK4 at 1 kHz for 1 s on smooth dynamics: agree to 1e-8 (m, rad/s, rad)
    np.testing.assert_allclose(np.asarray(xq.pos_E), np.asarray(ye[3:6]), atol=1e-8)
    np.testing.assert_allclose(np.asarray(xq.omega_B), np.asarray(ye[6:9]), atol=1e-8)
    np.testing.assert_allclose(
        np.asarray(quat_wxyz_to_euler_zyx(xq.quat_wxyz)), np.asarray(ye[9:12]), atol=1e-8
    )
    Rq = quat_wxyz_to_R(xq.quat_wxyz)
    np.testing.assert_allclose(np.asarray(Rq.T @ xq.vel_E), np.asarray(ye[0:3]), atol=1e-8)


def test_frame_signs(flyart):
    # STYLE.md: +x body torque -> positive roll acceleration; thrust on, positive roll
    # (right side down) accelerates East (+y); positive pitch (nose up) accelerates South (-x).
    v = flyart
    h = v.hover_rotor_speed
    x = hover_state(v, pos_E=jnp.array([0.0, 0.0, -5.0]))
    # rotors 1 and 4 (left side, y < 0) faster -> L > 0
    speeds = h * jnp.array([1.01, 0.99, 0.99, 1.01])
    dx = plant_derivative(
        0.0, dataclasses.replace(x, rotor_speed=speeds), speeds / v.motor_gain, v, no_disturbance()
    )
    assert float(dx.omega_B[0]) > 0 and abs(float(dx.omega_B[1])) < 1e-9
    from quadctl.core.lie import euler_zyx_to_quat_wxyz

    thr = jnp.full(4, 1.0) * h / v.motor_gain
    roll = dataclasses.replace(x, quat_wxyz=euler_zyx_to_quat_wxyz(jnp.array([0.1, 0.0, 0.0])))
    pitch = dataclasses.replace(x, quat_wxyz=euler_zyx_to_quat_wxyz(jnp.array([0.0, 0.1, 0.0])))
    a_roll = plant_derivative(0.0, roll, thr, v, no_disturbance()).vel_E
    a_pitch = plant_derivative(0.0, pitch, thr, v, no_disturbance()).vel_E
    assert float(a_roll[1]) > 0  # East
    assert float(a_pitch[0]) < 0  # South
    # magnitudes: g tan-free small-angle: a = g sin(0.1) to 1e-12
    assert float(a_roll[1]) == pytest.approx(G * math.sin(0.1), rel=1e-12)


def test_ground_holds_and_releases(flyart):
    v = flyart
    x = hover_state(v)  # on the ground, z = 0
    low = dataclasses.replace(x, rotor_speed=0.9 * x.rotor_speed)
    xt = _rollout(low, 0.9 * x.rotor_speed / v.motor_gain, v, 1e-3, 500)
    assert float(xt.pos_E[2]) == 0.0 and float(jnp.abs(xt.vel_E).max()) == 0.0  # rests exactly
    high = dataclasses.replace(x, rotor_speed=1.1 * x.rotor_speed)
    dx = plant_derivative(0.0, high, 1.1 * x.rotor_speed / v.motor_gain, v, no_disturbance())
    # lift-off acceleration (T - mg)/m = g (1.1^2 - 1), upward (negative z)
    assert float(dx.vel_E[2]) == pytest.approx(-G * (1.1**2 - 1.0), rel=1e-12)
    xt = _rollout(high, 1.1 * x.rotor_speed / v.motor_gain, v, 1e-3, 500)
    assert float(xt.pos_E[2]) < -0.1
    # a downward-moving vehicle below the plane is projected back without bounce
    sunk = dataclasses.replace(
        x, pos_E=jnp.array([0.0, 0.0, 0.01]), vel_E=jnp.array([0.5, 0.0, 2.0])
    )
    proj, impact = ground_projection(sunk)
    assert float(proj.pos_E[2]) == 0.0 and float(proj.vel_E[2]) == 0.0 and float(impact) == 2.0
