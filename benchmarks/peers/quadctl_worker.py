"""quadctl side of the peer benchmark: one job per process, result as one JSON line.

    python benchmarks/peers/quadctl_worker.py '{"kind": "single", "vehicle": "rotorpy", ...}'

Geometric controller (thrust_mode = 1, the projection f = -A . R e3, as RotorPy's and the
Mellinger law), RK4, controller at the physics rate, no sensor delay, no noise, logging
decimated to 100 Hz (``SimConfig(log_dt=0.01)``), float64, the compiled rollout called
directly; ``kind = "api"`` instead calls ``simulate()`` as the README does. With ``devices > 1`` the
batch is sharded over that many XLA host devices (the caller sets
``XLA_FLAGS=--xla_force_host_platform_device_count``).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from typing import Any

t_start = time.perf_counter()
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from quadctl.controllers import get_controller  # noqa: E402
from quadctl.controllers.gains import GeometricGains  # noqa: E402
from quadctl.dynamics.rigid_body import no_disturbance  # noqa: E402
from quadctl.dynamics.state import hover_state  # noqa: E402
from quadctl.references import Figure8  # noqa: E402
from quadctl.sensors.sensors import SensorNoise  # noqa: E402
from quadctl.sim.api import _as_f64, compiled_rollout  # noqa: E402
from quadctl.sim.config import SimConfig  # noqa: E402
from quadctl.sim.loop import FlightInputs  # noqa: E402
from quadctl.vehicle import load_vehicle  # noqa: E402

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from common import (  # noqa: E402
    FIG8,
    ROTORPY_SE3,
    SLOW_MOTOR_SE3,
    VEHICLE_CRAZYFLOW,
    VEHICLE_ROTORPY,
    SE3Gains,
    peak_rss_mb,
    tracking,
)

t_import = time.perf_counter() - t_start


def load_peer_vehicle(path: Any) -> Any:
    """Load a peer vehicle file with quadctl's rotor damping ``D_stab`` off (solidity 0).

    The peers have no such term; a vehicle file cannot say 0 (its bound is 1e-3), so the
    file holds the bound and the harness zeroes it here.
    """
    return dataclasses.replace(load_vehicle(path), solidity=np.float64(0.0))


def geometric_gains(se3: SE3Gains, mass: float, inertia: np.ndarray) -> GeometricGains:
    """Build quadctl ``GeometricGains`` from per-unit-mass/inertia SE(3) gains."""
    f = np.float64
    kx, kv = (f(mass * k) for k in se3.kp), (f(mass * k) for k in se3.kd)
    kR = (f(i * k) for i, k in zip(inertia, se3.kR))
    kw = (f(i * k) for i, k in zip(inertia, se3.kw))
    kx, kv, kR, kw = list(kx), list(kv), list(kR), list(kw)
    return GeometricGains(
        kx=kx[0],
        ky=kx[1],
        kz=kx[2],
        kvx=kv[0],
        kvy=kv[1],
        kvz=kv[2],
        kR1=kR[0],
        kR2=kR[1],
        kR3=kR[2],
        kw1=kw[0],
        kw2=kw[1],
        kw3=kw[2],
        thrust_mode=f(1.0),
        attitude_error=f(0.0),
    )


def run_api(job: dict) -> dict:
    """Fly through the public API as the README shows it: ``simulate()`` with its defaults.

    Same vehicle, gains, figure-8 and physics rate as ``run``, no sensor delay (the peers
    have none); everything else is ``simulate``'s default (default logging, float64, the
    XLA:CPU setting that ``import quadctl`` applies). Timed: the whole ``simulate()`` call
    (checks, rollout, result arrays), median of ``repeats`` calls after the first.
    """
    from quadctl.sim.api import simulate

    veh = load_peer_vehicle(VEHICLE_CRAZYFLOW)
    gains = geometric_gains(SLOW_MOTOR_SE3, float(veh.mass), np.asarray(veh.inertia))
    f = np.float64
    ref = Figure8(amplitude=f(FIG8.amplitude), omega=f(FIG8.omega), altitude=f(FIG8.altitude))
    dt = 1.0 / job["rate"]
    cfg = SimConfig(duration=float(job["duration"]), dt=dt, sensor_delay=0.0)
    t0 = time.perf_counter()
    r = simulate("geometric", ref, vehicle=veh, gains=gains, config=cfg)
    first = time.perf_counter() - t0
    times = []
    for _ in range(int(job.get("repeats", 3))):
        t0 = time.perf_counter()
        r = simulate("geometric", ref, vehicle=veh, gains=gains, config=cfg)
        times.append(time.perf_counter() - t0)
    steps = round(cfg.duration / dt)
    run_s = float(np.median(times))
    res = {
        "side": "quadctl",
        "precision": "float64",
        "import_s": t_import,
        "setup_s": 0.0,
        "compile_s": first - run_s,
        "run_s": run_s,
        "run_all_s": times,
        "steps": steps,
        "N": 1,
        "steps_per_s": steps / run_s,
        "vehicle_steps_per_s": steps / run_s,
        "ok_fraction": float(r.status_name == "ok"),
        "devices": len(jax.devices()),
        "peak_rss_MB": peak_rss_mb(),
        "jax": jax.__version__,
        "xla_flags": __import__("os").environ.get("XLA_FLAGS", ""),
    }
    res.update(tracking(r.t, r.pos_E))
    return res


def run(job: dict) -> dict:
    """Run one job; see the module docstring."""
    if job["kind"] == "api":
        return run_api(job)
    jax.config.update("jax_enable_x64", True)
    t0 = time.perf_counter()
    if job["vehicle"] == "rotorpy":
        veh = load_peer_vehicle(VEHICLE_ROTORPY)
        se3 = ROTORPY_SE3
    else:
        veh = load_peer_vehicle(VEHICLE_CRAZYFLOW)
        se3 = SLOW_MOTOR_SE3  # see common.SLOW_MOTOR_SE3: mellinger_se3 is unstable here
    gains = geometric_gains(se3, float(veh.mass), np.asarray(veh.inertia))
    f = np.float64
    ref = Figure8(amplitude=f(FIG8.amplitude), omega=f(FIG8.omega), altitude=f(FIG8.altitude))
    r0 = ref.at(jnp.asarray(0.0))
    x0 = hover_state(veh, pos_E=r0.pos_E, vel_E=r0.vel_E)  # flying start, level, rotors at hover
    n = int(job.get("N", 1))
    batched: tuple[str, ...] = ()
    if job["kind"] == "batch":
        x0 = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + a.shape), x0)
        batched = ("x0",)
    dt = 1.0 / job["rate"]
    cfg = SimConfig(duration=float(job["duration"]), dt=dt, sensor_delay=0.0, log_dt=0.01)
    args = _as_f64((x0, veh, gains, ref, no_disturbance(), SensorNoise()))
    if batched and int(job.get("devices", 1)) > 1:
        mesh = jax.sharding.Mesh(np.array(jax.devices()), ("batch",))
        spec = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
        args = (jax.device_put(args[0], spec),) + args[1:]
    inputs = FlightInputs(*args, jax.random.PRNGKey(0))
    fn = compiled_rollout(get_controller("geometric"), cfg, False, batched)
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    compiled = fn.lower(inputs).compile()
    t_compile = time.perf_counter() - t0
    out = jax.block_until_ready(compiled(inputs))
    times = []
    for _ in range(int(job.get("repeats", 3))):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(inputs))
        times.append(time.perf_counter() - t0)
    carry, log = out
    steps = round(cfg.duration / dt)
    pos = np.asarray(log.x.pos_E)
    t = np.asarray(log.t)
    if batched:
        pos, t = pos[0], t[0]
    res = {
        "side": "quadctl",
        "precision": "float64",
        "import_s": t_import,
        "setup_s": t_setup,
        "compile_s": t_compile,
        "run_s": float(np.median(times)),
        "run_all_s": times,
        "steps": steps,
        "N": n,
        "steps_per_s": steps / float(np.median(times)),
        "vehicle_steps_per_s": n * steps / float(np.median(times)),
        "ok_fraction": float(np.mean(np.asarray(carry.status) == 0)),
        "devices": len(jax.devices()),
        "peak_rss_MB": peak_rss_mb(),
        "jax": jax.__version__,
    }
    res.update(tracking(t, pos))
    return res


if __name__ == "__main__":
    print(json.dumps(run(json.loads(sys.argv[1]))))
