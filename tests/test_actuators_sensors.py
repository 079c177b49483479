"""Mixer (2.37), saturation priority, motor lag (4.1), sensor delay."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.actuators.mixer import mix
from quadctl.actuators.motor import motor_derivative
from quadctl.references import AttitudeStep
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig, SimError
from quadctl.sim.integrators import rk4_step


def test_mixer_equals_thesis_matrix(flyart):
    kt, kq, b = float(flyart.K_T), float(flyart.K_Q), float(flyart.arm_length)
    c = kt * b / math.sqrt(2)
    chi = np.array(
        [  # typed from (2.37)
            [kt, kt, kt, kt],
            [c, -c, -c, c],
            [c, c, -c, -c],
            [-kq, kq, -kq, kq],
        ]
    )
    np.testing.assert_allclose(np.asarray(flyart.mixer), chi, rtol=1e-14, atol=0)
    np.testing.assert_allclose(np.asarray(flyart.mixer_inv) @ chi, np.eye(4), atol=1e-12)


def test_mix_inverts_inside_limits(flyart):
    w = jnp.array([10.5, 0.05, -0.03, 0.004])
    speeds, sat = mix(w, flyart)
    np.testing.assert_allclose(np.asarray(flyart.mixer @ speeds**2), np.asarray(w), rtol=1e-12)
    assert not bool(sat)


def test_saturation_gives_up_yaw_first(flyart):
    # Large yaw demand with moderate thrust/roll: thrust and roll kept exactly, yaw reduced.
    w = jnp.array([12.0, 0.2, 0.0, 0.5])
    speeds, sat = mix(w, flyart)
    got = np.asarray(flyart.mixer @ speeds**2)
    assert bool(sat)
    np.testing.assert_allclose(
        got[:3], np.asarray(w[:3]), rtol=1e-12, atol=1e-14
    )  # N, N m: round-off
    assert 0 < got[3] < 0.5
    assert np.all(np.asarray(speeds) <= float(flyart.max_rotor_speed) * (1 + 1e-12))
    # impossible thrust: clipped to 4 K_T Omega_max^2, rotors at the limit
    speeds, sat = mix(jnp.array([1e3, 0.0, 0.0, 0.0]), flyart)
    np.testing.assert_allclose(np.asarray(speeds), float(flyart.max_rotor_speed), rtol=1e-12)


def test_motor_step_reaches_63_percent_at_tau(flyart):
    tau, k = float(flyart.motor_time_constant), float(flyart.motor_gain)
    n = 920  # dt = 1e-4 s -> t = tau exactly
    th = jnp.full(4, 100.0)

    def body(w, _):
        return rk4_step(lambda t, w: motor_derivative(w, th, flyart), 0.0, w, tau / n), None

    w = jax.lax.scan(body, jnp.zeros(4), None, length=n)[0]
    # 1 - e^-1 = 0.63212 of the final value k * throttle; RK4 error ~ (dt/tau)^4 ≈ 1e-12
    np.testing.assert_allclose(np.asarray(w) / (k * 100.0), 1 - math.exp(-1), rtol=1e-9)


def test_sensor_delay_is_exact():
    cfg = SimConfig(duration=1.0, sensor_delay=0.01, attitude_only=True, log_dt=1e-3)
    r = simulate(
        "backstepping",
        AttitudeStep(amplitude=np.array([0.0, 0.5, 0.0]), step_time=np.float64(0.1)),
        gains="thesis",
        config=cfg,
    )
    d = 10  # 0.01 s at 1 kHz
    # measured quantities at sample k equal the true ones at k - 10, bit for bit
    np.testing.assert_array_equal(r.meas_omega_B[d:], r.omega_B[:-d])
    np.testing.assert_array_equal(r.meas_quat_wxyz[d:], r.quat_wxyz[:-d])
    assert np.abs(r.omega_B[d:] - r.omega_B[:-d]).max() > 1e-3  # the signal does move


def test_delay_must_be_whole_samples():
    with pytest.raises(SimError, match="integer multiple"):
        SimConfig(sensor_delay=0.0105)


def test_attitude_priority_keeps_moments_and_gives_up_thrust(flyart):
    # Thrust far above the rotors' limit with a roll demand: "attitude" priority delivers the
    # roll moment exactly and the most thrust that leaves room for it; "thrust" priority,
    # which keeps thrust only up to hover when the moments do not fit above it
    # (thrust_first_collective), now delivers the same.
    w = jnp.array([100.0, 0.3, 0.0, 0.0])
    s_thr, _ = mix(w, flyart, "thrust")
    s_att, sat = mix(w, flyart, "attitude")
    got_thr = np.asarray(flyart.mixer @ s_thr**2)
    got_att = np.asarray(flyart.mixer @ s_att**2)
    assert got_thr[1] == pytest.approx(0.3, rel=1e-9)
    np.testing.assert_allclose(got_thr, got_att, rtol=1e-9)
    assert bool(sat) and got_att[1] == pytest.approx(0.3, rel=1e-9)
    assert np.max(np.asarray(s_att)) == pytest.approx(float(flyart.max_rotor_speed), rel=1e-12)
    # inside the limits both priorities invert exactly
    w_in = jnp.array([10.5, 0.05, -0.03, 0.004])
    for prio in ("thrust", "attitude"):
        sp, sat = mix(w_in, flyart, prio)
        np.testing.assert_allclose(np.asarray(flyart.mixer @ sp**2), np.asarray(w_in), rtol=1e-12)
        assert not bool(sat)
