"""``quadctl montecarlo``: the Monte Carlo stage of a campaign on its own.

``SPEC`` is a campaign with a ``[montecarlo]`` section (shipped: ``robustness``, or a
campaign TOML file); the flights go into the campaign store in ``--out`` (default
``out/<campaign name>``, the folder ``quadctl campaign`` uses), so either command resumes
what the other flew.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from quadctl.cli.options import add_max_work, integer, text


def add_parsers(sub: Any) -> None:
    """Register ``montecarlo`` on an argparse sub-parser set."""
    from quadctl.campaigns.robustness_spec import MAX_BATCH, MAX_FLIGHTS

    p = sub.add_parser(
        "montecarlo",
        help="fly N perturbed flights per controller (wind, turbulence, noise, parameter draws) "
        "and report success rates",
        description="Fly the [montecarlo] section of a campaign (every draw not yet stored "
        "intact with the same inputs in --out), then write robustness.html and robustness.md.",
    )
    p.add_argument(
        "spec", type=text(), help="robustness, or a campaign TOML file with a [montecarlo] section"
    )
    p.add_argument(
        "--out", default=None, type=text(), help="output folder (default out/<campaign name>)"
    )
    p.add_argument(
        "--flights",
        type=integer(1, MAX_FLIGHTS),
        default=None,
        help="override the spec's number of flights per controller",
    )
    p.add_argument(
        "--batch", type=integer(1, MAX_BATCH), default=None, help="override the spec's batch size"
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="LABEL",
        type=text(64),
        help="fly only these labels",
    )
    p.add_argument(
        "--replay",
        default=None,
        metavar="LABEL:INDEX",
        type=text(200),
        help="fly one stored draw again (in a batch of its stored layout: bit for bit) and compare",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="where batches fly (default local)",
    )
    p.add_argument(
        "--address",
        default=None,
        type=text(),
        help="Ray cluster address (with --backend ray; default: a local cluster)",
    )
    p.add_argument(
        "--workers", type=integer(1, 1024), default=2, help="Ray actors (with --backend ray)"
    )
    add_max_work(p)
    p.set_defaults(func=run)


def _select(spec: Any, labels: list[str]) -> Any:
    """Return ``spec`` with its Monte Carlo flying only ``labels`` (all when empty)."""
    import dataclasses

    from quadctl.campaigns.montecarlo import MonteCarloError

    mc = spec.montecarlo
    if not labels:
        return spec
    bad = sorted(set(labels) - set(mc.controllers))
    if bad:
        raise MonteCarloError(
            f"unknown controller label(s) {bad}; the Monte Carlo has {sorted(mc.controllers)}"
        )
    picked = tuple(c for c in mc.controllers if c in labels)
    return dataclasses.replace(spec, montecarlo=dataclasses.replace(mc, controllers=picked))


def _replay(spec: Any, out: Any, request: str) -> int:
    """Fly one stored draw again and compare it with the stored flight."""
    import re

    from quadctl.campaigns.montecarlo import MonteCarloError, replay_draw, stored_flights
    from quadctl.core.schema import SLUG_PATTERN, quote
    from quadctl.runtime.outdir import atomic_write, inside, locked

    label, _, idx = request.partition(":")
    if not idx.isdigit() or not re.match(SLUG_PATTERN, label):
        raise MonteCarloError(f"--replay takes LABEL:INDEX, got {quote(request)}")
    if label not in spec.montecarlo.controllers:
        raise MonteCarloError(
            f"--replay: no controller labelled {label!r} in the Monte Carlo; have "
            f"{list(spec.montecarlo.controllers)}"
        )
    index = int(idx)
    stored = next((f for f in stored_flights(out, spec, label)[0] if f["index"] == index), None)
    r, m = replay_draw(spec, label, index, stored)
    with locked(out):
        d = inside(out, "replays", f"{label}-{index}")
        d.mkdir(parents=True, exist_ok=True)
        r.save_npz(d / "result.npz")
        text_ = json.dumps(m, indent=1, sort_keys=True)
        atomic_write(d / "metrics.json", lambda fh: fh.write(text_.encode()))
    print(
        f"draw {label}:{index}: status {m['status']}, RMS error {m['rms_error']:.4f} m, "
        f"peak {m['max_error']:.4f} m, success {m['success']}; parameters {m['params']}"
    )
    if stored is None:
        print(f"no stored flight of {label}:{index} in {out}: flown alone")
    else:
        keys = ("status", "rms_error", "max_error", "saturation_time", "success", "params")
        same = all(stored.get(k) == m.get(k) for k in keys)
        print(
            "replayed in a batch of its stored size and slot; stored flight: "
            + ("identical metrics, bit for bit" if same else f"DIFFERENT metrics {stored}")
        )
    print(f"result: {d / 'result.npz'}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Handle ``quadctl montecarlo``."""
    from quadctl.campaigns.montecarlo import montecarlo_of, summarise
    from quadctl.campaigns.montecarlo_report import write_report
    from quadctl.campaigns.robustness import run_robustness, with_flights
    from quadctl.campaigns.spec import load_campaign
    from quadctl.runtime.outdir import locked, prepare_out_dir

    spec = load_campaign(args.spec)
    montecarlo_of(spec)  # a campaign without [montecarlo]: one line
    spec = _select(with_flights(spec, args.flights, args.batch), args.controller)
    out = prepare_out_dir(args.out or f"out/{spec.name}")  # the name is a safe slug
    if args.replay:
        return _replay(spec, out, args.replay)

    runner, parallel = None, 1
    if args.backend == "ray":
        from quadctl.campaigns.montecarlo_ray import ray_runner

        runner, parallel = ray_runner(address=args.address, workers=args.workers), args.workers
    t0 = time.perf_counter()
    with locked(out):
        done = run_robustness(
            spec,
            out,
            progress=print,
            max_work=args.max_work,
            faults=False,
            runner=runner,
            parallel_batches=parallel,
        )
        flights = done["montecarlo"]
        t1 = time.perf_counter()
        page = write_report(spec, flights, out, args.spec)
    for label, fl in flights.items():
        s = summarise(spec.montecarlo, fl)
        print(
            f"{label}: {s['k']}/{s['n']} succeed, rate {s['rate']:.3f}, Wilson 95 % "
            f"[{s['wilson'][0]:.3f}, "
            f"{s['wilson'][1]:.3f}], Clopper-Pearson 95 % [{s['clopper_pearson'][0]:.3f}, "
            f"{s['clopper_pearson'][1]:.3f}], wind tolerated {s['wind_tolerated']:.0f} m/s"
        )
    print(f"flown in {t1 - t0:.1f} s; report: {page}")
    return 0
