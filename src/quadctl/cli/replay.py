"""``quadctl replay`` and ``quadctl identify``: real flights against the plant."""

from __future__ import annotations

import argparse
import json
from typing import Any

from quadctl.cli.options import number, text


def add_parsers(sub: Any) -> None:
    """Register ``replay`` and ``identify``."""
    p = sub.add_parser(
        "replay",
        help="fly a logged flight's rotor commands open loop and measure the prediction error",
        description="Fly the rotor commands of LOG (NanoBench CSV or .csv.gz) open loop with "
        "quadctl's plant and --vehicle, restarting from the measured state for every window of "
        "--horizon seconds (windows start every --stride seconds); print and write the "
        "prediction error at 0.1, 0.25, 0.5 and 1 s and the one-step acceleration RMSE, beside "
        "constant velocity and the shipped crazyflie preset (metrics.json, replay.txt, "
        "replay.png).",
    )
    p.add_argument("log", type=text(), metavar="LOG")
    p.add_argument("--vehicle", default="crazyflie", type=text(), help="preset name or TOML file")
    p.add_argument("--out", required=True, type=text(), help="output folder")
    p.add_argument("--horizon", default=1.0, type=number(0.05, 10.0, unit="s"), help="window [s]")
    p.add_argument(
        "--stride", default=0.1, type=number(0.01, 10.0, unit="s"), help="window spacing [s]"
    )
    p.add_argument(
        "--no-mocap-alignment",
        action="store_true",
        help="keep the motion-capture body frame as logged (default: aligned to the IMU at rest)",
    )
    p.add_argument("--json", action="store_true", help="print metrics.json instead of the table")
    p.set_defaults(func=_replay)

    q = sub.add_parser(
        "identify",
        help="identify a vehicle (thrust map, motor lag, inertia, drag) from logged flights",
        description="Fit, by least squares through quadctl's differentiable plant, the PWM "
        "thrust map (quadratic, with a battery term), the motor time constant and delay, the "
        "inertia, the yaw torque coefficient and linear drag to LOG... (NanoBench CSV or "
        "Crazyflie SD-card logs). Ground, saturated-gyro and saturated-motor samples are cut "
        "out. Writes NAME.toml (a vehicle every command accepts), fit.json, fit.html, "
        "fit_N.png, and from a rest before take-off NAME-imu.toml (IMU noise, a sensors file) "
        "and allan.png.",
    )
    q.add_argument("logs", nargs="+", type=text(), metavar="LOG")
    q.add_argument("--vehicle-template", default="crazyflie", type=text())
    q.add_argument("--out", required=True, type=text())
    q.add_argument("--name", default="identified", type=text(64), help="vehicle name (file stem)")
    q.add_argument(
        "--validation",
        nargs="*",
        default=None,
        type=text(),
        metavar="LOG",
        help="logs held out for validation, named in the header (not fitted)",
    )
    q.add_argument(
        "--fix",
        nargs="*",
        default=[],
        type=text(),
        metavar="NAME[=VALUE]",
        help="parameters held during the fit, at VALUE (SI) or at the template's "
        "(names as fit.json lists them, e.g. inertia_xx=1.4e-5 torque_coefficient_KQ)",
    )
    q.add_argument(
        "--staged",
        action="store_true",
        help="fit the rotor scales to the angular accelerations alone and the other free "
        "parameters to the linear ones (with the inertia fixed)",
    )
    q.set_defaults(func=_identify)


def _replay(args: argparse.Namespace) -> int:
    from quadctl.sysid.api import run_replay

    m = run_replay(
        args.log,
        args.vehicle,
        args.out,
        args.horizon,
        args.stride,
        align=not args.no_mocap_alignment,
    )
    if args.json:
        print(json.dumps({k: v for k, v in m.items() if k != "table"}, indent=2))
    else:
        print(m["table"])
        print(f"wrote {args.out}/metrics.json, replay.txt, replay.png ({m['seconds']:.1f} s)")
    return 0


def _identify(args: argparse.Namespace) -> int:
    import os
    import re

    from quadctl.cli.options import UsageError
    from quadctl.sysid.api import run_identify

    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}", args.name):
        raise UsageError(f"--name {args.name!r}: letters, digits and . _ + - only")
    fixed: dict[str, float | None] = {}
    for item in args.fix:
        name, sep, value = item.partition("=")
        try:
            fixed[name] = float(value) if sep else None
        except ValueError:
            raise UsageError(f"--fix {item!r}: VALUE must be a number") from None
    command = (
        "quadctl identify "
        + " ".join(os.path.basename(p) for p in args.logs)
        + f" --vehicle-template {args.vehicle_template} --name {args.name}"
        + (" --fix " + " ".join(args.fix) if args.fix else "")
        + (" --staged" if args.staged else "")
    )
    r = run_identify(
        args.logs,
        args.vehicle_template,
        args.out,
        args.name,
        args.validation,
        command=command,
        fixed=fixed,
        staged=args.staged,
    )
    fit = r["fit"]
    for n, v in fit["parameters"].items():
        print(f"{n:<24} {v['value']:>12.5g} +- {v['ci95']:.3g} {v['unit']}")
    print(f"delay {1000 * fit['delay_s']:.0f} ms; residual RMS {fit['residual_rms']}")
    print(f"wrote {r['vehicle_file']}, fit.json, fit.html ({r['seconds']:.1f} s)")
    return 0
