"""``quadctl campaign``."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from quadctl.cli.options import add_max_work, add_plugin, add_precision, integer, text


def add_parsers(sub: Any) -> None:
    """Register ``campaign`` on an argparse sub-parser set."""
    p = sub.add_parser(
        "campaign",
        help="run a campaign (thesis, envelope or a TOML file) and write its report",
        description="Run every run of a campaign not yet stored intact with the same inputs in "
        "--out, then write the report. Exit status 3 when some runs errored.",
    )
    p.add_argument("campaign", type=text(), help="thesis, envelope, or a campaign TOML file")
    p.add_argument(
        "--out", default=None, type=text(), help="output folder (default out/<campaign name>)"
    )
    p.add_argument("--jobs", type=integer(1, 64), default=1, help="worker processes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--mcap",
        action="store_true",
        help="also write each run's log as runs/<run_id>/log.mcap (Foxglove / PlotJuggler)",
    )
    add_plugin(p, "Python file defining a Controller to register")
    add_max_work(p)
    add_precision(p, "the runs")
    p.add_argument(
        "--mc-flights",
        type=integer(1, 1_000_000),
        default=None,
        help="at most this many Monte Carlo flights per controller (campaigns with a "
        "[montecarlo] section)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``quadctl campaign``."""
    from quadctl.campaigns import build_report, load_campaign, run_campaign
    from quadctl.campaigns.drawing import DrawingPool, default_workers
    from quadctl.campaigns.runpages import write_run_files
    from quadctl.campaigns.store import load_run_metrics
    from quadctl.controllers.plugins import load_plugins
    from quadctl.core.errors import QuadctlError
    from quadctl.runtime.outdir import locked, prepare_out_dir

    load_plugins(args.plugin)
    if args.jobs > 1 and args.plugin:
        raise QuadctlError("--plugin controllers are registered in this process only: use --jobs 1")
    from quadctl.campaigns.robustness import check_work, run_robustness, with_flights

    spec = with_flights(load_campaign(args.campaign), args.mc_flights)
    if args.precision != spec.precision:
        import dataclasses

        spec = dataclasses.replace(spec, precision=args.precision)
    out = prepare_out_dir(args.out or f"out/{spec.name}")  # the name is a safe slug (CampaignFile)
    print(
        f"campaign {spec.name}: sensor delay {spec.sensor_delay_s:g} s (the campaign's "
        f"settings.sensor_delay_s)"
    )
    check_work(spec, args.max_work)  # before any run flies
    t0 = time.perf_counter()
    with locked(out), DrawingPool(default_workers(len(spec.runs))) as pool:

        def draw_files(run: Any, m: dict[str, Any]) -> None:  # drawn while the next batch flies
            if m.get("status") != "error":
                pool.submit(
                    write_run_files, out, spec.vehicle, run.run_id, run.controller, args.mcap
                )

        counts = run_campaign(
            spec,
            out,
            jobs=args.jobs,
            progress=not args.no_progress,
            max_work=args.max_work,
            on_stored=draw_files,
        )
        run_robustness(  # the [montecarlo] and [faults] stages, if the campaign has them
            spec, out, progress=None if args.no_progress else print, max_work=args.max_work
        )
        t1 = time.perf_counter()
        from quadctl.campaigns.progress import Progress

        drawing = None if args.no_progress else Progress()
        try:
            index = build_report(spec, out, mcap=args.mcap, pool=pool, progress=drawing)
        finally:
            if drawing is not None:
                drawing.close()
    t2 = time.perf_counter()
    done = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "nothing new to run"
    print(
        f"campaign {spec.name}: {len(spec.runs)} runs ({done}); flown in {t1 - t0:.1f} s, report "
        f"in {t2 - t1:.1f} s"
    )
    print(f"report: {index}")
    print(f"tables: {out}/comparison.md, {out}/tables/")
    errored = sum(m.get("status") == "error" for m in load_run_metrics(out, spec))
    if errored:
        print(
            f"quadctl campaign: {errored} of {len(spec.runs)} runs errored (their messages are in "
            f"the report)",
            file=sys.stderr,
        )
        return 3
    return 0
