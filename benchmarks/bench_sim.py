"""Simulator benchmark (run by hand): single 20 s figure-8 and batch throughput.

    python benchmarks/bench_sim.py            # everything
    python benchmarks/bench_sim.py --quick    # N up to 1000

Reports compile time and run time separately (medians of repeated runs), and batch
throughput in vehicle-steps per second (physics steps x vehicles / wall time) with the
peak resident memory of a fresh process per batch size. Backstepping, flyart vehicle,
RK4 at 1 kHz, controller at 1 kHz, 10 ms sensor delay.

Each measurement runs in a fresh process, twice: with XLA:CPU's stock settings and with
the small-while-loop threshold raised and one host device per core
(``quadctl.runtime.xla_flags.enable_fast_cpu_loops``, what the ``quadctl`` command sets; batches are
then sharded over the devices), alternating, so the two are compared in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np


def _single(log_dt: float | None, repeats: int) -> dict:
    import jax

    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import BacksteppingGains
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.references import Figure8
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.api import _as_f64, _flying_start, compiled_rollout
    from quadctl.sim.config import SimConfig
    from quadctl.sim.loop import FlightInputs
    from quadctl.vehicle import load_vehicle

    jax.config.update("jax_enable_x64", True)
    v = load_vehicle("flyart")
    ref = Figure8()
    cfg = SimConfig(duration=20.0, log_dt=log_dt)
    args = _as_f64(
        (_flying_start(v, ref), v, BacksteppingGains(), ref, no_disturbance(), SensorNoise())
    )
    inputs = FlightInputs(*args, jax.random.PRNGKey(0))
    fn = compiled_rollout(get_controller("backstepping"), cfg, False)
    t0 = time.perf_counter()
    compiled = fn.lower(inputs).compile()
    t_compile = time.perf_counter() - t0
    jax.block_until_ready(compiled(inputs))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(inputs))
        ts.append(time.perf_counter() - t0)
    return {
        "log_dt": log_dt,
        "compile_s": t_compile,
        "run_median_s": float(np.median(ts)),
        "run_min_s": float(np.min(ts)),
    }


def _batch(n: int, duration: float, repeats: int) -> dict:
    import jax
    import jax.numpy as jnp

    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import BacksteppingGains
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.dynamics.state import hover_state
    from quadctl.references import Hover
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.api import _as_f64, _shard_batch, batch_layout, compiled_rollout
    from quadctl.sim.config import SimConfig
    from quadctl.sim.loop import FlightInputs
    from quadctl.vehicle import load_vehicle

    jax.config.update("jax_enable_x64", True)
    v = load_vehicle("flyart")
    rng = np.random.default_rng(0)
    x0 = jax.vmap(lambda p: hover_state(v, pos_E=p))(
        jnp.asarray(rng.uniform(-1, 1, (n, 3)) + np.array([0, 0, -3.0]))
    )
    cfg = SimConfig(duration=duration, log_dt=0.1)
    key = jax.random.PRNGKey(0)
    chunk, devices = batch_layout(n)  # as simulate_batch flies it
    inputs = _shard_batch(  # split over the host devices when there are several
        FlightInputs(
            *_as_f64((x0, v, BacksteppingGains(), Hover(), no_disturbance(), SensorNoise())), key
        ),
        ("x0",),
        devices,
    )
    fn = compiled_rollout(get_controller("backstepping"), cfg, False, ("x0",), chunk, devices)
    t0 = time.perf_counter()
    compiled = fn.lower(inputs).compile()
    t_compile = time.perf_counter() - t0
    jax.block_until_ready(compiled(inputs))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = compiled(inputs)
        jax.block_until_ready(out)
        ts.append(time.perf_counter() - t0)
    steps = round(duration / cfg.dt) * n
    status = np.asarray(out[0].status)
    return {
        "N": n,
        "duration_s": duration,
        "compile_s": t_compile,
        "run_median_s": float(np.median(ts)),
        "vehicle_steps_per_s": steps / float(np.median(ts)),
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "ok_fraction": float(np.mean(status == 0)),
        "devices": len(jax.local_devices()),
    }


def main() -> None:
    """Run the benchmark and print a table plus JSON."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    if a.child:
        kind, *rest = a.child.split(":")
        if kind == "single":
            log_dt = None if rest[0] == "none" else float(rest[0])
            print(json.dumps(_single(log_dt, a.repeats)))
        else:
            print(json.dumps(_batch(int(rest[0]), float(rest[1]), a.repeats)))
        return
    from quadctl.runtime.xla_flags import FAST_CPU_LOOPS

    jobs = ["single:none", "single:0.01"]
    sizes = [1, 100, 1000] if a.quick else [1, 100, 1000, 10000]
    for n in sizes:
        dur = 2.0 if n <= 1000 else 1.0
        jobs.append(f"batch:{n}:{dur}")
    results: dict[tuple[str, str], dict] = {}
    base = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    ncpu = os.cpu_count() or 1
    modes = {
        "stock": {**base},
        "fast": {
            **base,
            "XLA_FLAGS": f"{FAST_CPU_LOOPS} --xla_force_host_platform_device_count={ncpu}",
        },
    }
    for job in jobs:
        for mode, env in modes.items() if hash(job) % 2 else reversed(list(modes.items())):
            out = subprocess.run(
                [sys.executable, __file__, "--child", job, "--repeats", str(a.repeats)],
                capture_output=True,
                text=True,
                env={**env, "JAX_COMPILATION_CACHE_DIR": ""},
                check=True,
            )
            results[(job, mode)] = json.loads(out.stdout.strip().splitlines()[-1])
            print(mode, results[(job, mode)], flush=True)
    print(
        f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )
    print("| 20 s figure-8, 1 kHz RK4 | XLA | compile [s] | run, median [ms] |")
    print("|---|---|---|---|")
    for job, what in (("single:none", "log every step"), ("single:0.01", "log at 100 Hz")):
        for mode in modes:
            r = results[(job, mode)]
            print(f"| {what} | {mode} | {r['compile_s']:.2f} | {r['run_median_s'] * 1e3:.1f} |")
    print()
    print("| N | XLA | devices | vehicle-steps/s | run [s] | compile [s] | peak RSS [MB] |")
    print("|---|---|---|---|---|---|---|")
    for job in jobs[2:]:
        for mode in modes:
            r = results[(job, mode)]
            print(
                f"| {r['N']} | {mode} | {r['devices']} | {r['vehicle_steps_per_s']:.3g} | "
                f"{r['run_median_s']:.3f} | {r['compile_s']:.2f} | {r['peak_rss_MB']:.0f} |"
            )


if __name__ == "__main__":
    main()
