"""Where a campaign's time goes (run by hand): plan, compile, fly, assess, store, report stages.

    python benchmarks/profile_campaign.py [--campaign thesis] [--cache DIR] [--out DIR]

Flies the campaign in this process as ``quadctl campaign`` does (same XLA setting, same
persistent compilation cache: ``--cache`` or ``$QUADCTL_CACHE_DIR``; an empty folder gives a
cold run, a filled one a warm run) into a fresh output folder, and prints the wall and CPU
time of each stage with the number of distinct compilations (JAX's own compile events:
tracing, lowering, XLA compilation, persistent-cache hits). The stages are timed by
wrapping the pipeline's functions, so the figures add up to the command's time.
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
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="quadctl-profile-")
    os.environ["QUADCTL_CACHE_DIR"] = a.cache or os.environ.get(
        "QUADCTL_CACHE_DIR", os.path.join(tmp, "cache")
    )
    out = Path(a.out or os.path.join(tmp, "out"))
    t_start, c_start = time.perf_counter(), time.process_time()
    from quadctl.core.xla_flags import apply_on_import

    apply_on_import()
    import quadctl.campaigns.linear_reasons as lr
    import quadctl.campaigns.report as rep
    import quadctl.campaigns.run as run
    import quadctl.campaigns.runpages as rp
    import quadctl.sim.api as api
    from quadctl.campaigns import build_report, load_campaign, run_campaign
    from quadctl.core.compilation_cache import enable_compilation_cache

    enable_compilation_cache()
    _listen()
    _patch(run, "plan_campaign", "plan")
    _patch(run, "_fly", "fly (trace + compile + run)")
    _patch(run, "judge_alone", "judge (cut, assess status)")
    _patch(run, "assess_run", "assess (metrics)")
    _patch(run, "store_run", "store")
    _patch(lr.LinearReasons, "_compute", "report: linearised failure reasons")
    _patch(rep, "write_run_page", "report: run pages")
    _patch(rep, "trajectory_view", "report: 3-D views")
    _patch(rep, "render_page", "report: HTML")
    for name in (
        "attitude_figures",
        "trajectory_figures",
        "setpoint_figure",
        "sweep_figure",
        "regulation_figures",
    ):
        if hasattr(rep.figs, name):
            _patch(rep.figs, name, f"report: figures ({name})")
    del api, rp
    t_import = time.perf_counter() - t_start
    spec = load_campaign(a.campaign)
    t0, c0 = time.perf_counter(), time.process_time()
    counts = run_campaign(spec, out, progress=False)
    t1, c1 = time.perf_counter(), time.process_time()
    build_report(spec, out)
    t2, c2 = time.perf_counter(), time.process_time()
    print(f"campaign {spec.name}: {len(spec.runs)} runs {dict(counts)}; out {out}")
    print(f"load average {os.getloadavg()[0]:.2f}; cache {os.environ['QUADCTL_CACHE_DIR']}")
    print(f"{'stage':44s} {'calls':>6s} {'wall s':>8s} {'cpu s':>8s}")
    print(f"{'import + start-up':44s} {1:6d} {t_import:8.2f} {'':>8s}")
    for stage in WALL:
        print(f"{stage:44s} {CALLS[stage]:6d} {WALL[stage]:8.2f} {CPU[stage]:8.2f}")
    print(f"{'runs total (run_campaign)':44s} {1:6d} {t1 - t0:8.2f} {c1 - c0:8.2f}")
    print(f"{'report total (build_report)':44s} {1:6d} {t2 - t1:8.2f} {c2 - c1:8.2f}")
    total = time.perf_counter() - t_start
    print(f"{'total':44s} {1:6d} {total:8.2f} {time.process_time() - c_start:8.2f}")
    print("\nJAX compile events (count, seconds):")
    for ev in sorted(EVENTS):
        if "compil" in ev or "cache" in ev or "trace" in ev or "lower" in ev or "mlir" in ev:
            print(f"  {ev:70s} {EVENTS[ev]:5d} {EVENT_S.get(ev, 0.0):8.2f}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
