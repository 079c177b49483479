"""The public API as a user calls it: a 20 s figure-8 through ``simulate()`` (run by hand).

    python benchmarks/bench_api.py --rounds 5                       # this checkout
    python benchmarks/bench_api.py --rounds 5 --against OLD/src     # paired A/B with another tree

Each measurement is a fresh process that does what the README does: ``import quadctl``
(which applies the fast XLA:CPU setting, :mod:`quadctl.runtime.xla_flags`), then
``simulate("geometric", Figure8(omega=0.5), config=SimConfig(duration=20.0))`` with every
other setting at its default (flyart, 10 ms sensor delay, default logging). Timed: the
first call (compilation included, persistent cache off) and the median of 10 further
calls (the whole ``simulate()``: argument checks, the compiled rollout, the result
arrays), and the median of 10 calls of the compiled rollout alone (to the host), whose
difference to the whole call is ``simulate()``'s overhead (target <= 1 ms). Variants:
``readme`` (as above), ``f32`` (``precision="float32"``), ``fast-100hz``
(``enable_fast_cpu_loops`` called explicitly and ``log_dt=0.01``, for trees whose import
does not apply it). Rounds alternate the order of the trees; ratios are paired per round.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(variant: str) -> dict:
    """One measurement in this process."""
    if variant == "fast-100hz":
        try:
            from quadctl.runtime.xla_flags import enable_fast_cpu_loops
        except ImportError:  # older layout
            from quadctl.xla_flags import enable_fast_cpu_loops
        enable_fast_cpu_loops(host_devices=2)
    t0 = time.perf_counter()
    import numpy as np

    import quadctl  # noqa: F401
    from quadctl.references import Figure8
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig

    t_import = time.perf_counter() - t0
    kw = {"duration": 20.0}
    if variant == "f32":
        kw["precision"] = "float32"
    if variant == "fast-100hz":
        kw["log_dt"] = 0.01
    cfg = SimConfig(**kw)
    ref = Figure8(omega=np.float64(0.5))
    t0 = time.perf_counter()
    r = simulate("geometric", ref, config=cfg)
    first = time.perf_counter() - t0
    ts, cs = [], []
    for _ in range(10):
        c0, t0 = time.process_time(), time.perf_counter()
        r = simulate("geometric", ref, config=cfg)
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    err = float(np.max(np.linalg.norm(r.pos_E - r.ref_pos_E, axis=-1)))
    rollout, rollout_cpu = _rollout_alone(cfg, ref)
    return {
        "rollout_s": rollout,
        "rollout_cpu_s": rollout_cpu,
        "variant": variant,
        "import_s": t_import,
        "first_call_s": first,
        "run_s": statistics.median(ts),
        "cpu_s": statistics.median(cs),
        "status": r.status_name,
        "samples": int(r.t.size),
        "max_err_m": err,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


def _rollout_alone(cfg, ref) -> tuple[float, float]:
    """Median wall and CPU time of the compiled call alone (what ``simulate()`` runs)."""
    import jax

    from quadctl.sim import api

    ctrl, veh, g = api._prepare("geometric", "flyart", None)
    ts, cs = [], []
    if hasattr(api, "_single_run"):  # this tree: the packed single run
        dtype = api._dtype(cfg)
        with jax.enable_x64(cfg.precision == "float64"):
            x0 = None
            if cfg.precision != "float64":
                with jax.enable_x64(True):
                    x0 = jax.device_get(api._flying_start(veh, ref))
            args = api._as_float(
                (x0, veh, g, ref, api._no_disturbance_np(), api.SensorNoise()), dtype
            )
            args = args + (api._seed(0, dtype), None)
            if hasattr(api, "FlightInputs"):  # the rollout's inputs as one record
                args = (api.FlightInputs(*args),)
            call, leaves, _ = api._single_run(ctrl, cfg, False).lookup(*args)
            for _ in range(10):
                c0, t0 = time.process_time(), time.perf_counter()
                jax.device_get(call(*leaves))
                ts.append(time.perf_counter() - t0)
                cs.append(time.process_time() - c0)
        return statistics.median(ts), statistics.median(cs)
    with jax.enable_x64(True):  # an older tree: its compiled rollout
        x0 = api._flying_start(veh, ref)
        args = api._as_f64((x0, veh, g, ref, api._no_disturbance_np(), api.SensorNoise()))
    with jax.enable_x64(cfg.precision == "float64"):
        args = api._as_float(args, api._dtype(cfg)) if hasattr(api, "_as_float") else args
        fn = api.compiled_rollout(ctrl, cfg, False)
        key = jax.random.PRNGKey(0)
        for _ in range(10):
            c0, t0 = time.process_time(), time.perf_counter()
            jax.device_get(fn(*args, key, None))
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
    return statistics.median(ts), statistics.median(cs)


def main() -> None:
    """Alternate the trees over rounds and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--against", default=None, help="src folder of another quadctl tree")
    ap.add_argument("--variants", default="readme,f32,fast-100hz")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(child(a.child)))
        return
    trees = {"this": str(HERE.parent / "src")}
    if a.against:
        trees["other"] = str(Path(a.against).resolve())
    variants = a.variants.split(",")
    rows: dict[tuple[str, str], list[dict]] = {}
    for k in range(a.rounds):
        order = [(t, v) for v in variants for t in trees]
        for tree, v in order if k % 2 == 0 else reversed(order):
            if tree == "other" and v == "f32":
                continue  # an older tree may have no float32 mode
            env = {kk: vv for kk, vv in os.environ.items() if kk not in ("XLA_FLAGS", "PYTHONPATH")}
            env.update(
                PYTHONPATH=trees[tree], JAX_COMPILATION_CACHE_DIR="", QUADCTL_CACHE_DIR="off"
            )
            p = subprocess.run(
                [sys.executable, __file__, "--child", v], capture_output=True, text=True, env=env
            )
            if p.returncode:
                print(tree, v, p.stderr[-1500:])
                continue
            r = json.loads(p.stdout.strip().splitlines()[-1])
            rows.setdefault((tree, v), []).append(r)
            print(
                f"[{k + 1}/{a.rounds}] {tree} {v}: run {r['run_s'] * 1e3:.2f} ms, first "
                f"{r['first_call_s']:.2f} s, "
                f"{r['samples']} samples, {r['status']}",
                flush=True,
            )
    print(
        f"\n{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{time.strftime('%Y-%m-%d %H:%M')}, {a.rounds} rounds, load average "
        f"{os.getloadavg()[0]:.1f}"
    )
    print(
        "| tree | variant | simulate() after compilation, median [ms] | CPU time [ms] | "
        "target <= 10 ms | the compiled rollout alone [ms] | simulate()'s overhead [ms] | "
        "target <= 1 ms | overhead, CPU [ms] | first call [s] | samples |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (tree, v), rs in rows.items():
        run = statistics.median(r["run_s"] for r in rs) * 1e3
        cpu = statistics.median(r.get("cpu_s", float("nan")) for r in rs) * 1e3
        alone = statistics.median(r.get("rollout_s", float("nan")) for r in rs) * 1e3
        over = statistics.median(r["run_s"] - r.get("rollout_s", float("nan")) for r in rs) * 1e3
        nan = float("nan")
        over_cpu = statistics.median(r["cpu_s"] - r.get("rollout_cpu_s", nan) for r in rs) * 1e3
        print(
            f"| {tree} | {v} | {run:.2f} | {cpu:.2f} | {'met' if run <= 10.0 else 'missed'} | "
            f"{alone:.2f} | {over:.2f} | {'met' if over <= 1.0 else 'missed'} | {over_cpu:.2f} | "
            f"{statistics.median(r['first_call_s'] for r in rs):.2f} | {rs[0]['samples']} |"
        )
    if "other" in trees:
        for v in variants:
            pairs = [
                o["run_s"] / t["run_s"]
                for t, o in zip(rows.get(("this", v), []), rows.get(("other", v), []))
            ]
            if pairs:
                print(
                    f"speed-up this/other, {v}: median {statistics.median(pairs):.2f}x over "
                    f"{len(pairs)} paired rounds"
                )


if __name__ == "__main__":
    main()
