"""Fly a NanoBench flight's logged set-points in closed loop and compare with the real flight.

The Crazyflie firmware's PID (``crazyflie-pid``) and quadctl's own laws fly the logged
position and yaw set-points on the identified ``crazyflie-nanobench``; the script prints,
per controller, the simulated-minus-real position RMS and the tracking RMS (set-point minus
position) of the simulation beside the real one, over the airborne part of the flight::

    python benchmarks/crazyflie_closed_loop.py LOG.csv.gz OUT_DIR [CONTROLLER ...]

The simulation starts hovering at the first set-point of the window with the firmware's
thrust base at the vehicle's hover command (its integrator already wound, as after the
real take-off); the set-points are read as samples (smoothing spline). quadctl's laws fly
with their default gains and without feed-forward (the firmware's loop has none either).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from quadctl.cli import main as quadctl_main
from quadctl.controllers import register_controller
from quadctl.controllers.crazyflie_pid import CONTROLLER as CRAZYFLIE_PID
from quadctl.flightlogs.read import read_flight_log
from quadctl.flightlogs.record import FlightRecord
from quadctl.vehicle.params import load_vehicle

MIN_HEIGHT_M = 0.3
"""Set-points lower than this above the take-off point are not part of the window [m]."""
SETTLE_S = 2.0
"""Seconds after the set-point first climbs above MIN_HEIGHT_M before the window opens [s]."""


def window(record: FlightRecord) -> tuple[np.ndarray, float]:
    """Return the airborne set-point window (indices) and the take-off height (NED z) [m]."""
    off = np.all(record.rotor_pwm <= 0.0, axis=1)
    ground_z = float(np.median(record.pos_E[off, 2])) if off.any() else 0.0
    up = (record.setpoint_pos_E[:, 2] - ground_z < -MIN_HEIGHT_M) & ~np.any(
        record.rotor_pwm <= 0.0, axis=1
    )
    k = np.flatnonzero(up)
    start = k[0] + int(SETTLE_S / record.dt)
    end = k[-1] - int(SETTLE_S / record.dt)
    return np.arange(start, end), ground_z


def fly(log: str, out: Path, controllers: list[str]) -> dict[str, dict[str, float]]:
    """Run the closed loops; return the RMS figures per controller [m]."""
    register_controller(CRAZYFLIE_PID)
    rec = read_flight_log(log)
    idx, ground_z = window(rec)
    t = rec.time_s[idx] - rec.time_s[idx[0]]
    shift = np.array([0.0, 0.0, ground_z])
    sp = rec.setpoint_pos_E[idx] - shift
    real = rec.pos_E[idx] - shift
    yaw = rec.setpoint_yaw[idx]
    out.mkdir(parents=True, exist_ok=True)
    ref = out / "setpoints.csv"
    with open(ref, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "y", "z", "yaw"])
        for row in zip(t, sp[:, 0], sp[:, 1], sp[:, 2], yaw):
            w.writerow([f"{x:.6f}" for x in row])
    vehicle = load_vehicle("crazyflie-nanobench")
    hover = float(vehicle.mass) * 9.80665 / (4 * 1.27e-6)
    gains = out / "crazyflie-pid-hover.toml"
    gains.write_text(
        'controller = "crazyflie-pid"\n[gains]\n'
        f"thrust_base = {hover:.1f}  # counts: hover on crazyflie-nanobench\n"
    )
    results = {
        "real": {"tracking_rms_m": float(np.sqrt(np.mean(np.sum((sp - real) ** 2, axis=1))))}
    }
    for name in controllers:
        run = out / name
        args = ["simulate", "--controller", name, "--vehicle", "crazyflie-nanobench"]
        args += ["--reference", str(ref), "--reference-kind", "samples"]
        args += ["--reference-tolerance", "0.005", "--reference-yaw-tolerance", "0.01"]
        args += ["--duration", f"{t[-1]:.2f}", "--out", str(run)]
        if name == "crazyflie-pid":
            args += ["--gains", str(gains)]
        else:  # like the firmware's: no feed-forward of the set-points' derivatives
            args += ["--feedforward", "none"]
        if quadctl_main(args) != 0:
            results[name] = {"failed": 1.0}
            continue
        with open(run / "log.csv") as f:
            rows = list(csv.reader(f))
        head = rows[0]
        data = np.array([[float(x) for x in r] for r in rows[1:]])
        ts = data[:, head.index("t [s]")]
        pos = data[:, [head.index(f"pos_E_{a} [m]") for a in "xyz"]]
        real_s = np.stack([np.interp(ts, t, real[:, a]) for a in range(3)], axis=1)
        sp_s = np.stack([np.interp(ts, t, sp[:, a]) for a in range(3)], axis=1)
        results[name] = {
            "sim_minus_real_rms_m": float(np.sqrt(np.mean(np.sum((pos - real_s) ** 2, axis=1)))),
            "tracking_rms_m": float(np.sqrt(np.mean(np.sum((sp_s - pos) ** 2, axis=1)))),
        }
    return results


if __name__ == "__main__":
    names = sys.argv[3:] or ["crazyflie-pid"]
    for k, v in fly(sys.argv[1], Path(sys.argv[2]), names).items():
        print(k, {a: round(b, 4) for a, b in v.items()})
