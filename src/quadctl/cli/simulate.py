"""``quadctl simulate`` and ``quadctl controllers``."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from quadctl.core.errors import QuadctlError


def _controller_names() -> list[str]:
    from quadctl.controllers import CONTROLLERS, get_controller

    get_controller("backstepping")  # fills the registry
    return sorted(CONTROLLERS)


def add_parsers(sub: Any) -> None:
    """Register ``simulate`` and ``controllers`` on an argparse sub-parser set."""
    from quadctl.actuators.mixer import DEFAULT_PRIORITY, PRIORITIES
    from quadctl.references.feedforward import MODES as FEEDFORWARD
    from quadctl.sim.scenarios import SCENARIOS

    p = sub.add_parser("simulate", help="fly one scenario and write its log, plots and metrics")
    p.add_argument("--controller", default="backstepping", help="controller name (see `quadctl controllers`)")
    p.add_argument("--plugin", action="append", default=[], metavar="FILE",
                   help="Python file defining a Controller to register (repeatable); see examples/custom_controller.py")
    p.add_argument("--scenario", default="figure8", choices=SCENARIOS)
    p.add_argument("--reference", default=None, metavar="FILE",
                   help="fly the reference in FILE instead of --scenario: waypoints (CSV or TOML, minimum snap) "
                        "or samples (CSV, smoothing spline); NED [m], t [s], yaw [rad] or yaw_deg [deg]")
    p.add_argument("--reference-kind", default="waypoints", choices=("waypoints", "samples"),
                   help="what --reference holds (default waypoints)")
    p.add_argument("--reference-tolerance", type=float, default=0.001, metavar="M",
                   help="samples: RMS fit residual allowed per position axis [m] (set it to the noise level), default 0.001")
    p.add_argument("--reference-yaw-tolerance", type=float, default=0.001, metavar="RAD",
                   help="samples: RMS fit residual allowed for yaw [rad], default 0.001")
    p.add_argument("--mcap", action="store_true",
                   help="also write log.mcap (Foxglove / PlotJuggler: JSON messages with units, 3D poses)")
    p.add_argument("--vehicle", default="flyart", help="preset name (flyart, crazyflie) or TOML file")
    p.add_argument("--gains", default=None, help="gains file (TOML) or shipped gain preset name (e.g. backstepping-cascade-tuned); default the thesis preset")
    p.add_argument("--omega", type=float, default=None, help="sine / figure-8 frequency [rad/s]")
    p.add_argument("--amplitude", type=float, default=None, help="step/sine amplitude or upset angle [deg]")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    p.add_argument("--rate", type=float, default=1000.0, help="physics rate [Hz] (RK4), default 1000")
    p.add_argument("--control-rate", type=float, default=None, help="controller rate [Hz]; default the physics rate")
    p.add_argument("--delay", type=float, default=0.01,
                   help="sensor transport delay [s], default 0.01: the thesis's simulation value (4.1.1), also "
                        "the campaigns' default; `quadctl tune` and `analyze` default to 0.02 s, the value the "
                        "thesis tuned its gains for, a margin over the 0.01 s it flies them with")
    p.add_argument("--log-rate", type=float, default=None, help="logging rate [Hz] (decimation; default 200 Hz, at most the control rate)")
    p.add_argument("--mixer-priority", default=DEFAULT_PRIORITY, choices=PRIORITIES,
                   help=f"what the saturated mixer keeps first: attitude (roll/pitch, then thrust, then yaw) or "
                        f"thrust (thrust, then roll/pitch, then yaw); default {DEFAULT_PRIORITY}")
    p.add_argument("--feedforward", default="rate+acc", choices=FEEDFORWARD,
                   help="which derivatives of the reference the controller is given: rate+acc (all, default), "
                        "rate (first derivatives only, as the thesis on its sines) or none (no feed-forward)")
    p.add_argument("--precision", default="float64", choices=("float64", "float32"),
                   help="floating-point precision (default float64; float32 is faster, see docs/benchmarks.md)")
    p.add_argument("--out", default="out/simulate", help="output folder")
    p.add_argument("--fail-on-status", action="store_true",
                   help="exit with status 3 when the run did not end OK (diverged, singular, hit the ground)")
    p.set_defaults(func=run_simulate)

    c = sub.add_parser("controllers", help="list the controllers, their gains and sources")
    c.add_argument("--plugin", action="append", default=[], metavar="FILE", help="also list the controllers of FILE")
    c.set_defaults(func=run_controllers)


def _finite_positive(name: str, v: float | None) -> None:
    if v is not None and not (math.isfinite(v) and v > 0):
        raise QuadctlError(f"--{name} must be a positive number, got {v}")


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``quadctl simulate``."""
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import load_gains
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.metrics import format_metrics, scenario_metrics
    from quadctl.sim.plots import plot_run
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    for name in ("omega", "duration", "rate", "control_rate", "log_rate"):
        _finite_positive(name.replace("_", "-"), getattr(args, name))
    if not (math.isfinite(args.delay) and args.delay >= 0):
        raise QuadctlError(f"--delay must be >= 0, got {args.delay}")
    from quadctl.controllers.plugins import load_plugin

    for f in args.plugin:
        load_plugin(f)
    ctrl = get_controller(args.controller)
    vehicle = load_vehicle(args.vehicle)
    from quadctl.controllers.gain_presets import resolve_gains_path

    gains = load_gains(ctrl.name, resolve_gains_path(args.gains)) if args.gains else None
    if args.reference is not None:
        from quadctl.sim.scenarios import file_scenario

        sc = file_scenario(
            args.reference, vehicle, kind=args.reference_kind, duration=args.duration,
            tolerance_m=args.reference_tolerance, tolerance_rad=args.reference_yaw_tolerance,
        )
    else:
        sc = build_scenario(args.scenario, vehicle, amplitude_deg=args.amplitude, omega=args.omega, duration=args.duration)
    dt = 1.0 / args.rate
    cfg = SimConfig(
        duration=sc.duration,
        dt=dt,
        control_dt=None if args.control_rate is None else 1.0 / args.control_rate,
        sensor_delay=args.delay,
        log_dt=None if args.log_rate is None else 1.0 / args.log_rate,
        attitude_only=sc.attitude_only,
        mixer_priority=args.mixer_priority,
        feedforward=args.feedforward,
        precision=args.precision,
    )
    res = simulate(
        ctrl, sc.reference, vehicle=vehicle, gains=gains, x0=sc.x0, config=cfg, disturbance=sc.disturbance,
        meta={"scenario": sc.name, "scenario_params": sc.params},
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.save_npz(out / "log.npz")
    res.save_csv(out / "log.csv")
    metrics = scenario_metrics(res, sc)
    if args.reference is not None:
        metrics["reference"] = {k: v for k, v in sc.params.items() if k != "waypoints"}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=str))
    plots = plot_run(res, out, float(vehicle.max_rotor_speed))
    from quadctl.sim.view3d import write_view

    written = [out / "log.npz", out / "log.csv", out / "metrics.json", *plots]
    written.append(write_view(
        [(ctrl.name, res)], out / "view3d.html", title=f"{ctrl.name} on {sc.name}",
        arm_length=float(vehicle.arm_length), waypoints=sc.params.get("waypoints"),
    ))
    if args.mcap:
        from quadctl.sim.mcap_log import write_mcap

        written.append(write_mcap(res, out / "log.mcap"))
    print(f"{ctrl.name} on {sc.name} ({vehicle.name}, {sc.duration:g} s): status {res.status_name}")
    print(f"sensor delay {cfg.sensor_delay:g} s, mixer priority {cfg.mixer_priority}, feed-forward {cfg.feedforward}")
    if res.meta.get("status_reason"):
        print(f"status: {res.meta['status_reason']}")
    if "fit_error" in sc.params:
        fit = sc.params["fit_error"]
        print("reference fit to the samples: RMS " + ", ".join(f"{k} {v:.3g}" for k, v in fit["rms"].items())
              + "; max " + ", ".join(f"{k} {v:.3g}" for k, v in fit["max"].items()))
    print(format_metrics(metrics))
    print("wrote " + ", ".join(str(p) if i == 0 else p.name for i, p in enumerate(written)))
    if int(res.status) != 0:
        print(f"note: the run ended {res.status_name} at t = {float(res.t_event):.3f} s; the log and plots show it")
        return 3 if args.fail_on_status else 0
    return 0


def run_controllers(args: argparse.Namespace) -> int:
    """Handler of ``quadctl controllers``."""
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import gains_to_dict
    from quadctl.controllers.plugins import load_plugin

    for f in args.plugin:
        load_plugin(f)
    for name in _controller_names():
        c = get_controller(name)
        print(f"{c.name}: {c.description}")
        print(f"  preset gains ({c.gains_source}):")
        g = gains_to_dict(c.default_gains())
        print("    " + ", ".join(f"{k}={v:.6g}" for k, v in g.items()))
    from quadctl.controllers.gain_presets import list_gain_presets

    print("shipped gain files (--gains NAME): " + ", ".join(list_gain_presets()))
    return 0
