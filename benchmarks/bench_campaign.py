"""Campaign and compile benchmark (run by hand): ``campaign thesis`` cold and warm, first calls.

    python benchmarks/bench_campaign.py [--campaign thesis] [--jobs 1] [--rounds 1]
        [--against OLD/src] [--no-compile] [--no-campaign]

**Campaign.** Cold: an empty JAX compilation cache and an empty output folder (everything
is compiled). Warm: the same cache (now filled), a new empty output folder (every run is
flown again and the whole report drawn; nothing is reused from an earlier store, only the
compiled executables). Each is one ``quadctl campaign`` process, timed from its start to its
end (start-up, flights, report), wall time and CPU time (the process and the drawing
workers it waited for). Targets on the 2-core machine: ≤ 30 s cold, ≤ 10 s warm.

**Compile.** The first ``simulate()`` call of a 20 s figure-8 (geometric law, the README's
call) and the first ``simulate_batch()`` call of 1,000 vehicles over 1 s, each in a fresh
process, with an empty cache and then with the cache that call filled; the second call in
the same process (the flight alone) is subtracted, so the figure is the compilation (or the
tracing and cache load). Targets: ≤ 2 s cold, ≤ 0.5 s from the cache.

``--against OLD/src`` runs every measurement with that source tree too (``PYTHONPATH``), the
two alternating, and prints the ratio new/old per row: on a loaded machine the ratio and the
CPU times are the figures to compare, not the absolute wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

_FIRST_CALLS = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import quadctl
from quadctl import simulate, simulate_batch
from quadctl.references import Figure8
from quadctl.sim.config import SimConfig
t_import = time.perf_counter() - t0
out = {"import_s": t_import}
ref = Figure8(omega=1.35)
for label, call in (
    ("single", lambda: simulate("geometric", ref, config=SimConfig(duration=20.0))),
    ("batch", None),
):
    if label == "batch":
        from quadctl.dynamics.state import flying_start
        from quadctl.vehicle import load_vehicle
        import jax
        n = 1000
        veh = load_vehicle("flyart")
        with jax.enable_x64(True):
            x0 = flying_start(veh, ref)
        x0s = jax.tree_util.tree_map(lambda a: np.repeat(np.asarray(a)[None], n, 0), x0)
        call = lambda: simulate_batch(
            "geometric", ref, batched=["x0"], x0=x0s, config=SimConfig(duration=1.0)
        )
    t = time.perf_counter(); call(); first = time.perf_counter() - t
    t = time.perf_counter(); call(); second = time.perf_counter() - t
    out[label] = {"first_s": first, "second_s": second, "compile_s": first - second}
print(json.dumps(out))
"""


def _env(src: str | None, cache: str) -> dict[str, str]:
    env = {**os.environ, "QUADCTL_CACHE_DIR": cache}
    if src:
        env["PYTHONPATH"] = src
    return env


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """Run ``cmd``; return (wall s, CPU s of it and its waited-for children, stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, check=True, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout


def _campaign(campaign: str, out: str, env: dict[str, str], jobs: int) -> tuple[float, float]:
    cmd = [sys.executable, "-m", "quadctl.cli", "campaign", campaign, "--out", out]
    wall, cpu, _ = _timed(cmd + ["--jobs", str(jobs), "--no-progress"], env)
    return wall, cpu


def _first_calls(env: dict[str, str]) -> dict:
    return json.loads(_timed([sys.executable, "-c", _FIRST_CALLS], env)[2].strip().splitlines()[-1])


def _measure(a: argparse.Namespace, src: str | None, tmp: str, tag: str) -> dict[str, float]:
    rows: dict[str, float] = {}
    if not a.no_compile:
        cache = os.path.join(tmp, f"cache-compile-{tag}")
        cold, warm = _first_calls(_env(src, cache)), _first_calls(_env(src, cache))
        for label in ("single", "batch"):
            rows[f"compile {label}, cold [s]"] = cold[label]["compile_s"]
            rows[f"compile {label}, cached [s]"] = warm[label]["compile_s"]
    if not a.no_campaign:
        cache = os.path.join(tmp, f"cache-campaign-{tag}")
        env = _env(src, cache)
        wall, cpu = _campaign(a.campaign, os.path.join(tmp, f"out-cold-{tag}"), env, a.jobs)
        rows["campaign cold, wall [s]"], rows["campaign cold, CPU [s]"] = wall, cpu
        wall, cpu = _campaign(a.campaign, os.path.join(tmp, f"out-warm-{tag}"), env, a.jobs)
        rows["campaign warm, wall [s]"], rows["campaign warm, CPU [s]"] = wall, cpu
    return rows


TARGETS = {
    "compile single, cold [s]": 2.0,
    "compile single, cached [s]": 0.5,
    "compile batch, cold [s]": 2.0,
    "compile batch, cached [s]": 0.5,
    "campaign cold, wall [s]": 30.0,
    "campaign warm, wall [s]": 10.0,
}


def main() -> None:
    """Measure, then print one table: median per row, target, met, ratio against --against."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default="thesis")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--against", default=None, help="an older quadctl source tree (its src/)")
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--no-campaign", action="store_true")
    a = ap.parse_args()
    sources = {"new": os.environ.get("PYTHONPATH") or None}
    if a.against:
        sources["old"] = os.path.abspath(a.against)
    got: dict[str, dict[str, list[float]]] = {k: {} for k in sources}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.rounds):
            order = list(sources) if i % 2 == 0 else list(sources)[::-1]  # alternate
            for tag in order:
                rows = _measure(a, sources[tag], tmp, f"{tag}{i}")
                for k, v in rows.items():
                    got[tag].setdefault(k, []).append(v)
    load = os.getloadavg()
    print(
        f"campaign {a.campaign}, --jobs {a.jobs}, {a.rounds} round(s); load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {os.cpu_count()} CPUs"
    )
    head = f"{'figure':34s} {'median':>8s} {'target':>8s} {'met':>4s}"
    if "old" in got:
        head += f" {'old':>8s} {'new/old':>8s}"
    print(head)
    for k, vals in got["new"].items():
        med = statistics.median(vals)
        target = TARGETS.get(k)
        line = f"{k:34s} {med:8.2f} " + (
            f"{target:8.2f} {'yes' if med <= target else 'no':>4s}"
            if target
            else f"{'':8s} {'':>4s}"
        )
        if "old" in got:
            old = statistics.median(got["old"][k])
            line += f" {old:8.2f} {med / old:8.2f}"
        print(line)


if __name__ == "__main__":
    main()
