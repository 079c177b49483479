"""Benchmark of the sampled-loop analysis and tuning (run by hand; prints medians).

    .venv/bin/python benchmarks/bench_linearise.py [--repeat N]

Targets (on a 2-core machine): linearisation plus margins of one
controller at most 1 s after compilation; an H-infinity tune of a 2-parameter loop at
most 2 s. Measured here: per controller, the first call (compilation of the Jacobian),
then the median of N calls of ``linearise`` + ``analyse_axes`` for the attitude and the
position loop (7 axes); and the sampled-loop tune of the backstepping roll axis (a1, a2)
and of the geometric yaw axis (kR3, kw3) with the thesis weights.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

from quadctl.controllers import get_controller
from quadctl.sim.config import SimConfig
from quadctl.tuning.linearise import linearise
from quadctl.tuning.sampled import analyse_axes, loop_config
from quadctl.tuning.sampled_tune import tune_sampled_axis
from quadctl.tuning.weights import thesis_weights
from quadctl.vehicle import load_vehicle

CONTROLLERS = (
    "backstepping",
    "integral-backstepping",
    "coupled-integral-backstepping",
    "geometric",
    "pid",
)


def _analysis(name: str, vehicle: object) -> float:
    t0 = time.perf_counter()
    for loop in ("attitude", "position"):
        analyse_axes(linearise(name, vehicle, config=loop_config(SimConfig(), loop)), loop)
    return time.perf_counter() - t0


def main() -> None:
    """Print the timings."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    veh = load_vehicle("flyart")
    for name in CONTROLLERS:
        first = _analysis(name, veh)
        times = [_analysis(name, veh) for _ in range(args.repeat)]
        print(
            f"{name:32s} first (compile) {first:7.2f} s   linearise+margins, 2 loops: median "
            f"{statistics.median(times):.3f} s"
        )
    for name, axis, params in (
        ("backstepping", "roll", ("a1", "a2")),
        ("geometric", "yaw", ("kR3", "kw3")),
    ):
        c = get_controller(name)
        ws = thesis_weights("backstepping", "attitude")
        times, r = [], None
        for _ in range(max(1, args.repeat // 2)):
            t0 = time.perf_counter()
            r = tune_sampled_axis(c, veh, c.default_gains(), axis, params, ws)
            times.append(time.perf_counter() - t0)
        tuned = ", ".join(f"{k} {v:.4g}" for k, v in r.params.items())
        print(f"sampled tune {name} {axis} ({tuned}): gamma {r.gamma:.3f}, {r.n_evals} evals, "
              f"median {statistics.median(times):.2f} s; PM {r.before.margins.phase_margin:.1f} -> "
              f"{r.after.margins.phase_margin:.1f} deg")  # fmt: skip


if __name__ == "__main__":
    main()
