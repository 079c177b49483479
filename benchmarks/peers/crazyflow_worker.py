"""crazyflow side of the peer benchmark: one job per process, result as one JSON line.

    python benchmarks/peers/crazyflow_worker.py '{"kind": "single", "model": "matched", ...}'

crazyflow 0.4.0, drone cf2x_L250 (Crazyflie 2.x), first_principles dynamics, its Mellinger
controller (state -> attitude -> force/torque -> rotor speeds, the Crazyflie firmware's
geometric SE(3) law) with every stage at the physics rate, RK4 (``Integrator.rk4``).

The flight is one jitted ``lax.scan`` over crazyflow's own pure step function
(``sim.build_step_fn()``), the figure-8 set-point staged each physics step with
``crazyflow.sim.functional.state_control`` inside the scan and the position read out
every 10 ms: the fastest way we found to drive crazyflow, faster than calling
``sim.state_control`` / ``sim.step`` from Python (which pays a host round trip per
control period), and the same logging decimation as the quadctl side.

``driver = "step"`` instead drives crazyflow from Python as its README shows
(``sim.state_control(cmd)`` then ``sim.step(sim.freq // sim.control_freq)`` per control
period, state controller at crazyflow's default 100 Hz).

``model``: ``"matched"`` replaces crazyflow's cf2x_L250 rotor model with the numbers in
``crazyflie_crazyflow.toml`` (pure-quadratic thrust and torque through crazyflow's hover
point, symmetric first-order rotor lag, no propeller gyroscopics, no drag; see that file),
the same physics quadctl simulates; ``"stock"`` keeps crazyflow's own model.
``precision``: ``"float64"`` (``jax_enable_x64``, matched to quadctl) or ``"float32"``
(crazyflow's default).
"""

from __future__ import annotations

import json
import sys
import time

job = json.loads(sys.argv[1])
t_start = time.perf_counter()
import crazyflow  # noqa: E402, F401  must precede scipy (it sets SCIPY_ARRAY_API)
import jax  # noqa: E402

if job.get("precision", "float64") == "float64":
    jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from crazyflow import Control, Drone, Dynamics, Sim  # noqa: E402
from crazyflow.sim import functional as F  # noqa: E402
from crazyflow.sim.integration import Integrator  # noqa: E402
from crazyflow.sim.sharding import world_mesh  # noqa: E402

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
import tomllib  # noqa: E402

from common import FIG8, VEHICLE_CRAZYFLOW, P, peak_rss_mb, tracking  # noqa: E402

t_import = time.perf_counter() - t_start
RPM = 60.0 / (2.0 * np.pi)  # rpm per rad/s


def matched_params(sim: Sim) -> None:
    """Put the numbers of ``crazyflie_crazyflow.toml`` into the sim (plant and allocation)."""
    v = tomllib.loads(VEHICLE_CRAZYFLOW.read_text())
    k_rpm = v["thrust_coefficient_KT"] / RPM**2  # N/rpm^2
    q_rpm = v["torque_coefficient_KQ"] / RPM**2  # N m/rpm^2
    tau = v["motor_time_constant"]
    d = sim.data
    p = d.params
    dtype = p.mass.dtype
    rtol = 1e-12 if dtype == jnp.float64 else 1e-6  # crazyflow's own numbers, as stored
    assert np.isclose(float(p.mass[0]), v["mass"], rtol=rtol, atol=0)
    assert np.allclose(np.diag(np.asarray(p.J)), v["inertia"], rtol=rtol, atol=0)
    assert np.isclose(float(p.L[0]) * np.sqrt(2.0), v["arm_length"], rtol=rtol, atol=0)
    p = p.replace(
        rpm2thrust=jnp.asarray([[0.0, 0.0, k_rpm]], dtype),
        rpm2torque=jnp.asarray([[0.0, 0.0, q_rpm]], dtype),
        rotor_dyn_coef=jnp.asarray([[1.0 / tau, 0.0, 1.0 / tau, 0.0]], dtype),
        prop_inertia=jnp.zeros_like(p.prop_inertia),
        drag_matrix=jnp.zeros_like(p.drag_matrix),
    )
    ft = d.controls.force_torque
    ft_params = dict(ft.params)
    ft_params["rpm2thrust"] = jnp.asarray([0.0, 0.0, k_rpm], dtype)
    ctrl = d.controls.replace(force_torque=ft.replace(params=ft_params))
    sim.data = d.replace(params=p, controls=ctrl)


def run_step() -> dict:
    """Crazyflow driven as its README shows: ``sim.state_control(cmd)``, ``sim.step(...)``.

    ``Sim`` with its default state-controller rate (100 Hz) and every other stage at the
    physics rate, matched model; the figure-8 set-point is staged each control period from
    Python and the loop steps ``sim.freq // sim.control_freq`` physics steps, reading the
    position every 10 ms, as a user of the README's loop does.
    """
    t0 = time.perf_counter()
    rate = int(job["rate"])
    sim = Sim(
        n_worlds=1,
        n_drones=1,
        drone=Drone.cf2x_L250,
        dynamics=Dynamics.first_principles,
        control=Control.state,
        integrator=Integrator(job.get("integrator", "rk4")),
        freq=rate,
        state_freq=100,
        attitude_freq=rate,
        body_rate_freq=rate,
        force_torque_freq=rate,
    )
    matched_params(sim)
    st = sim.data.states
    dtype = st.pos.dtype
    p = sim.data.params
    k0, k1, k2 = (float(x) for x in np.asarray(p.rpm2thrust)[0])
    f_h = float(p.mass[0]) * 9.81 / 4.0
    rpm_h = (-k1 + np.sqrt(k1 * k1 - 4.0 * k2 * (k0 - f_h))) / (2.0 * k2)
    init = st.replace(
        pos=jnp.broadcast_to(jnp.asarray(FIG8.zup(np.array(0.0), 0), dtype), st.pos.shape),
        vel=jnp.broadcast_to(jnp.asarray(FIG8.zup(np.array(0.0), 1), dtype), st.vel.shape),
        rotor_vel=jnp.full(st.rotor_vel.shape, rpm_h, dtype),
    )
    data0 = sim.data.replace(states=init)
    a, w, h = FIG8.amplitude, FIG8.omega, FIG8.altitude
    n_sub = sim.freq // sim.control_freq
    n_ctrl = int(round(float(job["duration"]) * sim.control_freq))

    def cmd_at(t: float) -> np.ndarray:
        s, c, s2, c2 = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)
        cmd = np.zeros((1, 1, 16))
        cmd[0, 0, :9] = [
            a * s,
            -0.5 * a * s2,
            h,
            a * w * c,
            -a * w * c2,
            0.0,
            -a * w * w * s,
            2 * a * w * w * s2,
            0.0,
        ]
        cmd[0, 0, 12] = 1.0  # quat xyzw: yaw 0
        return cmd

    def fly() -> np.ndarray:
        sim.data = data0
        pos = np.empty((n_ctrl, 3))
        for k in range(n_ctrl):
            pos[k] = np.asarray(sim.data.states.pos[0, 0])
            sim.state_control(cmd_at(k / sim.control_freq))
            sim.step(n_sub)
        return pos

    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    pos = fly()  # the first flight compiles
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(int(job.get("repeats", 3))):
        t0 = time.perf_counter()
        pos = fly()
        times.append(time.perf_counter() - t0)
    stride = max(1, sim.control_freq // 100)
    pos_ned = pos[::stride] @ P.T
    t = np.arange(pos_ned.shape[0]) * stride / sim.control_freq
    steps = n_ctrl * n_sub
    run_s = float(np.median(times))
    res = {
        "side": "crazyflow",
        "model": "matched",
        "driver": "step",
        "integrator": job.get("integrator", "rk4"),
        "precision": str(dtype),
        "import_s": t_import,
        "setup_s": t_setup,
        "compile_s": t_first - run_s,
        "run_s": run_s,
        "run_all_s": times,
        "steps": steps,
        "N": 1,
        "steps_per_s": steps / run_s,
        "vehicle_steps_per_s": steps / run_s,
        "ok_fraction": float(np.all(np.isfinite(pos)) and abs(pos[-1, 2] - h) < 5.0),
        "devices": 1,
        "peak_rss_MB": peak_rss_mb(),
        "jax": jax.__version__,
    }
    res.update(tracking(t, pos_ned))
    return res


def run() -> dict:
    """Run the job; see the module docstring."""
    if job.get("driver") == "step":
        return run_step()
    t0 = time.perf_counter()
    rate = int(job["rate"])
    n = int(job.get("N", 1))
    devices = int(job.get("devices", 1))
    mesh = world_mesh(jax.devices()) if devices > 1 and n % devices == 0 else None
    sim = Sim(
        n_worlds=n,
        n_drones=1,
        drone=Drone.cf2x_L250,
        dynamics=Dynamics.first_principles,
        control=Control.state,
        integrator=Integrator(job.get("integrator", "rk4")),
        freq=rate,
        state_freq=rate,
        attitude_freq=rate,
        body_rate_freq=rate,
        force_torque_freq=rate,
        mesh=mesh,
    )
    if job.get("model", "matched") == "matched":
        matched_params(sim)
    st = sim.data.states
    dtype = st.pos.dtype
    p0 = FIG8.zup(np.array(0.0), 0)
    v0 = FIG8.zup(np.array(0.0), 1)
    # flying start: on the curve, at its velocity, level, rotors at the hover speed
    p = sim.data.params
    k0, k1, k2 = (float(x) for x in np.asarray(p.rpm2thrust)[0])
    f_h = float(p.mass[0]) * 9.81 / 4.0
    rpm_h = (-k1 + np.sqrt(k1 * k1 - 4.0 * k2 * (k0 - f_h))) / (2.0 * k2)
    st = st.replace(
        pos=jnp.broadcast_to(jnp.asarray(p0, dtype), st.pos.shape),
        vel=jnp.broadcast_to(jnp.asarray(v0, dtype), st.vel.shape),
        rotor_vel=jnp.full(st.rotor_vel.shape, rpm_h, dtype),
    )
    sim.data = sim.data.replace(states=st)
    step = sim.build_step_fn()
    dt = 1.0 / rate
    k_log = rate // 100
    n_log = int(round(float(job["duration"]) * 100))
    a, w, h = FIG8.amplitude, FIG8.omega, FIG8.altitude

    def ref(t: jax.Array) -> jax.Array:
        s, c, s2, c2 = jnp.sin(w * t), jnp.cos(w * t), jnp.sin(2 * w * t), jnp.cos(2 * w * t)
        z = 0.0 * t
        cmd = jnp.stack(
            [
                a * s,
                -0.5 * a * s2,
                h + z,  # pos, z-up (common.P applied to quadctl's NED curve)
                a * w * c,
                -a * w * c2,
                z,  # vel
                -a * w * w * s,
                2 * a * w * w * s2,
                z,  # acc
                z,
                z,
                z,
                1.0 + z,  # quat xyzw: yaw 0
                z,
                z,
                z,
            ]  # body rates
        )
        return cmd.astype(dtype)

    def fly(data):
        def phys(i, d):
            cmd = jnp.broadcast_to(ref(d.core.steps[0, 0] * dt), (n, 1, 16))
            return step(F.state_control(d, cmd), n_steps=1)

        def block(d, _):
            pos = d.states.pos[0, 0]  # log at the block start, as quadctl
            return jax.lax.fori_loop(0, k_log, phys, d), pos

        return jax.lax.scan(block, data, None, length=n_log)

    fly_j = jax.jit(fly)
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    compiled = fly_j.lower(sim.data).compile()
    t_compile = time.perf_counter() - t0
    out = jax.block_until_ready(compiled(sim.data))
    times = []
    for _ in range(int(job.get("repeats", 3))):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(sim.data))
        times.append(time.perf_counter() - t0)
    final, pos_zup = out
    pos_ned = np.asarray(pos_zup, float) @ P.T
    t = np.arange(n_log) * k_log * dt
    steps = n_log * k_log
    fin = np.asarray(final.states.pos)
    ok = np.all(np.isfinite(fin), axis=(-1, -2)) & (np.abs(fin[..., 0, 2] - h) < 5.0)
    res = {
        "side": "crazyflow",
        "model": job.get("model", "matched"),
        "integrator": job.get("integrator", "rk4"),
        "precision": str(dtype),
        "import_s": t_import,
        "setup_s": t_setup,
        "compile_s": t_compile,
        "run_s": float(np.median(times)),
        "run_all_s": times,
        "steps": steps,
        "N": n,
        "steps_per_s": steps / float(np.median(times)),
        "vehicle_steps_per_s": n * steps / float(np.median(times)),
        "ok_fraction": float(np.mean(ok)),
        "devices": len(jax.devices()) if mesh is not None else 1,
        "peak_rss_MB": peak_rss_mb(),
        "jax": jax.__version__,
    }
    res.update(tracking(t, pos_ned))
    return res


if __name__ == "__main__":
    print(json.dumps(run()))
