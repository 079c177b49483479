"""``quadctl tune`` and ``quadctl analyze``: registered on the main CLI's sub-parsers.

Option values are validated here (not by argparse ``choices``) so that every bad input
raises :class:`~quadctl.tuning.errors.TuningError` with a one-line message, which the main
CLI prints and turns into exit status 2.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from quadctl.cli.options import integer, text
from quadctl.core.errors import QuadctlError
from quadctl.tuning.errors import TuningError

_TUNE_CONTROLLERS = ("backstepping", "integral-backstepping")
_ANALYZE_CONTROLLERS = (
    "backstepping",
    "integral-backstepping",
    "coupled-integral-backstepping",
    "geometric",
)
_LOOPS = {"attitude": ("roll", "pitch", "yaw"), "position": ("x", "y", "z")}


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tune`` and ``analyze`` on an argparse sub-parsers object."""
    p = subparsers.add_parser(
        "tune",
        help="structured H-infinity tuning of the backstepping laws (thesis 3.3)",
        description=(
            "Tune the Lyapunov parameters of backstepping / integral backstepping per axis by "
            "structured mixed-sensitivity H-infinity (||W_S S||, ||W_T T||, ||W_K KS|| <= gamma) "
            "on the linear loop with motor lag and exact sensor delay. Prints the tables, writes "
            "one PNG per axis, a gains file (gains.toml) and report.txt into --out."
        ),
    )
    p.add_argument("--controller", required=True, choices=_TUNE_CONTROLLERS, help="law to tune")
    p.add_argument("--loop", default="attitude", choices=tuple(_LOOPS), help="which loop")
    p.add_argument("--axis", default=None, choices=_LOOPS["attitude"] + _LOOPS["position"],
                   help="one axis of the loop (default: all)")
    p.add_argument(
        "--weights", default=None, metavar="FILE", type=text(), help="TOML weights file (docs/tuning.md)"
    )
    p.add_argument("--delay", default="0.02", metavar="S", type=text(64),
                   help="sensor delay [s]: the value the thesis tuned for, a margin over the 0.01 s that "
                   "`simulate` and the campaigns fly with")
    p.add_argument("--out", default="quadctl-tune", metavar="DIR", type=text(), help="output directory")
    p.add_argument(
        "--inner", default="unit", choices=("unit", "cascade"),
        help="x/y tuning model: unit (thesis: inner loop = 1) | cascade (real attitude loop)",
    )  # fmt: skip
    p.add_argument(
        "--gains", default=None, metavar="FILE", type=text(),
        help="gains file: reference values and the inner loop's gains (default: thesis preset)",
    )  # fmt: skip
    p.add_argument("--seed", default=0, type=integer(0, 2**32 - 1), help="seed of the multi-start sample")
    p.set_defaults(func=tune_command)

    a = subparsers.add_parser(
        "analyze",
        help="linear-loop metrics (margins, crossover, bandwidth, rise time) of a gain set",
        description=(
            "Print the hover linearisation of each axis of a controller's gain set (the thesis "
            "preset or --gains FILE) and its margins, crossover, bandwidth and step metrics, "
            "with the exact sensor delay; x/y are analysed as the real cascade and with the "
            "thesis's unit-gain inner loop."
        ),
    )
    a.add_argument("--controller", required=True, choices=_ANALYZE_CONTROLLERS, help="law to analyse")
    a.add_argument("--gains", default=None, metavar="FILE", type=text(), help="gains file (default: preset)")
    a.add_argument("--delay", default="0.02", metavar="S", type=text(64),
                   help="sensor delay [s]: the value the thesis tuned for, a margin over the 0.01 s that "
                   "`simulate` and the campaigns fly with")
    a.add_argument("--axis", default=None, choices=_LOOPS["attitude"] + _LOOPS["position"],
                   help="one axis (default: all six)")
    a.add_argument("--vehicle", default="flyart", type=text(), help="vehicle preset or file (geometric only)")
    a.set_defaults(func=analyze_command)


def _delay(text: str) -> float:
    from quadctl.tuning.design import check_delay

    try:
        v = float(text)
    except (TypeError, ValueError):
        raise TuningError(f"--delay must be a number of seconds, got '{text}'") from None
    if not math.isfinite(v):
        raise TuningError(f"--delay must be finite, got '{text}'")
    return check_delay(v)


def _gains(controller: str, path: str | None) -> tuple[dict[str, float], str]:
    from quadctl.controllers.gains import GAIN_SOURCES, gains_to_dict, load_gains
    from quadctl.tuning.design import preset_gains

    if path is None:
        return preset_gains(controller), f"thesis preset: {GAIN_SOURCES[controller]}"
    try:
        return gains_to_dict(load_gains(controller, path)), str(path)
    except TuningError:
        raise
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None


def tune_command(args: argparse.Namespace) -> int:
    """Run ``quadctl tune``; return the exit status (0)."""
    from quadctl.controllers.gains import write_gains
    from quadctl.tuning.design import tune_loop
    from quadctl.tuning.plots import plot_sigma
    from quadctl.tuning.report import format_tuning
    from quadctl.tuning.weights import load_weights_file, thesis_weights

    if args.controller not in _TUNE_CONTROLLERS:
        raise TuningError(
            f"--controller '{args.controller}' cannot be tuned; "
            f"use one of {list(_TUNE_CONTROLLERS)}"
        )
    if args.loop not in _LOOPS:
        raise TuningError(f"--loop must be 'attitude' or 'position', got '{args.loop}'")
    axes = _LOOPS[args.loop]
    if args.axis is not None:
        if args.axis not in axes:
            raise TuningError(
                f"--axis '{args.axis}' is not in the {args.loop} loop; use one of {list(axes)}"
            )
        axes = (args.axis,)
    if args.inner not in ("unit", "cascade"):
        raise TuningError(f"--inner must be 'unit' or 'cascade', got '{args.inner}'")
    try:
        seed = int(args.seed)
    except ValueError:
        raise TuningError(f"--seed must be an integer, got '{args.seed}'") from None
    delay = _delay(args.delay)
    print(f"sensor delay {delay:g} s (tuning default 0.02 s; simulate and campaigns fly 0.01 s by default)")
    base, base_src = _gains(args.controller, args.gains)
    default_w = thesis_weights(args.controller, args.loop)
    weights = (
        load_weights_file(args.weights, default_w, _LOOPS[args.loop])
        if args.weights is not None
        else {ax: default_w for ax in axes}
    )
    from quadctl.core.outdir import prepare_out_dir

    out = prepare_out_dir(args.out)  # before the tuning: a bad folder fails at once
    lt = tune_loop(
        args.controller, args.loop, axes=axes, weights=weights, delay=delay,
        inner=args.inner, base_gains=base, seed=seed,
        reference_label="thesis" if args.gains is None else "given",
    )  # fmt: skip
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TuningError(f"cannot create --out '{out}': {exc.strerror}") from None
    text = format_tuning(lt)
    from quadctl.tuning.design import build_loop

    for ax, at in lt.axes.items():
        ref_loop = build_loop(args.controller, ax, base, delay=delay, inner=args.inner)
        cascade = None
        if args.loop == "position" and ax != "z" and args.inner == "unit":
            cascade = build_loop(args.controller, ax, lt.gains, delay=delay, inner="cascade")
        plot_sigma(
            at.loop, at.weights, out / f"{ax}_sigma.png",
            title=f"{args.controller}, {ax} axis: sigma of S, T, KS vs inverse weights "
            f"(delay {delay:g} s)",
            kind=args.loop, gammas=at.result.gammas, reference=ref_loop, cascade=cascade,
        )  # fmt: skip
    from quadctl.tuning.laws import TUNABLE

    names = sorted({n for v in TUNABLE[args.controller].values() for n in v}, key=_gain_order)
    write_gains(
        out / "gains.toml",
        args.controller,
        {n: lt.gains[n] for n in names},
        f"quadctl tune: structured H-inf ({args.loop} loop, axes {', '.join(axes)}; "
        f"{lt.axes[axes[0]].weights.source}; delay {delay:g} s); other gains from {base_src}",
    )
    (out / "report.txt").write_text(text + "\n")
    print(text)
    print(f"\nwrote {out / 'gains.toml'}, {out / 'report.txt'} and "
          f"{', '.join(str(out / f'{ax}_sigma.png') for ax in axes)}")  # fmt: skip
    return 0


def _gain_order(name: str) -> tuple[int, str]:
    if name.startswith("a") and name[1:].isdigit():
        return int(name[1:]), ""
    return 100, name


def analyze_command(args: argparse.Namespace) -> int:
    """Run ``quadctl analyze``; return the exit status (0)."""
    from quadctl.tuning.design import analyze
    from quadctl.tuning.report import format_analysis

    if args.controller not in _ANALYZE_CONTROLLERS:
        raise TuningError(
            f"unknown --controller '{args.controller}'; use one of {list(_ANALYZE_CONTROLLERS)}"
        )
    delay = _delay(args.delay)
    axes = None
    if args.axis is not None:
        allowed = _LOOPS["attitude"] + _LOOPS["position"]
        if args.axis not in allowed:
            raise TuningError(f"unknown --axis '{args.axis}'; use one of {list(allowed)}")
        axes = (args.axis,)
    gains, src = _gains(args.controller, args.gains)
    vehicle = None
    if args.controller == "geometric":
        from quadctl.vehicle import load_vehicle

        try:
            vehicle = load_vehicle(args.vehicle)
        except QuadctlError as exc:
            raise TuningError(str(exc)) from None
        src += f"; vehicle {vehicle.name}"
    res = analyze(args.controller, gains, delay=delay, vehicle=vehicle, axes=axes)
    print(format_analysis(args.controller, src, delay, res))
    return 0
