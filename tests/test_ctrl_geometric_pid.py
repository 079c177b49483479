"""Geometric PID on SE(3): Lyapunov decrease on its design model, zero steady error."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from quadctl.controllers import geometric_pid as gpid
from quadctl.controllers.gains import GeometricPIDGains
from quadctl.controllers.geometric import AttitudeCommand, attitude_moments
from quadctl.core.lie import euler_zyx_to_quat_wxyz, quat_wxyz_derivative, quat_wxyz_to_R
from quadctl.dynamics.wind import make_wind
from quadctl.references.trajectories import Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.sim.perturbation import Perturbation
from quadctl.sim.scenarios import build_scenario


def test_lyapunov_decreases_with_constant_disturbance_moment(flyart):
    """The integral attitude law on the design model with a constant moment Delta.

    Design model J dOmega/dt + Omega x J Omega = M + Delta (3.65, no rotor damping, as
    the law's default without damping compensation), R_c = I, the law
    with its integral in continuous time (RK4, 1 kHz, 12 s) from (40, -25, 30) deg with
    Delta = (0.03, -0.02, 0.01) N m. V of the module docstring (Psi_2 = 2 - sqrt(1 + tr R)
    for the default large-angle e_R) never increases between steps (bound 1e-9 V(0) for
    rounding), and the attitude converges although Delta is never compensated explicitly.
    k_I = 0.2 (the property holds for any k_I > 0; the preset's 0.05 converges slower).
    """
    G = dataclasses.replace(GeometricPIDGains(), ki_R=np.float64(0.2))
    delta = jnp.array([0.03, -0.02, 0.01])
    k_R, k_I, c2 = float(G.kR1), float(G.ki_R), float(G.c2)
    J = jnp.asarray(flyart.inertia)
    cmd = AttitudeCommand(
        R_c=jnp.eye(3),
        omega_c=jnp.zeros(3),
        omega_c_dot=jnp.zeros(3),
        thrust=jnp.asarray(float(flyart.weight)),
        A=jnp.zeros(3),
    )

    def f(y):
        q, w, e_I = y
        R = quat_wxyz_to_R(q)
        M = attitude_moments(R, w, cmd, G, flyart) + gpid.integral_moment(e_I, G)
        e_R, e_w = gpid.attitude_errors(R, w, cmd, G)
        w_dot = (M + delta - jnp.cross(w, J * w)) / J
        return (quat_wxyz_derivative(q, w), w_dot, e_w + c2 * e_R)

    def V(y):
        q, w, e_I = y
        R = quat_wxyz_to_R(q)
        e_R, e_w = gpid.attitude_errors(R, w, cmd, G)
        psi2 = 2.0 - jnp.sqrt(1.0 + jnp.trace(R))
        e_t = e_I - delta / k_I
        return 0.5 * e_w @ (J * e_w) + k_R * psi2 + c2 * e_R @ (J * e_w) + 0.5 * k_I * e_t @ e_t

    def step(y, _):
        h = 1e-3
        add = lambda a, b, s: jax.tree_util.tree_map(lambda u, v: u + s * v, a, b)  # noqa: E731
        k1 = f(y)
        k2 = f(add(y, k1, h / 2))
        k3 = f(add(y, k2, h / 2))
        k4 = f(add(y, k3, h))
        y = jax.tree_util.tree_map(
            lambda u, a, b, c, d: u + h / 6 * (a + 2 * b + 2 * c + d), y, k1, k2, k3, k4
        )
        y = (y[0] / jnp.linalg.norm(y[0]), y[1], y[2])
        return y, (V(y), y[0])

    with jax.enable_x64(True):
        q0 = euler_zyx_to_quat_wxyz(jnp.radians(jnp.array([40.0, -25.0, 30.0])))
        y0 = (q0, jnp.zeros(3), jnp.zeros(3))
        _, (v, q) = jax.jit(lambda y: jax.lax.scan(step, y, None, length=12000))(y0)
        v, q = np.asarray(v), np.asarray(q)
    v0 = float(V(y0))
    assert np.diff(v).max() < 1e-9 * v0
    assert v[-1] < 0.05 * v0
    # the attitude error (to level) decays below 1 deg while Delta still acts (measured
    # 5.8 deg after 4 s, 0.97 after 10 s: a slowest pole near 0.3 rad/s)
    angle = 2.0 * np.degrees(np.arccos(np.clip(np.abs(q[-1, 0]), 0.0, 1.0)))
    assert angle < 1.0


def test_zero_steady_error_in_wind_and_with_thrust_bias(flyart):
    """Hold (0, 0, -2) m in a steady wind, and with a rotor's thrust off by 10 %.

    A 5 m/s wind (drag on), and 10 % more thrust on rotor 1 (the 'disturbance' scenario): after 30 s
    (wind: the integrand is bounded to the 0.5 m band at first, 0.46 cm left; 2.1 cm at 15 s)
    and 30 s (bias; the attitude integrator is slow) the position error is below 1 cm for the
    geometric PID. The geometric law without integral action keeps offsets of about 0.75 m and 0.41
    m (benchmarks/bench_integral_offset.py).
    """
    cfg = SimConfig(duration=30.0, log_dt=0.05)
    r = simulate(
        "geometric-pid",
        Hover(),
        gains="thesis",
        config=cfg,
        perturbation=Perturbation(wind=make_wind((0, 5, 0))),
    )
    assert r.status_name == "ok"
    assert np.linalg.norm(r.pos_E[-1] - r.ref_pos_E[-1]) < 0.01
    sc = build_scenario("disturbance", flyart, duration=30.0)
    cfg = SimConfig(duration=30.0, log_dt=0.05)
    r = simulate(
        "geometric-pid", sc.reference, gains="thesis", config=cfg, disturbance=sc.disturbance
    )
    assert r.status_name == "ok"
    assert np.linalg.norm(r.pos_E[-1] - r.ref_pos_E[-1]) < 0.01
