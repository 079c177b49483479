"""XLA:CPU compile options: compile time, run time and accuracy of the README rollout (by hand).

    python benchmarks/bench_xla_options.py [--rounds 2] [--duration 20]

In one process per round (the persistent cache off; JAX keeps compiled executables in
memory, so a round never compiles the same module twice), the single-run call of the
README's 20 s figure-8 (geometric law, default settings) is lowered once and compiled with
each set of options (``Lowered.compile(compiler_options=...)``), their order alternating
over ``--rounds``; each executable is run 7 times (median). Printed per option set:
compile wall and CPU time, run time, their ratios to the default, and the largest position
difference from the default executable's run [m] (a kept option must stay within 1e-9 m
and cost at most a few % of run time).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import time
from typing import Any

os.environ["QUADCTL_CACHE_DIR"] = "off"

OPTIONS = {
    "default": {},
    "opt level 1": {"xla_backend_optimization_level": 1},
    "opt level 0": {"xla_backend_optimization_level": 0},
    "no expensive LLVM passes": {"xla_llvm_disable_expensive_passes": True},
    "codegen split 1": {"xla_cpu_parallel_codegen_split_count": 1},
    "codegen split 8": {"xla_cpu_parallel_codegen_split_count": 8},
}


def _round(names: list[str], duration: float) -> dict[str, dict[str, Any]]:
    """One round in this process: compile with each option set in ``names``, run."""
    import jax
    import numpy as np

    import quadctl  # noqa: F401  (the fast loop setting, before JAX starts)
    from quadctl.references import Figure8
    from quadctl.sim import api
    from quadctl.sim.config import SimConfig

    cfg = SimConfig(duration=duration)
    ref = Figure8(omega=np.float64(0.5))
    ctrl, veh, g = api._prepare("geometric", "flyart", None)
    with jax.enable_x64(True):
        args = api._as_float(
            (None, veh, g, ref, api._no_disturbance_np(), api.SensorNoise()), np.float64
        )
        args = (api.FlightInputs(*args, api._seed(0, np.float64), None),)
        rollout = api.compiled_rollout(ctrl, cfg, False)

        def run(inputs):
            x0 = api.flying_start(inputs.vehicle, inputs.reference)
            key = jax.random.PRNGKey(inputs.key)
            inputs = dataclasses.replace(inputs, x0=x0, key=key)
            return api._log_columns(*rollout(inputs), cfg)

        lowered = jax.jit(run).lower(*args)
        out: dict[str, dict[str, Any]] = {}
        for name in names:
            c0, t0 = time.process_time(), time.perf_counter()
            exe = lowered.compile(compiler_options=OPTIONS[name] or None)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            ts = []
            for _ in range(7):
                t0 = time.perf_counter()
                cols, _ = jax.device_get(exe(*args))
                ts.append(time.perf_counter() - t0)
            pos = np.asarray(cols)[1:4].tolist()
            out[name] = {"wall": wall, "cpu": cpu, "run": statistics.median(ts), "pos": pos}
    return out


def main() -> None:
    """Compile with each option set, run, compare, print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--only", default=None, help="comma-separated option set names")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    names = a.only.split(",") if a.only else list(OPTIONS)
    if a.child:
        print(json.dumps(_round(names, a.duration)))
        return
    import numpy as np

    got: dict[str, dict[str, list]] = {n: {} for n in names}
    for r in range(a.rounds):
        order = names if r % 2 == 0 else names[::-1]
        cmd = [sys.executable, __file__, "--child", "--duration", str(a.duration)]
        p = subprocess.run(cmd + ["--only", ",".join(order)], capture_output=True, text=True)
        if p.returncode:
            raise SystemExit(p.stderr[-3000:])
        for name, row in json.loads(p.stdout.strip().splitlines()[-1]).items():
            for k, v in row.items():
                got[name].setdefault(k, []).append(np.asarray(v) if k == "pos" else v)
    reference_pos = got["default"]["pos"][0] if "default" in got else None
    load = os.getloadavg()
    print(
        f"{a.duration:g} s figure-8 (geometric), {a.rounds} round(s), {os.cpu_count()} CPUs, "
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {time.strftime('%Y-%m-%d %H:%M')}"
    )
    print(
        "| options | compile wall [s] | compile CPU [s] | CPU / default | run [ms] | "
        "run / default | max position difference [m] |"
    )
    print("|---|---|---|---|---|---|---|")
    base = got.get("default")
    for name in names:
        row = got[name]
        cpu = statistics.median(row["cpu"])
        run_ms = statistics.median(row["run"]) * 1e3
        diff = (
            max(float(np.max(np.abs(p - reference_pos))) for p in row["pos"])
            if reference_pos is not None
            else float("nan")
        )
        ratio_c = cpu / statistics.median(base["cpu"]) if base else float("nan")
        ratio_r = run_ms / (statistics.median(base["run"]) * 1e3) if base else float("nan")
        print(
            f"| {name} {OPTIONS[name] or ''} | {statistics.median(row['wall']):.2f} | {cpu:.2f} | "
            f"{ratio_c:.2f} | {run_ms:.2f} | {ratio_r:.2f} | {diff:.2g} |"
        )


if __name__ == "__main__":
    main()
