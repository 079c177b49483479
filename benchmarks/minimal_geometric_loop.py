"""A minimal hand-written closed loop of the same kind as quadctl's, to measure the gap (by hand).

    python benchmarks/minimal_geometric_loop.py [--repeats 15] [--hlo]

The loop below is written in plain JAX for one vehicle and one scenario, with nothing
quadctl's loop has for generality (no status, saturation log, divergence and ground checks,
no gain modes, no Euler set-point, no pytrees): Lee's SE(3) law as the thesis writes it
(thrust ``c(Psi) ||A||`` (3.73), ``e_R`` (3.72), moments (3.79)) with the same exact
``Omega_c``, ``dOmega_c/dt`` in closed form (the derivatives of ``R_c`` of (3.74)-(3.78)
along ``A(t)`` with the model's acceleration and jerk, as ``quadctl.controllers.geometric``),
the unsaturated mixer (``chi^-1``, square root, static motor gain), the plant of
``quadctl.dynamics.rigid_body`` with the first-order rotor lag (4.1), RK4 at 1 kHz, the
10 ms sensor delay as a ring buffer, logging the position at 100 Hz. It flies the
thesis's geometric figure-8 (``Figure8(omega=0.5)``, Table 3.7/3.8 gains, ``flyart``).

The script checks that it flies the same trajectory as ``quadctl``'s compiled rollout
(largest position difference over the 20 s, printed against 1e-6 m), then times both in
this process, alternating calls (medians of wall and CPU time, and of the paired
ratios), and with ``--hlo`` counts the operations of the optimised HLO of one step of each
(transcendentals, divisions, fusions, copies).
"""

from __future__ import annotations

import argparse
import os
import re
import time

os.environ.setdefault("QUADCTL_HOST_DEVICES", "1")

import jax
import jax.numpy as jnp
import numpy as np

import quadctl  # noqa: F401 - applies the XLA:CPU setting before JAX starts
from quadctl.core.conventions import GRAVITY as G

DT = 1e-3
DURATION = 20.0
LOG_EVERY = 10  # 100 Hz
DELAY = 10  # physics steps (10 ms)


def minimal_params(veh, gains, ref) -> dict[str, np.ndarray]:
    """Return the numbers the minimal loop needs: prepared vehicle, gains, figure-8."""
    f = lambda a: np.asarray(a, dtype=np.float64)  # noqa: E731
    return {
        "m": f(veh.mass),
        "inertia": f(veh.inertia),
        "damping": f(veh.damping),
        "mixer": f(veh.mixer),
        "mixer_inv": f(veh.mixer_inv),
        "hi": f(veh.max_rotor_speed) ** 2,
        "k_m": f(veh.motor_gain),
        "tau": f(veh.motor_time_constant),
        "th_max": f(veh.max_throttle),
        "k_x": f([gains.kx, gains.ky, gains.kz]),
        "k_v": f([gains.kvx, gains.kvy, gains.kvz]),
        "k_R": f([gains.kR1, gains.kR2, gains.kR3]),
        "k_w": f([gains.kw1, gains.kw2, gains.kw3]),
        "psi_max": f(gains.psi_max),
        "amp": f(ref.amplitude),
        "om": f(ref.omega),
        "alt": f(ref.altitude),
        "b1d": f([np.cos(ref.yaw), np.sin(ref.yaw), 0.0]),  # constant yaw set-point
    }


def build_minimal():
    """Return ``rollout(x0_flat, p)`` (positions, (n_log, 3)), ``step(k, c, p)``, ``law(m, t, p)``.

    ``p`` is :func:`minimal_params`: pass it as an argument of the jitted function (traced,
    as quadctl takes its vehicle, gains and reference) or close over it (XLA then folds
    the numbers into the code, which a library that batches over gains cannot do).
    """
    e3 = np.array([0.0, 0.0, 1.0])

    def quat_R(q):
        w, x, y, z = q[0], q[1], q[2], q[3]
        return jnp.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )

    def figure8(t, p):
        amp, om, alt = p["amp"], p["om"], p["alt"]
        s1, c1 = jnp.sin(om * t), jnp.cos(om * t)
        s2, c2 = jnp.sin(2 * om * t), jnp.cos(2 * om * t)
        z = 0.0 * t
        w2 = 2 * om
        pos = jnp.stack([amp * s1, 0.5 * amp * s2, z - alt])
        vel = jnp.stack([amp * om * c1, 0.5 * amp * w2 * c2, z])
        acc = jnp.stack([-amp * om**2 * s1, -0.5 * amp * w2**2 * s2, z])
        jerk = jnp.stack([-amp * om**3 * c1, -0.5 * amp * w2**3 * c2, z])
        snap = jnp.stack([amp * om**4 * s1, 0.5 * amp * w2**4 * s2, z])
        return pos, vel, acc, jerk, snap

    def unit(v, v_d, v_dd=None):
        n = jnp.sqrt(v @ v)
        u = v / n
        n_d = u @ v_d
        u_d = (v_d - u * n_d) / n
        if v_dd is None:
            return u, u_d, n, n_d
        n_dd = u_d @ v_d + u @ v_dd
        return (v_dd - 2.0 * u_d * n_d - u * n_dd) / n

    def law(meas, t, p):
        m, k_x, k_v, k_R, k_w = p["m"], p["k_x"], p["k_v"], p["k_R"], p["k_w"]
        psi_max, inertia, b1d = p["psi_max"], p["inertia"], p["b1d"]
        pos, v, q, w = meas[0:3], meas[3:6], meas[6:10], meas[10:13]
        R = quat_R(q)
        x_d, v_d, a_d, j_d, s_d = figure8(t, p)
        e_x, e_v = pos - x_d, v - v_d
        A = -k_x * e_x - k_v * e_v - m * G * e3 + m * a_d  # (3.73)
        acc0 = G * e3
        Re3 = R[:, 2]
        # first pass: R_c and its rate along (A, A_dot) need f first (thesis thrust)
        b3 = -A / jnp.sqrt(A @ A)
        c = jnp.cross(b3, b1d)
        b2 = c / jnp.sqrt(c @ c)
        b1 = jnp.cross(b2, b3)
        Rc = jnp.stack([b1, b2, b3], axis=1)
        psi = 0.5 * jnp.sum(k_R * (1.0 - jnp.sum(Rc * R, axis=0)))  # (3.71)
        raw = (psi_max - psi) / psi_max
        cpsi = jnp.clip(raw, 0.0, 1.0)
        nA = jnp.sqrt(A @ A)
        thrust = cpsi * nA  # (3.73)
        acc = acc0 - (thrust / m) * Re3
        A_d = -k_x * e_v - k_v * (acc - a_d) + m * j_d
        b3, b3_d, _, _ = unit(-A, -A_d)
        c = jnp.cross(b3, b1d)
        c_d = jnp.cross(b3_d, b1d)
        b2, b2_d, _, _ = unit(c, c_d)
        b1 = jnp.cross(b2, b3)
        b1_d = jnp.cross(b2_d, b3) + jnp.cross(b2, b3_d)
        Rc = jnp.stack([b1, b2, b3], axis=1)
        Rc_d = jnp.stack([b1_d, b2_d, b3_d], axis=1)
        hat_w = jnp.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        R_dot = R @ hat_w
        psi_dot = -0.5 * jnp.sum(k_R * (jnp.sum(Rc_d * R, axis=0) + jnp.sum(Rc * R_dot, axis=0)))
        inside = (raw > 0.0) & (raw < 1.0)
        c_dot = jnp.where(inside, -psi_dot / psi_max, 0.0)
        f_dot = c_dot * nA + cpsi * (A @ A_d) / nA
        jerk = -(f_dot * Re3 + thrust * R_dot[:, 2]) / m
        A_dd = -k_x * (acc - a_d) - k_v * (jerk - j_d) + m * s_d
        b3_dd = unit(-A, -A_d, -A_dd)
        c_dd = jnp.cross(b3_dd, b1d)
        b2_dd = unit(c, c_d, c_dd)
        b1_dd = jnp.cross(b2_dd, b3) + 2.0 * jnp.cross(b2_d, b3_d) + jnp.cross(b2, b3_dd)
        # Omega_c = (R_c^T R_c_dot)^vee and its derivative, entry by entry
        om_c = jnp.stack([b3 @ b2_d, b1 @ b3_d, b2 @ b1_d])
        om_c_d = jnp.stack(
            [b3_d @ b2_d + b3 @ b2_dd, b1_d @ b3_d + b1 @ b3_dd, b2_d @ b1_d + b2 @ b1_dd]
        )
        RtRc = R.T @ Rc
        E = RtRc.T - RtRc  # R_c^T R - R^T R_c
        e_R = 0.5 * jnp.stack([E[2, 1], E[0, 2], E[1, 0]])  # (3.72)
        w_c = RtRc @ om_c
        e_w = w - w_c
        M = (
            -k_R * e_R
            - k_w * e_w
            + jnp.cross(w, inertia * w)
            - inertia * (jnp.cross(w, w_c) - RtRc @ om_c_d)
        )  # (3.79)
        return jnp.concatenate([thrust[None], M])

    def deriv(x, th, p):
        m, mixer, damping, inertia = p["m"], p["mixer"], p["damping"], p["inertia"]
        k_m, tau = p["k_m"], p["tau"]
        v, q, w, rot = x[3:6], x[6:10], x[10:13], x[13:17]
        R = quat_R(q)
        wr = mixer @ (rot * rot)
        acc = -(wr[0] / m) * R[:, 2] + G * e3
        moment = wr[1:] + damping * w
        w_dot = (moment - jnp.cross(w, inertia * w)) / inertia
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        p_, q_, r_ = w[0], w[1], w[2]
        q_dot = 0.5 * jnp.stack(
            [
                -qx * p_ - qy * q_ - qz * r_,
                qw * p_ + qy * r_ - qz * q_,
                qw * q_ + qz * p_ - qx * r_,
                qw * r_ + qx * q_ - qy * p_,
            ]
        )
        rot_dot = (k_m * th - rot) / tau
        return jnp.concatenate([v, acc, q_dot, w_dot, rot_dot])

    def step(k, carry, p):
        x, ring = carry
        slot = k % DELAY
        meas = ring[slot]
        wrench = law(meas, k * DT, p)
        w2 = jnp.clip(p["mixer_inv"] @ wrench, 0.0, p["hi"])
        th = jnp.clip(jnp.sqrt(w2) / p["k_m"], 0.0, p["th_max"])
        k1 = deriv(x, th, p)
        k2 = deriv(x + 0.5 * DT * k1, th, p)
        k3 = deriv(x + 0.5 * DT * k2, th, p)
        k4 = deriv(x + DT * k3, th, p)
        x_new = x + (DT / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        q = x_new[6:10]
        x_new = x_new.at[6:10].set(q / jnp.sqrt(q @ q))
        ring = ring.at[slot].set(x[:13])
        return x_new, ring

    def rollout(x0, p):
        ring0 = jnp.broadcast_to(x0[:13], (DELAY, 13))

        def block(c, i):
            x, ring, k = c
            pos = x[:3]
            x, ring = jax.lax.fori_loop(k, k + LOG_EVERY, lambda i, cc: step(i, cc, p), (x, ring))
            return (x, ring, k + LOG_EVERY), pos

        n_log = int(round(DURATION / DT)) // LOG_EVERY
        _, log = jax.lax.scan(block, (x0, ring0, jnp.int32(0)), None, length=n_log)
        return log

    return rollout, step, law


def _hlo_counts(text: str) -> dict[str, int]:
    ops = ("sine", "cosine", "atan2", "sqrt", "rsqrt", "divide", "power", "dot", "copy")
    counts = {op: len(re.findall(rf"= \S+ {op}\(", text)) for op in ops}
    counts["fusion"] = len(re.findall(r"= \S+ fusion\(", text))
    counts["instructions"] = len(re.findall(r"^\s+\S+ = ", text, flags=re.M))
    return counts


def main() -> None:
    """Check the trajectories agree, time both paired and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--hlo", action="store_true", help="count the ops of one step's HLO")
    a = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    from jax.flatten_util import ravel_pytree

    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.references import Figure8
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.api import _as_f64, _flying_start, compiled_rollout
    from quadctl.sim.config import SimConfig
    from quadctl.sim.loop import FlightInputs, build_period, initial_carry, prepare_inputs
    from quadctl.vehicle import load_vehicle
    from quadctl.vehicle.derived import prepare_vehicle

    ctrl = get_controller("geometric")
    gains = ctrl.default_gains()
    veh = load_vehicle("flyart")
    ref = Figure8(omega=np.float64(0.5))
    x0, veh, gains, ref, dist, noise = _as_f64(
        (_flying_start(veh, ref), veh, gains, ref, no_disturbance(), SensorNoise())
    )
    key = jax.random.PRNGKey(0)
    cfg = SimConfig(duration=DURATION, dt=DT, log_dt=DT * LOG_EVERY, sensor_delay=DELAY * DT)
    quad = compiled_rollout(ctrl, cfg, False)
    rollout, step, _ = build_minimal()
    params = minimal_params(prepare_vehicle(veh), gains, ref)
    x0_flat = ravel_pytree(x0)[0]
    mini = jax.jit(rollout)  # the numbers as arguments, like quadctl's
    mini_const = jax.jit(lambda x: rollout(x, params))  # the numbers folded into the code

    inputs = FlightInputs(x0, veh, gains, ref, dist, noise, key)
    carry, log = quad(inputs)
    pos_q = np.asarray(log.x.pos_E)
    sat = float(np.max(np.asarray(log.saturation)))
    for name, pos in (
        ("arguments", np.asarray(mini(x0_flat, params))),
        ("constants", np.asarray(mini_const(x0_flat))),
    ):
        diff = float(np.max(np.abs(pos_q - pos)))
        print(
            f"same trajectory ({name}): max |pos_quadctl - pos_minimal| over {DURATION:g} s = "
            f"{diff:.2e} m (target <= 1e-6; quadctl: saturation flag max {sat:g}, status "
            f"{int(carry.status)})"
        )

    def timed(fn, *args):
        c0, t0 = time.process_time(), time.perf_counter()
        jax.block_until_ready(fn(*args))
        return time.perf_counter() - t0, time.process_time() - c0

    runs = {
        "quadctl compiled rollout": (quad, (inputs,)),
        "minimal loop, numbers as arguments": (mini, (x0_flat, params)),
        "minimal loop, numbers as constants": (mini_const, (x0_flat,)),
    }
    for fn, args in runs.values():
        timed(fn, *args)
    t: dict[str, list] = {k: [] for k in runs}
    for _ in range(a.repeats):
        for k, (fn, args) in runs.items():
            t[k].append(timed(fn, *args))
    arr = {k: np.array(v) for k, v in t.items()}
    base = arr["quadctl compiled rollout"]
    n_steps = int(round(DURATION / DT))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, jax {jax.__version__}")
    print(
        "| 20 s figure-8, log 100 Hz | wall median [ms] | CPU median [ms] | CPU µs/step "
        "| quadctl / this, paired CPU |\n|---|---|---|---|---|"
    )
    for k, v in arr.items():
        w, c = np.median(v[:, 0]) * 1e3, np.median(v[:, 1]) * 1e3
        print(
            f"| {k} | {w:.2f} | {c:.2f} | {c * 1e3 / n_steps:.3f} "
            f"| {np.median(base[:, 1] / v[:, 1]):.2f} |"
        )

    if a.hlo:
        tick = build_period(ctrl, cfg, False)
        prepared = prepare_inputs(inputs)
        c0 = initial_carry(ctrl, cfg, prepared)
        q_step = jax.jit(lambda c: tick(c, prepared)[0])
        ring0 = jnp.broadcast_to(x0_flat[:13], (DELAY, 13))
        m_step = jax.jit(lambda c, k, p: step(k, c, p))  # everything an argument, as quadctl's
        rows = [
            ("quadctl tick", q_step.lower(c0).compile().as_text()),
            (
                "minimal step",
                m_step.lower((x0_flat, ring0), jnp.int32(5), params).compile().as_text(),
            ),
        ]
        counts = [(n, _hlo_counts(t)) for n, t in rows]
        keys = list(counts[0][1])
        print("| optimised HLO of one step | " + " | ".join(keys) + " |")
        print("|---" * (len(keys) + 1) + "|")
        for n, cnt in counts:
            print(f"| {n} | " + " | ".join(str(cnt[k]) for k in keys) + " |")


if __name__ == "__main__":
    main()
