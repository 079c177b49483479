"""Where a campaign's time goes (run by hand): plan, compile, fly, assess, store, report stages.

    python benchmarks/profile_campaign.py [--campaign thesis] [--cache DIR] [--out DIR]
        [--draw-workers N]

Runs ``quadctl campaign`` in this process (same XLA setting, same persistent compilation
cache: ``--cache`` or ``$QUADCTL_CACHE_DIR``; an empty folder gives a cold run, a filled one
a warm run) into a fresh output folder, and prints the wall and CPU time of each stage with
the number of distinct compilations (JAX's own compile events: tracing, lowering, XLA
compilation, persistent-cache hits). The stages are timed by wrapping the pipeline's
functions. The figures and run pages are drawn by worker processes
(:mod:`quadctl.campaigns.drawing`), whose time shows only as the report's wait; with
``--draw-workers 0`` they are drawn in this process and timed stage by stage.
"""

from __future__ import annotations

import argparse
import collections
import functools
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

WALL: collections.Counter[str] = collections.Counter()
CPU: collections.Counter[str] = collections.Counter()
CALLS: collections.Counter[str] = collections.Counter()
EVENTS: collections.Counter[str] = collections.Counter()
EVENT_S: collections.Counter[str] = collections.Counter()


def _timed(stage: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            WALL[stage] += time.perf_counter() - t0
            CPU[stage] += time.process_time() - c0
            CALLS[stage] += 1

    return wrapper


def _patch(module: Any, name: str, stage: str) -> None:
    setattr(module, name, _timed(stage, getattr(module, name)))


def _listen() -> None:
    import jax.monitoring as mon

    def on_event(event: str, **_: Any) -> None:
        EVENTS[event] += 1

    def on_duration(event: str, duration: float, **_: Any) -> None:
        EVENTS[event] += 1
        EVENT_S[event] += duration

    mon.register_event_listener(on_event)
    mon.register_event_duration_secs_listener(on_duration)


def main() -> None:
    """Fly and report one campaign with per-stage timers."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default="thesis")
    ap.add_argument("--cache", default=None, help="compilation cache folder (default: a new one)")
    ap.add_argument("--out", default=None, help="output folder (default: a new temporary one)")
    ap.add_argument("--draw-workers", default=None, help="drawing workers (default: as the CLI)")
    a = ap.parse_args()
    tmp = None
    if not ((a.cache or os.environ.get("QUADCTL_CACHE_DIR")) and a.out):
        tmp = tempfile.mkdtemp(prefix="quadctl-profile-")  # kept: the output is printed
    os.environ["QUADCTL_CACHE_DIR"] = (
        a.cache or os.environ.get("QUADCTL_CACHE_DIR") or os.path.join(str(tmp), "cache")
    )
    if a.draw_workers is not None:
        os.environ["QUADCTL_DRAW_WORKERS"] = str(a.draw_workers)
    out = Path(a.out or os.path.join(str(tmp), "out"))
    t_start, c_start = time.perf_counter(), time.process_time()
    from quadctl.runtime.xla_flags import apply_on_import

    apply_on_import()
    import quadctl.campaigns.linear_reasons as lr
    import quadctl.campaigns.report as rep
    import quadctl.campaigns.run as run
    import quadctl.campaigns.runpages as rp
    from quadctl.campaigns import load_campaign
    from quadctl.cli.main import main as cli

    _listen()
    _patch(run, "plan_campaign", "plan")
    _patch(run, "_fly", "fly (trace + compile + run)")
    _patch(run, "judge_alone", "judge (cut, assess status)")
    _patch(run, "assess_run", "assess (metrics)")
    _patch(run, "store_run", "store")
    _patch(run, "run_campaign", "runs total (run_campaign)")
    _patch(rep, "build_report", "report total (build_report, drawing waited for)")
    _patch(lr.LinearReasons, "_compute", "report: linearised failure reasons")
    _patch(rp, "write_run_files", "drawing: run files (csv, png, 3-D view)")
    _patch(rp, "write_run_page", "drawing: run pages (incl. their files)")
    rep.write_run_page = rp.write_run_page  # one object, so that it pickles to the workers
    _patch(rep, "draw_scenario", "drawing: scenario figures")
    _patch(rep, "trajectory_view", "report: 3-D views")
    _patch(rep, "render_page", "report: HTML")
    import quadctl.campaigns as camp

    camp.build_report = rep.build_report
    camp.run_campaign = run.run_campaign
    t_import = time.perf_counter() - t_start
    spec = load_campaign(a.campaign)
    cli(["campaign", a.campaign, "--out", str(out), "--no-progress"])
    counts = {}
    for m in (out / "runs").glob("*/metrics.json"):
        st = __import__("json").loads(m.read_text())["status"]
        counts[st] = counts.get(st, 0) + 1
    print(f"campaign {spec.name}: {len(spec.runs)} runs {dict(counts)}; out {out}")
    workers = os.environ.get("QUADCTL_DRAW_WORKERS", "default")
    print(f"load average {os.getloadavg()[0]:.2f}; cache {os.environ['QUADCTL_CACHE_DIR']}; "
          f"drawing workers {workers}")  # fmt: skip
    print(f"{'stage':44s} {'calls':>6s} {'wall s':>8s} {'cpu s':>8s}")
    print(f"{'import + start-up':44s} {1:6d} {t_import:8.2f} {'':>8s}")
    for stage in WALL:
        print(f"{stage:44s} {CALLS[stage]:6d} {WALL[stage]:8.2f} {CPU[stage]:8.2f}")
    total = time.perf_counter() - t_start
    print(f"{'total':44s} {1:6d} {total:8.2f} {time.process_time() - c_start:8.2f}")
    print("\nJAX compile events (count, seconds):")
    for ev in sorted(EVENTS):
        if "compil" in ev or "cache" in ev or "trace" in ev or "lower" in ev or "mlir" in ev:
            print(f"  {ev:70s} {EVENTS[ev]:5d} {EVENT_S.get(ev, 0.0):8.2f}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
