"""Flight-data export benchmark (run by hand): MCAP and 3D-view writing of a 10 s flight.

    python benchmarks/bench_export.py [--repeats 7]

Flies the 0.5 rad/s figure-8 with the geometric law for 10 s, RK4 and log at 1 kHz
(10,000 samples), then times :func:`quadctl.sim.mcap_log.write_mcap` and, when present,
:func:`quadctl.sim.view3d.write_view` (medians over ``--repeats`` writes), and prints the
file sizes and the machine's load, as JSON. On a shared machine the process CPU time
(``*_cpu_s``) is the steadier figure; the wall time is what a user waits. Target: MCAP
export <= 1 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    """Run the benchmark and print its figures as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    import jax

    jax.config.update("jax_enable_x64", True)
    from quadctl.controllers import get_controller
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.mcap_log import read_mcap, write_mcap
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle("flyart")
    sc = build_scenario("figure8", vehicle, omega=0.5, duration=10.0)
    res = simulate(
        get_controller("geometric"),
        sc.reference,
        vehicle=vehicle,
        config=SimConfig(duration=10.0, dt=1e-3, log_dt=1e-3),
        meta={"scenario": sc.name},
    )
    out: dict = {
        "machine": platform.node(),
        "cpu_count": os.cpu_count(),
        "load_average_1min_before": os.getloadavg()[0],
        "samples": int(res.t.size),
    }
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        times, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            write_mcap(res, tmp / "log.mcap")
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        out["mcap_write_s_median"] = statistics.median(times)
        out["mcap_write_s_min"] = min(times)
        out["mcap_write_cpu_s_median"] = statistics.median(cpu)
        out["mcap_bytes"] = (tmp / "log.mcap").stat().st_size
        t0 = time.perf_counter()
        read_mcap(tmp / "log.mcap")
        out["mcap_read_s"] = time.perf_counter() - t0
        res.save_npz(tmp / "log.npz")
        out["npz_bytes"] = (tmp / "log.npz").stat().st_size
        try:
            from quadctl.sim.view3d import write_view
        except ImportError:
            write_view = None
        if write_view is not None:
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                write_view({"geometric": res}, tmp / "view.html", title="figure8")
                times.append(time.perf_counter() - t0)
            out["view_write_s_median"] = statistics.median(times)
            out["view_bytes"] = (tmp / "view.html").stat().st_size
    out["load_average_1min_after"] = os.getloadavg()[0]
    json.dump(out, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
