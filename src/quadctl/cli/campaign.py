"""``quadctl campaign``."""

from __future__ import annotations

import argparse
import time
from typing import Any


def add_parsers(sub: Any) -> None:
    """Register ``campaign`` on an argparse sub-parser set."""
    p = sub.add_parser("campaign", help="run a campaign (thesis, envelope or a TOML file) and write its report")
    p.add_argument("campaign", help="thesis, envelope, or a campaign TOML file")
    p.add_argument("--out", default=None, help="output folder (default out/<campaign name>)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--mcap", action="store_true",
                   help="also write each run's log as runs/<run_id>/log.mcap (Foxglove / PlotJuggler)")
    p.add_argument("--plugin", action="append", default=[], metavar="FILE", help="Python file defining a Controller to register")
    p.add_argument("--precision", default="float64", choices=("float64", "float32"),
                   help="floating-point precision of the runs (default float64; float32 is faster, see docs/benchmarks.md)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``quadctl campaign``."""
    from quadctl.campaigns import build_report, load_campaign, run_campaign
    from quadctl.controllers.plugins import load_plugin
    from quadctl.core.errors import QuadctlError

    for f in args.plugin:
        load_plugin(f)
    if args.jobs > 1 and args.plugin:
        raise QuadctlError("--plugin controllers are registered in this process only: use --jobs 1")
    if args.jobs < 1:
        raise QuadctlError(f"--jobs must be at least 1, got {args.jobs}")
    spec = load_campaign(args.campaign)
    if args.precision != spec.precision:
        import dataclasses

        spec = dataclasses.replace(spec, precision=args.precision)
    out = args.out or f"out/{spec.name}"
    print(f"campaign {spec.name}: sensor delay {spec.sensor_delay_s:g} s (the campaign's settings.sensor_delay_s)")
    t0 = time.perf_counter()
    counts = run_campaign(spec, out, jobs=args.jobs, progress=not args.no_progress)
    t1 = time.perf_counter()
    index = build_report(spec, out, mcap=args.mcap)
    t2 = time.perf_counter()
    done = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "nothing new to run"
    print(f"campaign {spec.name}: {len(spec.runs)} runs ({done}); flown in {t1 - t0:.1f} s, report in {t2 - t1:.1f} s")
    print(f"report: {index}")
    print(f"tables: {out}/comparison.md, {out}/tables/")
    return 0
