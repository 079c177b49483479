"""Trace and compile time of the rollout's loop structure, against another tree (run by hand).

    python benchmarks/bench_loop_compile.py [--against OLD/src] [--rounds 2]

Geometric law (Table 3.8) on ``flyart``, RK4 at 1 kHz, float64, fast XLA:CPU loops, the
persistent compilation cache off (``QUADCTL_CACHE_DIR=off``), each measurement in a fresh
process: a single 20 s figure-8 logged every step and at 100 Hz (the decimated log), and a
batch of N = 1000 hovers, 1 s logged at 10 Hz, flown as ``simulate_batch`` flies it. Prints
per case the time to trace and lower (``jax.jit(f).lower``), to compile
(``.compile()``, wall and CPU time) and to run (median of 5 calls after the first, wall,
and CPU time per vehicle-step), for this tree and, with
``--against``, for another ``src`` directory (alternating, medians over the rounds).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

CASES = ("single:every-step", "single:100Hz", "batch:1000")


def _child(case: str) -> dict:
    import jax
    import jax.numpy as jnp

    import quadctl  # noqa: F401  (XLA settings before JAX starts)
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.dynamics.state import hover_state
    from quadctl.references import Figure8, Hover
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.api import (
        _as_f64,
        _flying_start,
        _shard_batch,
        batch_layout,
        compiled_rollout,
    )
    from quadctl.sim.config import SimConfig
    from quadctl.sim.loop import FlightInputs
    from quadctl.vehicle import load_vehicle

    jax.config.update("jax_enable_x64", True)
    ctrl = get_controller("geometric")
    v = load_vehicle("flyart")
    key = jax.random.PRNGKey(0)
    if case.startswith("single"):
        ref = Figure8()
        cfg = SimConfig(duration=20.0, log_dt=None if case.endswith("every-step") else 0.01)
        args = _as_f64((_flying_start(v, ref), v, ctrl.default_gains(), ref))
        args = (FlightInputs(*args, *_as_f64((no_disturbance(), SensorNoise())), key, None),)
        fn = compiled_rollout(ctrl, cfg, False)
        steps = cfg.n_steps
    else:
        n = int(case.split(":")[1])
        rng = np.random.default_rng(0)
        x0 = jax.vmap(lambda p: hover_state(v, pos_E=p))(
            jnp.asarray(rng.uniform(-1, 1, (n, 3)) + np.array([0, 0, -3.0]))
        )
        cfg = SimConfig(duration=1.0, log_dt=0.1)
        chunk, devices = batch_layout(n)
        args = _as_f64((x0, v, ctrl.default_gains(), Hover(), no_disturbance(), SensorNoise()))
        args = (_shard_batch(FlightInputs(*args, key, None), ("x0",), devices),)
        fn = compiled_rollout(ctrl, cfg, False, ("x0",), chunk, devices)
        steps = cfg.n_steps * n
    t0 = time.perf_counter()
    lowered = fn.lower(*args)
    t_trace = time.perf_counter() - t0
    t0, p0 = time.perf_counter(), time.process_time()
    compiled = lowered.compile()
    t_compile, cpu_compile = time.perf_counter() - t0, time.process_time() - p0
    jax.block_until_ready(compiled(*args))
    ts, cpu = [], []
    for _ in range(5):
        t0, p0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(compiled(*args))
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - p0)
    return {
        "trace_s": t_trace,
        "compile_s": t_compile,
        "compile_cpu_s": cpu_compile,
        "run_s": statistics.median(ts),
        "cpu_us_per_step": 1e6 * statistics.median(cpu) / steps,
    }


def main() -> None:
    """Run the cases in fresh processes and print a table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", default=None, help="another tree's src directory")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(_child(a.child)))
        return
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
    trees = {"this tree": os.path.abspath(here)}
    if a.against:
        trees["against"] = os.path.abspath(a.against)
    env0 = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    res: dict[tuple[str, str], list[dict]] = {}
    for r in range(a.rounds):
        for case in CASES:
            order = list(trees.items()) if r % 2 == 0 else list(trees.items())[::-1]
            for name, src in order:
                env = {**env0, "PYTHONPATH": src, "QUADCTL_CACHE_DIR": "off"}
                out = subprocess.run(
                    [sys.executable, __file__, "--child", case],
                    capture_output=True,
                    text=True,
                    env=env,
                    check=True,
                )
                rec = json.loads(out.stdout.strip().splitlines()[-1])
                res.setdefault((case, name), []).append(rec)
                print(name, case, rec, flush=True)
    print(f"\nload average {os.getloadavg()[0]:.1f}, {a.rounds} rounds, medians")
    print(
        "| case | tree | trace+lower [s] | compile [s] | compile, CPU [s] | run [ms] "
        "| run, CPU per vehicle-step [us] |"
    )
    print("|---|---|---|---|---|---|---|")
    for case in CASES:
        for name in trees:
            rs = res[(case, name)]
            med = {k: statistics.median(x[k] for x in rs) for k in rs[0]}
            print(
                f"| {case} | {name} | {med['trace_s']:.2f} | {med['compile_s']:.2f} | "
                f"{med['compile_cpu_s']:.2f} | {1e3 * med['run_s']:.1f} | "
                f"{med['cpu_us_per_step']:.3f} |"
            )


if __name__ == "__main__":
    main()
