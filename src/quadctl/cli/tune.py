"""``quadctl tune`` and ``quadctl analyze``: registered on the main CLI's sub-parsers.

Option values are parsed by argparse (``choices`` and the typed options of
:mod:`quadctl.cli.options`); what depends on several options or on the registry (an axis of
the chosen loop, a tunable controller) is checked here. Every bad input gives one line and
exit status 2 (a :class:`~quadctl.cli.options.UsageError` or a
:class:`~quadctl.tuning.errors.TuningError`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from quadctl.cli.options import add_plugin, integer, number, text
from quadctl.cli.tune_trajectory import delay_config
from quadctl.controllers.axes import AXES
from quadctl.core.errors import QuadctlError
from quadctl.tuning.errors import TuningError
from quadctl.tuning.loops import THESIS_DELAY

_LOOPS = {"attitude": ("roll", "pitch", "yaw"), "position": ("x", "y", "z")}
MODELS = ("thesis", "sim")
"""Values of ``--model``: the thesis's continuous-time model or the linearised simulated loop."""
INNER = ("unit", "cascade")
"""Values of ``tune --inner``: the x/y tuning model's inner loop."""
MAX_DELAY_S = 1.0
"""Largest ``--delay`` [s] (:func:`quadctl.tuning.design.check_delay` holds the same bound)."""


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
    p.add_argument(
        "--controller",
        required=True,
        type=text(64),
        help="a controller with tunable gains (see `quadctl controllers`)",
    )
    p.add_argument(
        "--loop", default=None, choices=(*_LOOPS, "all"),
        help="attitude (the default of --model thesis) | position | all (--model sim; its default)",
    )  # fmt: skip
    p.add_argument("--axis", default=None, choices=AXES, help="one axis (default: all)")
    p.add_argument(
        "--weights", default=None, metavar="FILE", help="TOML weights file (docs/tuning.md)"
    )
    p.add_argument(
        "--delay",
        default=None,
        metavar="S",
        type=number(0.0, MAX_DELAY_S, unit="s"),
        help="sensor delay [s] (default: 0.02 s for --model thesis, the value the thesis tuned "
        "for, a margin over the 0.01 s that `simulate` and the campaigns fly with; the "
        "simulator's own 0.01 s for --model sim and --method trajectory)",
    )
    p.add_argument("--out", default="quadctl-tune", metavar="DIR", help="output directory")
    p.add_argument(
        "--inner", default="unit", choices=INNER,
        help="x/y tuning model: unit (thesis: inner loop = 1) | cascade (real attitude loop)",
    )  # fmt: skip
    p.add_argument(
        "--gains", default=None, metavar="FILE",
        help="gains file or shipped preset name: the starting values and the gains not tuned "
        "(default: the thesis preset)",
    )  # fmt: skip
    p.add_argument(
        "--seed", default=0, type=integer(0, 2**32 - 1), help="seed of the multi-start sample"
    )
    p.add_argument(
        "--model", default="thesis", choices=MODELS,
        help="thesis (default: continuous-time exact-delay model) | sim (the linearised "
        "simulated loop: any controller with tunable gains, every axis or --loop/--axis; "
        "--params names the gains of one --axis)",
    )  # fmt: skip
    p.add_argument(
        "--params", default=None, metavar="A,B", help="--model sim: gain names to tune on --axis"
    )
    p.add_argument(
        "--vehicle",
        default="flyart",
        help="vehicle preset or file (--model sim; --model thesis for laws whose linearisation "
        "needs one)",
    )
    add_plugin(p, "Python file defining a Controller to register")
    from quadctl.cli.tune_trajectory import add_arguments as add_trajectory_arguments

    add_trajectory_arguments(p)  # --method and the trajectory tuner's options
    p.set_defaults(func=tune_command)

    a = subparsers.add_parser(
        "analyze",
        help="margins, crossover, bandwidth and unstable poles of a controller's loop",
        description=(
            "Default (--model sim): linearise the simulated loop itself (jax.jacfwd of the "
            "simulator's control period at hover: RK4 plant, rotor damping, mixer, motor lag, "
            "sensor delay in samples, controller rate and state) for any registered controller "
            "(--plugin FILE adds your own) and print per loop and axis the closed-loop "
            "stability, unstable poles, crossover, gain/phase/delay/disk margins, S/T peaks "
            "and bandwidth; --plots DIR writes Bode, Nyquist and singular-value PNGs. "
            "--model thesis: the thesis's continuous-time exact-delay per-axis model "
            "(Tables 3.2/3.3/3.5)."
        ),
    )
    a.add_argument(
        "--controller",
        required=True,
        type=text(64),
        help="registered controller (quadctl controllers)",
    )
    a.add_argument(
        "--gains", default=None, metavar="FILE",
        help="gains file or shipped preset name, e.g. backstepping-tuned (default: the preset)",
    )  # fmt: skip
    a.add_argument(
        "--model",
        default="sim",
        choices=MODELS[::-1],
        help="sim (default: the simulated loop) | thesis",
    )
    a.add_argument(
        "--delay", default=None, metavar="S", type=number(0.0, MAX_DELAY_S, unit="s"),
        help="sensor delay [s] (default: 0.01 s as simulate flies for --model sim; 0.02 s, the "
        "value the thesis tuned for, for --model thesis)",
    )  # fmt: skip
    a.add_argument("--axis", default=None, choices=AXES, help="one axis (default: all)")
    a.add_argument("--vehicle", default="flyart", type=text(), help="vehicle preset or file")
    a.add_argument(
        "--loop", default=None, choices=tuple(_LOOPS), help="attitude | position (default: both)"
    )
    a.add_argument(
        "--plots", default=None, metavar="DIR", help="write Bode/Nyquist/sigma PNGs (--model sim)"
    )
    add_plugin(a, "Python file defining a Controller to register")
    a.set_defaults(func=analyze_command)


def _gains(controller: str, path: str | None) -> tuple[dict[str, float], str]:
    from quadctl.controllers.gain_presets import resolve_gains_path
    from quadctl.controllers.gains import gains_to_dict, load_gains
    from quadctl.tuning.design import preset_gains
    from quadctl.tuning.laws import controller_record

    if path is None:
        return preset_gains(
            controller
        ), f"thesis preset: {controller_record(controller).gains_source}"
    try:
        return gains_to_dict(load_gains(controller, resolve_gains_path(path))), str(path)
    except TuningError:
        raise
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None


def tune_command(args: argparse.Namespace) -> int:
    """Run ``quadctl tune``; return the exit status (0)."""
    from quadctl.cli.tune_trajectory import trajectory_command
    from quadctl.controllers import tunable_controller_names
    from quadctl.controllers.gains import write_gains
    from quadctl.tuning.design import check_delay, tune_loop
    from quadctl.tuning.plots import plot_sigma
    from quadctl.tuning.report import format_tuning
    from quadctl.tuning.weights import load_weights_file, thesis_weights

    if args.method == "trajectory":
        return trajectory_command(args)
    if args.model == "sim":
        return _tune_sim(args)
    from quadctl.controllers.plugins import load_plugins

    load_plugins(args.plugin)
    args.loop = "attitude" if args.loop is None else args.loop
    if args.controller not in tunable_controller_names():
        raise TuningError(
            f"--controller '{args.controller}' cannot be tuned; "
            f"use one of {tunable_controller_names()}"
        )
    if args.loop == "all":
        raise TuningError("--loop all tunes with --model sim; --model thesis tunes one loop")
    axes = _LOOPS[args.loop]
    if args.axis is not None:
        if args.axis not in axes:
            raise TuningError(
                f"--axis '{args.axis}' is not in the {args.loop} loop; use one of {list(axes)}"
            )
        axes = (args.axis,)
    seed = args.seed
    delay = check_delay(THESIS_DELAY if args.delay is None else args.delay)
    print(
        f"sensor delay {delay:g} s (tuning default 0.02 s; simulate and campaigns fly 0.01 s by "
        f"default)"
    )
    base, base_src = _gains(args.controller, args.gains)
    default_w = thesis_weights(args.controller, args.loop)
    weights = (
        load_weights_file(args.weights, default_w, _LOOPS[args.loop])
        if args.weights is not None
        else {ax: default_w for ax in axes}
    )
    from quadctl.runtime.outdir import atomic_write_text, prepare_out_dir

    out = prepare_out_dir(args.out)  # before the tuning: a bad folder fails at once
    vehicle = _vehicle(args.vehicle)
    lt = tune_loop(
        args.controller, args.loop, axes=axes, weights=weights, delay=delay,
        inner=args.inner, base_gains=base, seed=seed, vehicle=vehicle,
        reference_label="thesis" if args.gains is None else "given",
    )  # fmt: skip
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TuningError(f"cannot create --out '{out}': {exc.strerror}") from None
    text = format_tuning(lt)
    from quadctl.tuning.design import build_loop

    for ax, at in lt.axes.items():
        ref_loop = build_loop(
            args.controller, ax, base, delay=delay, inner=args.inner, vehicle=vehicle
        )
        cascade = None
        if args.loop == "position" and ax != "z" and args.inner == "unit":
            cascade = build_loop(
                args.controller, ax, lt.gains, delay=delay, inner="cascade", vehicle=vehicle
            )
        plot_sigma(
            at.loop, at.weights, out / f"{ax}_sigma.png",
            title=f"{args.controller}, {ax} axis: sigma of S, T, KS vs inverse weights "
            f"(delay {delay:g} s)",
            kind=args.loop, gammas=at.result.gammas, reference=ref_loop, cascade=cascade,
        )  # fmt: skip
    from quadctl.tuning.laws import controller_record

    names = sorted(controller_record(args.controller).tunable_names(), key=_gain_order)
    write_gains(
        out / "gains.toml",
        args.controller,
        {n: lt.gains[n] for n in names},
        f"quadctl tune: structured H-inf ({args.loop} loop, axes {', '.join(axes)}; "
        f"{lt.axes[axes[0]].weights.source}; delay {delay:g} s); other gains from {base_src}",
    )
    atomic_write_text(out / "report.txt", text + "\n")
    print(text)
    print(f"\nwrote {out / 'gains.toml'}, {out / 'report.txt'} and "
          f"{', '.join(str(out / f'{ax}_sigma.png') for ax in axes)}")  # fmt: skip
    return 0


def _vehicle(name: str) -> object:
    from quadctl.vehicle import load_vehicle

    try:
        return load_vehicle(name)
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None


def _vehicle_and_gains(ctrl: Any, vehicle: str, gains: str | None) -> tuple[Any, Any]:
    """Load ``--vehicle`` and ``--gains`` (a file or shipped preset; None: the preset)."""
    from quadctl.controllers.gain_presets import resolve_gains_path
    from quadctl.controllers.gains import load_gains
    from quadctl.vehicle import load_vehicle

    try:
        veh = load_vehicle(vehicle)
        g = (
            ctrl.default_gains()
            if gains is None
            else load_gains(ctrl.name, resolve_gains_path(gains))
        )
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None
    return veh, g


def _gain_order(name: str) -> tuple[int, str]:
    if name.startswith("a") and name[1:].isdigit():
        return int(name[1:]), ""
    return 100, name


def analyze_command(args: argparse.Namespace) -> int:
    """Run ``quadctl analyze``; return the exit status (0)."""
    if args.model == "sim":
        return _analyze_sim(args)
    from quadctl.controllers import controller_names
    from quadctl.controllers.plugins import load_plugins
    from quadctl.tuning.design import analyze_thesis, check_delay
    from quadctl.tuning.report import format_analysis

    load_plugins(args.plugin)
    if args.controller not in controller_names():
        raise TuningError(
            f"unknown --controller '{args.controller}'; use one of {controller_names()}"
        )
    delay = check_delay(THESIS_DELAY if args.delay is None else args.delay)
    axes = None if args.axis is None else (args.axis,)
    gains, src = _gains(args.controller, args.gains)
    vehicle = _vehicle(args.vehicle)
    src += f"; vehicle {vehicle.name}"
    res = analyze_thesis(args.controller, gains, delay=delay, vehicle=vehicle, axes=axes)
    print(format_analysis(args.controller, src, delay, res))
    return 0


def _analyze_sim(args: argparse.Namespace) -> int:
    """``quadctl analyze --model sim``: the linearised simulated loop."""
    from quadctl.controllers import get_controller
    from quadctl.controllers.plugins import load_plugins
    from quadctl.tuning.linearise import linearise
    from quadctl.tuning.sampled import LOOPS, analyse_axes, format_axes, loop_config, plot_axes

    load_plugins(args.plugin)
    ctrl = get_controller(args.controller)
    loops = tuple(LOOPS) if args.loop is None else (args.loop,)
    cfg = delay_config(args.delay)
    vehicle, gains = _vehicle_and_gains(ctrl, args.vehicle, args.gains)
    src = "preset" if args.gains is None else str(args.gains)
    results, lins = {}, {}
    for lp in loops:
        lins[lp] = linearise(ctrl, vehicle, gains, loop_config(cfg, lp))
        rows = analyse_axes(lins[lp], lp)
        if args.axis is not None:
            rows = [r for r in rows if r.axis == args.axis]
        results[lp] = rows
    if args.axis is not None and not any(results.values()):
        names = sorted({a for lp in loops for a, _, _, _ in LOOPS[lp]})
        raise TuningError(f"unknown --axis '{args.axis}'; use one of {names}")
    header = (
        f"{ctrl.name} ({src}) on {vehicle.name}: the simulated loop linearised at hover, "
        f"{1 / cfg.control_period:g} Hz control, {cfg.dt * 1e3:g} ms physics step, "
        f"sensor delay {cfg.sensor_delay:g} s ({cfg.delay_steps} samples), "
        f"mixer priority {cfg.mixer_priority}"
    )
    print(format_axes(results, header))
    if args.plots is not None:
        out = Path(args.plots)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TuningError(f"cannot create --plots '{out}': {exc.strerror}") from None
        written = [p for lp in loops for p in plot_axes(lins[lp], lp, out, ctrl.name)]
        print("\nwrote " + ", ".join(str(p) for p in written))
    return 0


def _tune_sim(args: argparse.Namespace) -> int:
    """``quadctl tune --model sim``: structured H-inf on the linearised simulated loop."""
    import shlex
    import sys

    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import gains_to_dict, write_gains
    from quadctl.controllers.plugins import load_plugins
    from quadctl.tuning.sampled_tune import TUNING_ORDER, axis_loop, tune_sampled_controller
    from quadctl.tuning.weights import load_weights_file, thesis_weights

    load_plugins(args.plugin)
    try:
        ctrl = get_controller(args.controller)
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None
    loop = "all" if args.loop is None else args.loop
    loop_axes = {"attitude": TUNING_ORDER[:3], "position": TUNING_ORDER[3:], "all": TUNING_ORDER}
    axes = loop_axes[loop]
    if args.axis is not None:
        if args.axis not in axes:
            raise TuningError(
                f"--axis '{args.axis}' is not in --loop {loop}; use one of {list(axes)}"
            )
        axes = (args.axis,)
    params = None
    if args.params:
        if len(axes) != 1:
            raise TuningError("--params names the gains of one axis: give --axis too")
        params = {axes[0]: tuple(n.strip() for n in args.params.split(",") if n.strip())}
    seed = args.seed
    vehicle, base = _vehicle_and_gains(ctrl, args.vehicle, args.gains)
    cfg = delay_config(args.delay)  # else the simulator's own
    weights = {}
    for lp in ("attitude", "position"):
        lp_axes = tuple(a for a in axes if axis_loop(a) == lp)
        if not lp_axes:
            continue
        w = thesis_weights(ctrl.name, lp)  # the record's, else the thesis 3.3.1 / Table 3.1 ones
        if args.weights is not None:  # its [axis.NAME] tables may name axes of both loops
            per_axis = load_weights_file(args.weights, w, axes)
            weights.update({a: per_axis[a] for a in lp_axes})
        else:
            weights.update({a: w for a in lp_axes})
    from quadctl.runtime.outdir import atomic_write_text, prepare_out_dir

    out = prepare_out_dir(args.out)  # before the tuning: a bad folder fails at once
    results = tune_sampled_controller(
        ctrl, vehicle, base, weights, cfg, axes=axes, params=params, seed=seed
    )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TuningError(f"cannot create --out '{out}': {exc.strerror}") from None
    cmd = "quadctl " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["tune"] else None
    cmd = cmd or "quadctl tune " + shlex.join(_argv_of(args))
    base_src = "preset" if args.gains is None else str(args.gains)
    summary = format_sampled_tuning(ctrl.name, vehicle.name, cfg, base_src, results)
    header = [f"Produced by: {cmd}"] + summary.splitlines()
    tuned = gains_to_dict(results[-1].gains)
    source = (
        f"quadctl tune --model sim: structured H-inf on the linearised simulated loop "
        f"({vehicle.name}, delay {cfg.sensor_delay:g} s), axes "
        f"{', '.join(r.axis for r in results)}; other gains from {base_src}"
    )
    write_gains(out / "gains.toml", ctrl.name, tuned, source, header=header)
    atomic_write_text(out / "report.txt", summary + "\n")
    print(summary)
    print(f"\nwrote {out / 'gains.toml'} and {out / 'report.txt'}")
    return 0


def _argv_of(args: argparse.Namespace) -> list[str]:
    """Return the options of a ``tune`` call made through the API (no command line to quote)."""
    out = ["--model", "sim", "--controller", args.controller]
    for opt in ("loop", "axis", "params", "gains", "weights", "vehicle", "out"):
        v = getattr(args, opt, None)
        if v is not None:
            out += [f"--{opt}", str(v)]
    if args.delay is not None:
        out += ["--delay", str(args.delay)]
    return out


def format_sampled_tuning(controller: str, vehicle: str, cfg: object, base: str,
                          results: list) -> str:  # fmt: skip
    """Plain text of a ``--model sim`` tune: gains, gamma per requirement, margins per axis."""

    def margins(a: object) -> str:
        m = a.margins  # type: ignore[attr-defined]
        if not a.stable:  # type: ignore[attr-defined]
            p = a.unstable_poles[0]  # type: ignore[attr-defined]
            return f"UNSTABLE (pole growth {p.growth_rate:.3g} 1/s at {p.frequency:.3g} rad/s)"
        return (f"PM {m.phase_margin:.1f} deg, GM {m.gain_margin:.2f} dB, "
                f"DM {1e3 * m.delay_margin:.1f} ms, crossover {m.crossover:.2f} rad/s, "
                f"disk alpha {a.disk_alpha:.3f}")  # type: ignore[attr-defined]  # fmt: skip

    lines = [
        f"{controller} tuned on the linearised simulated loop: {vehicle}, sensor delay "
        f"{cfg.sensor_delay:g} s, {1 / cfg.control_period:g} Hz control; start: {base}",  # type: ignore[attr-defined]
        "gamma = max(||W_S S||, ||W_T T||, ||W_K KS||"
        + (", ||W_D SG||" if any(r.weights.D is not None for r in results) else "")
        + ") per axis (<= 1 meets every bound)",
    ]
    for r in results:
        gam = ", ".join(f"{k} {v:.3f}" for k, v in r.gammas.items())
        lines += [
            f"{r.axis}: "
            + ", ".join(f"{k} = {v:.5g}" for k, v in r.params.items())
            + f"; weights {r.weights.source}",
            f"  gamma {r.gamma_before:.3f} -> {r.gamma:.3f} ({gam}); "
            f"{r.n_evals} evaluations, {r.seconds:.1f} s",
            f"  before: {margins(r.before)}",
            f"  after:  {margins(r.after)}",
        ] + [f"  {n}" for n in getattr(r, "notes", ())]
    return "\n".join(lines)
