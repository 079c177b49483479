"""Peak memory of a batch against N and duration (run by hand), a fresh process per case.

    python benchmarks/bench_batch_memory.py [--sizes 1000,10000,100000] [--durations 0.1,0.4]

``simulate_batch`` of the geometric law (Table 3.8) on ``flyart``, hover from random
starts, float32, logged at 10 Hz, as a user calls it (the batch split over the host
devices, chunks of ``DEFAULT_CHUNK``). Prints the peak resident memory of each process
(``resource.getrusage``), the size of the requested log and of the inputs, and what is
left per vehicle: memory that grows with the duration beyond the log would be an
O(N x steps) intermediate.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys


def _child(n: int, duration: float) -> dict:
    import quadctl  # noqa: F401  (XLA settings before JAX starts)

    base_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    import jax
    import numpy as np

    from quadctl.dynamics.state import hover_state
    from quadctl.references import Hover
    from quadctl.sim.api import simulate_batch
    from quadctl.sim.config import SimConfig
    from quadctl.vehicle import load_vehicle

    v = load_vehicle("flyart")
    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        x0 = jax.tree_util.tree_map(
            np.asarray,
            jax.vmap(lambda p: hover_state(v, pos_E=p))(
                rng.uniform(-1, 1, (n, 3)) + np.array([0, 0, -3.0])
            ),
        )
    cfg = SimConfig(duration=duration, log_dt=0.1, precision="float32")
    r = simulate_batch("geometric", Hover(), x0=x0, batched=["x0"], config=cfg, criteria=False)
    log_mb = (
        sum(
            np.asarray(getattr(r, f)).nbytes
            for f in r.__dataclass_fields__
            if isinstance(getattr(r, f), np.ndarray)
        )
        / 2**20
    )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "N": n,
        "duration_s": duration,
        "peak_rss_MB": peak,
        "import_rss_MB": base_mb,
        "result_MB": log_mb,
        "ok": float(np.mean(np.asarray(r.status) == 0)),
    }


def main() -> None:
    """Run each case in a fresh process and print a table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--durations", default="0.1,0.4")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        n, d = a.child.split(":")
        print(json.dumps(_child(int(n), float(d))))
        return
    rows = []
    for n in (int(s) for s in a.sizes.split(",")):
        for d in (float(s) for s in a.durations.split(",")):
            out = subprocess.run(
                [sys.executable, __file__, "--child", f"{n}:{d}"],
                capture_output=True,
                text=True,
                check=True,
            )
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(rows[-1], flush=True)
    print(f"\nload average {os.getloadavg()[0]:.1f}")
    print("| N | duration [s] | peak RSS [MB] | result (log + final state) [MB] | ok |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['N']} | {r['duration_s']} | {r['peak_rss_MB']:.0f} | {r['result_MB']:.1f} | "
            f"{r['ok']:.2f} |"
        )


if __name__ == "__main__":
    main()
