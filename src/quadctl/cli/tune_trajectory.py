"""``quadctl tune --method trajectory``: gains tuned by gradients through whole flights.

The options are registered on ``quadctl tune``'s parser by :func:`add_arguments`; the
command (:func:`trajectory_command`) flies the named scenarios, tunes the gains of
``--params`` (:func:`quadctl.tuning.trajectory.tune_trajectory`) and writes ``gains.toml``
(the loss, the RMS and the margins before and after in its ``source`` header, with the
command) and ``report.txt`` (every step) into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from quadctl.cli.options import integer, number
from quadctl.core.errors import QuadctlError
from quadctl.tuning.errors import TuningError

if TYPE_CHECKING:
    from quadctl.sim.config import SimConfig

METHODS = ("hinf", "trajectory")
"""Values of ``quadctl tune --method``."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--method`` and the trajectory tuner's options to ``quadctl tune``'s parser."""
    from quadctl.tuning.trajectory import DEFAULT_SCENARIOS

    p.add_argument(
        "--method", default="hinf", choices=METHODS,
        help="hinf (default: structured H-infinity, see --model) | trajectory (gradient "
        "steps on the tracking loss of whole simulated flights, with margin constraints)",
    )  # fmt: skip
    g = p.add_argument_group("--method trajectory")
    g.add_argument("--steps", default=10, type=integer(1, 1000),
                   help="gradient steps (default 10)")  # fmt: skip
    g.add_argument(
        "--scenarios", default=",".join(DEFAULT_SCENARIOS), metavar="A,B",
        help=f"scenarios of the loss (default {','.join(DEFAULT_SCENARIOS)}; "
        "see `quadctl scenarios`)",
    )  # fmt: skip
    g.add_argument(
        "--duration", default=None, metavar="S", type=number(0.0, 3600.0, low_open=True, unit="s"),
        help="flight time of every scenario [s] (default: each scenario's own)",
    )  # fmt: skip
    g.add_argument("--lr", default=0.2, metavar="X", type=number(0.0, 10.0, low_open=True),
                   help="Adam step on the log-gains (default 0.2)")  # fmt: skip
    g.add_argument("--pm", default=30.0, metavar="DEG",
                   type=number(-180.0, 90.0, low_open=True, unit="deg"),
                   help="smallest phase margin kept [deg] (default 30)")  # fmt: skip
    g.add_argument("--gm", default=6.0, metavar="DB",
                   type=number(-1e3, 1e3, low_open=True, unit="dB"),
                   help="smallest gain margin kept [dB] (default 6)")  # fmt: skip


def delay_config(delay: float | None) -> SimConfig:
    """Return the simulator's settings with sensor delay ``delay`` [s] (None: its own).

    Raises
    ------
    TuningError
        A delay the simulator refuses (not a whole number of physics steps), naming --delay.
    """
    from quadctl.sim.config import SimConfig

    if delay is None:
        return SimConfig()
    try:
        return SimConfig(sensor_delay=delay)
    except QuadctlError as exc:
        raise TuningError(f"--delay: {exc}") from None


def trajectory_command(args: argparse.Namespace) -> int:
    """Run ``quadctl tune --method trajectory``; return the exit status (0)."""
    import dataclasses

    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import gains_to_dict, load_gains, write_gains
    from quadctl.controllers.plugins import load_plugins
    from quadctl.runtime.outdir import atomic_write_text, prepare_out_dir
    from quadctl.tuning.trajectory import MarginLimits, scenario_cases, tune_trajectory
    from quadctl.vehicle import load_vehicle

    load_plugins(args.plugin)
    ctrl = get_controller(args.controller)
    fields = [f.name for f in dataclasses.fields(ctrl.gains_type)]
    if args.params:
        names = tuple(dict.fromkeys(n.strip() for n in args.params.split(",") if n.strip()))
    else:
        names = ctrl.tunable_names()
    if not names:
        raise TuningError(
            f"--method trajectory needs --params for '{ctrl.name}' (it declares no tunable "
            f"gains): a comma-separated list of {fields}"
        )
    unknown = [n for n in names if n not in fields]
    if unknown:
        raise TuningError(f"--params {unknown} are not gains of '{ctrl.name}'; use {fields}")
    scenarios = tuple(s.strip() for s in args.scenarios.split(",") if s.strip())
    if not scenarios:
        raise TuningError("--scenarios names no scenario")
    duration, lr, pm, gm = args.duration, args.lr, args.pm, args.gm
    cfg = delay_config(args.delay)
    try:
        vehicle = load_vehicle(args.vehicle)
        base = ctrl.default_gains() if args.gains is None else load_gains(ctrl.name, args.gains)
        cases = scenario_cases(scenarios, vehicle, duration, cfg)
    except TuningError:
        raise
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None
    out = prepare_out_dir(args.out)  # before the tuning: a bad folder fails at once
    r = tune_trajectory(
        ctrl, vehicle, base, names, cases, steps=args.steps, learning_rate=lr,
        limits=MarginLimits(pm, gm), margin_config=dataclasses.replace(cfg, duration=10.0),
    )  # fmt: skip
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TuningError(f"cannot create --out '{out}': {exc.strerror}") from None
    cmd = (
        "quadctl " + " ".join(sys.argv[1:])
        if sys.argv[1:2] == ["tune"]
        else "quadctl tune --method trajectory"
    )
    units = {c.name: "rad" if c.config.attitude_only else "m" for c in cases}
    rms = ", ".join(
        f"{n} {r.rms_before[n]:.4g} -> {r.rms_after[n]:.4g} {units[n]}" for n in r.rms_before
    )
    summary = (
        f"loss {r.loss_before:.4g} -> {r.loss_after:.4g}; RMS {rms}; margins before: "
        f"{r.margins_before.summary()}; after: {r.margins_after.summary()}"
    )
    lines = [
        f"{ctrl.name} on {vehicle.name}, tuned by {len(r.history)} gradient steps on the "
        f"tracking loss of {', '.join(scenarios)} (sensor delay {cfg.sensor_delay:g} s, "
        f"{1 / cfg.control_period:g} Hz; limits PM >= {pm:g} deg, GM >= {gm:g} dB on the "
        f"{'/'.join(dict.fromkeys(a.loop for a in r.margins_after.axes))} loop)",
        "tuned: " + ", ".join(f"{k} = {v:.5g}" for k, v in r.params.items()),
        summary,
        f"{r.n_gradients} gradient evaluations, {r.seconds:.1f} s",
        "",
        "step  loss     RMS per scenario        margins at the iterate; update",
    ]
    for k, h in enumerate(r.history):
        rr = ", ".join(f"{v:.4g}" for v in h.rms)
        lines.append(f"{k:4d}  {h.loss:.4f}  {rr:22s}  {h.margins}; {h.note}")
    text = "\n".join(lines)
    source = f"{cmd}; {summary}".replace('"', "'")
    write_gains(out / "gains.toml", ctrl.name, gains_to_dict(r.gains), source)
    atomic_write_text(out / "report.txt", text + "\n")
    print(text)
    print(f"\nwrote {out / 'gains.toml'} and {out / 'report.txt'}")
    return 0
