"""``quadctl simulate``."""

from __future__ import annotations

import argparse
import json
import os
import stat
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadctl.cli.options import add_max_work, add_plugin, add_precision, number, text

if TYPE_CHECKING:
    from quadctl.vehicle.params import VehicleParams


def add_parsers(sub: Any) -> None:
    """Register ``simulate`` on an argparse sub-parser set."""
    from quadctl.actuators.mixer import DEFAULT_PRIORITY, PRIORITIES
    from quadctl.references.feedforward import (
        DEFAULT_MODE as DEFAULT_FEEDFORWARD,
        MODES as FEEDFORWARD,
    )
    from quadctl.references.files import KINDS
    from quadctl.references.piecewise import FIT_TOLERANCE_M, FIT_TOLERANCE_RAD
    from quadctl.sim.config import MAX_DELAY, MAX_DURATION, MAX_RATE_HZ, MIN_RATE_HZ, SimConfig
    from quadctl.sim.scenarios import MAX_AMPLITUDE_DEG, OMEGA_RANGE, scenario_names

    p = sub.add_parser(
        "simulate",
        help="fly one scenario and write its log, plots and metrics",
        description="Fly one scenario and write log.npz, log.csv, metrics.json and plots into "
        "--out, after removing the files an earlier simulate wrote there (by name; other files "
        "are left alone). "
        "Every value is checked, and the output folder is prepared, before any work.",
    )
    p.add_argument(
        "--controller",
        default="backstepping",
        type=text(64),
        help="controller name (see `quadctl controllers`)",
    )
    add_plugin(
        p,
        "Python file defining a Controller to register (repeatable); see "
        "examples/custom_controller.py",
    )
    p.add_argument("--scenario", default="figure8", choices=scenario_names())
    p.add_argument(
        "--reference",
        default=None,
        metavar="FILE",
        type=text(),
        help="fly the reference in FILE instead of --scenario: waypoints (CSV or TOML, minimum "
        "snap) "
        "or samples (CSV, smoothing spline); NED [m], t [s], yaw [rad] or yaw_deg [deg]",
    )
    p.add_argument(
        "--reference-kind",
        default="waypoints",
        choices=KINDS,
        help="what --reference holds",
    )
    p.add_argument(
        "--reference-tolerance",
        type=number(0.0, 1e3, unit="m"),
        default=FIT_TOLERANCE_M,
        metavar="M",
        help="samples: RMS fit residual allowed per position axis [m] (set it to the noise level)",
    )
    p.add_argument(
        "--reference-yaw-tolerance",
        type=number(0.0, 10.0, unit="rad"),
        default=FIT_TOLERANCE_RAD,
        metavar="RAD",
        help="samples: RMS fit residual allowed for yaw [rad]",
    )
    p.add_argument(
        "--mcap",
        action="store_true",
        help="also write log.mcap (Foxglove / PlotJuggler: JSON messages with units, 3D poses)",
    )
    p.add_argument(
        "--vehicle",
        default="flyart",
        type=text(),
        help="preset name (flyart, crazyflie) or TOML file",
    )
    p.add_argument(
        "--gains",
        default=None,
        type=text(),
        help="gains file (TOML), shipped gain preset name (e.g. backstepping-tuned) or 'thesis' "
        "(the controller's preset: the thesis tables); default on flyart the shipped tuned set "
        "<controller>-tuned (quadctl tune --model sim, for flyart), else the preset",
    )
    p.add_argument(
        "--omega",
        type=number(*OMEGA_RANGE, unit="rad/s"),
        default=None,
        help="sine / figure-8 frequency [rad/s] (only scenarios that use it); default the "
        "scenario's",
    )
    p.add_argument(
        "--amplitude",
        type=number(-MAX_AMPLITUDE_DEG, MAX_AMPLITUDE_DEG, unit="deg"),
        default=None,
        help="step/sine amplitude or upset angle [deg] (only scenarios that use it); default the "
        "scenario's",
    )
    p.add_argument(
        "--duration",
        type=number(0.0, MAX_DURATION, low_open=True, unit="s"),
        default=None,
        help="simulated time [s], a whole number of log periods; default the scenario's",
    )
    p.add_argument(
        "--rate",
        type=number(MIN_RATE_HZ, MAX_RATE_HZ, unit="Hz"),
        default=1.0 / SimConfig.dt,
        help="physics rate [Hz] (RK4)",
    )
    p.add_argument(
        "--control-rate",
        type=number(0.0, MAX_RATE_HZ, low_open=True, unit="Hz"),
        default=None,
        help="controller rate [Hz], the physics rate divided by a whole number; default the "
        "physics rate",
    )
    p.add_argument(
        "--delay",
        type=number(0.0, MAX_DELAY, unit="s"),
        default=SimConfig.sensor_delay,
        help="sensor transport delay [s], a whole number of physics steps: the thesis's simulation "
        "value (4.1.1), as campaigns fly; `quadctl tune` and `analyze` use 0.02 s, the value the "
        "thesis tuned its gains for",
    )
    p.add_argument(
        "--log-rate",
        type=number(0.0, MAX_RATE_HZ, low_open=True, unit="Hz"),
        default=None,
        help="logging rate [Hz] (decimation), the controller rate divided by a whole number; "
        "default 200 Hz, at most the control rate",
    )
    p.add_argument(
        "--mixer-priority",
        default=DEFAULT_PRIORITY,
        choices=PRIORITIES,
        help=f"what the saturated mixer keeps first: attitude (roll/pitch, then thrust, then yaw) "
        f"or "
        f"thrust (thrust, then roll/pitch, then yaw); default {DEFAULT_PRIORITY}",
    )
    p.add_argument(
        "--feedforward",
        default=DEFAULT_FEEDFORWARD,
        choices=FEEDFORWARD,
        help="which derivatives of the reference the controller is given: rate+acc (all), "
        "rate (first derivatives only, as the thesis on its sines) or none (no feed-forward); "
        f"default {DEFAULT_FEEDFORWARD}",
    )
    add_precision(p, "the run")
    p.add_argument("--out", default="out/simulate", type=text(), help="output folder")
    add_max_work(p)
    p.add_argument(
        "--fail-on-status",
        action="store_true",
        help="exit with status 3 when the run did not end OK (diverged, singular, hit the ground)",
    )
    p.set_defaults(func=run_simulate)


SIMULATE_FILES = (
    "log.npz",
    "log.csv",
    "log.mcap",
    "metrics.json",
    "view3d.html",
    "attitude.png",
    "errors.png",
    "trajectory.png",
    "position.png",
    "rotors.png",
)
"""Every file ``simulate`` writes into ``--out`` (by name; the plots those of ``plot_run``)."""


def clear_previous_run(out: Path) -> list[str]:
    """Remove from ``out`` the files an earlier ``simulate`` wrote there; return their names.

    Only the names of :data:`SIMULATE_FILES`, each a file or a link (the link itself is
    removed, never what it points to); a folder of such a name and every other file of
    ``out`` are left alone.
    """
    removed = []
    for name in SIMULATE_FILES:
        path = out / name
        try:
            mode = os.lstat(path).st_mode  # the entry itself: a link is not followed
        except FileNotFoundError:
            continue
        if stat.S_ISREG(mode) or stat.S_ISLNK(mode):
            path.unlink()
            removed.append(name)
    return removed


def run_simulate(args: argparse.Namespace) -> int:
    """Handle ``quadctl simulate``: check everything, fly, write the files, report."""
    from quadctl.controllers import get_controller
    from quadctl.controllers.gain_presets import resolve_gains_path
    from quadctl.controllers.gains import load_gains
    from quadctl.controllers.plugins import load_plugins
    from quadctl.runtime.outdir import prepare_out_dir
    from quadctl.sim.api import simulate
    from quadctl.sim.config import check_work
    from quadctl.vehicle import load_vehicle

    load_plugins(args.plugin)
    ctrl = get_controller(args.controller)
    vehicle = load_vehicle(args.vehicle)
    from quadctl.controllers.gain_presets import default_gains_name

    gains_name = default_gains_name(ctrl.name, vehicle.name, args.gains)
    gains = load_gains(ctrl.name, resolve_gains_path(gains_name)) if gains_name else None
    sc, cfg = _scenario_and_config(args, vehicle)
    check_work(cfg, 1)
    out = prepare_out_dir(args.out)  # before the flight: a bad folder fails at once
    cleared = clear_previous_run(out)  # no file of an earlier run is left beside this one's
    res = simulate(
        ctrl,
        sc.reference,
        vehicle=vehicle,
        gains=gains,
        x0=sc.x0,
        config=cfg,
        disturbance=sc.disturbance,
        meta={"scenario": sc.name, "scenario_params": sc.params},
    )
    metrics, written = _write_outputs(args, out, res, sc, ctrl.name, vehicle)
    _print_summary(ctrl, vehicle, sc, cfg, res, gains_name, metrics, written)
    stale = [name for name in cleared if name not in {p.name for p in written}]
    if stale:
        print(f"removed the previous run's {', '.join(stale)} (not written by this run)")
    if int(res.status) != 0:
        print(
            f"note: the run ended {res.status_name} at t = {float(res.t_event):.3f} s; the log "
            f"and plots show it"
        )
        return 3 if args.fail_on_status else 0
    return 0


def _scenario_and_config(args: argparse.Namespace, vehicle: VehicleParams) -> tuple[Any, Any]:
    """Return the scenario the options name and the ``SimConfig`` it flies with."""
    from quadctl.sim.config import SimConfig
    from quadctl.sim.scenarios import scenario_for_source

    sc = scenario_for_source(
        vehicle,
        name=args.scenario,
        reference_file=args.reference,
        kind=args.reference_kind,
        duration=args.duration,
        amplitude_deg=args.amplitude,
        omega=args.omega,
        tolerance_m=args.reference_tolerance,
        tolerance_rad=args.reference_yaw_tolerance,
    )
    cfg = SimConfig(
        duration=sc.duration,
        dt=1.0 / args.rate,
        control_dt=None if args.control_rate is None else 1.0 / args.control_rate,
        sensor_delay=args.delay,
        log_dt=None if args.log_rate is None else 1.0 / args.log_rate,
        attitude_only=sc.attitude_only,
        mixer_priority=args.mixer_priority,
        feedforward=args.feedforward,
        max_work=args.max_work,
        precision=args.precision,
    )
    return sc, cfg


def _write_outputs(
    args: argparse.Namespace, out: Any, res: Any, sc: Any, name: str, vehicle: VehicleParams
) -> tuple[dict[str, Any], list[Any]]:
    """Write the log, metrics, plots, 3D view (and MCAP log) atomically into ``out``.

    Returns the run's metrics and the paths written, in the order they are reported.
    """
    from quadctl.runtime.outdir import atomic_write_text
    from quadctl.sim.metrics import json_safe, scenario_metrics
    from quadctl.sim.plots import plot_run
    from quadctl.sim.view3d import write_view

    res.save_npz(out / "log.npz")
    res.save_csv(out / "log.csv")
    metrics = scenario_metrics(res, sc)
    if args.reference is not None:
        metrics["reference"] = {k: v for k, v in sc.params.items() if k != "waypoints"}
    atomic_write_text(
        out / "metrics.json",
        json.dumps(json_safe(metrics), indent=2, allow_nan=False, default=str),
    )
    plots = plot_run(res, out, float(vehicle.max_rotor_speed))
    written = [out / "log.npz", out / "log.csv", out / "metrics.json", *plots]
    written.append(
        write_view(
            [(name, res)],
            out / "view3d.html",
            title=f"{name} on {sc.name}",
            arm_length=float(vehicle.arm_length),
            waypoints=sc.params.get("waypoints"),
        )
    )
    if args.mcap:
        from quadctl.sim.mcap_log import write_mcap

        written.append(write_mcap(res, out / "log.mcap"))
    return metrics, written


def _print_summary(
    ctrl: Any,
    vehicle: VehicleParams,
    sc: Any,
    cfg: Any,
    res: Any,
    gains_name: str | None,
    metrics: dict[str, Any],
    written: list[Any],
) -> None:
    """Print what was flown, with which settings, its status, fit, metrics and files."""
    from quadctl.sim.metrics import format_metrics

    print(f"{ctrl.name} on {sc.name} ({vehicle.name}, {sc.duration:g} s): status {res.status_name}")
    print(
        f"gains {gains_name or 'preset (' + ctrl.gains_source + ')'}, sensor delay "
        f"{cfg.sensor_delay:g} s, mixer priority {cfg.mixer_priority}, "
        f"feed-forward {cfg.feedforward}"
    )
    if res.meta.get("status_reason"):
        print(f"status: {res.meta['status_reason']}")
    if "fit_error" in sc.params:
        fit = sc.params["fit_error"]
        print(
            "reference fit to the samples: RMS "
            + ", ".join(f"{k} {v:.3g}" for k, v in fit["rms"].items())
            + "; max "
            + ", ".join(f"{k} {v:.3g}" for k, v in fit["max"].items())
        )
    print(format_metrics(metrics))
    print("wrote " + ", ".join(str(p) if i == 0 else p.name for i, p in enumerate(written)))
