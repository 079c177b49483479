"""Steady position offsets with and without integral action (run by hand).

    python benchmarks/bench_integral_offset.py [--duration 30]

Every controller holds (0, 0, -2) m on flyart (default gains) (a) in a 5 m/s steady East
wind (drag on) and (b) with 10 % more thrust on rotor 1 (the ``disturbance`` scenario).
Prints the final position error and, for the geometric law, the offset the static linear
analysis predicts: ``|F| / k_x`` with ``F`` the steady external force (the drag at the
final state, resp. the bias's tilt ``m g theta`` with ``theta = 2 |Delta| / k_R`` for the
large-angle attitude error and ``theta = |Delta| / k_R`` for the thesis one), to compare.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np


def main() -> None:
    """Fly every controller in both cases and print JSON lines."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=30.0)
    a = ap.parse_args()
    import quadctl  # noqa: F401
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import GeometricGains
    from quadctl.core.lie import quat_wxyz_to_R
    from quadctl.dynamics.aero import aero_force_B
    from quadctl.dynamics.wind import make_wind
    from quadctl.references.trajectories import Hover
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.perturbation import Perturbation
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    v = load_vehicle("flyart")
    cfg = SimConfig(duration=a.duration, log_dt=0.05)
    sc = build_scenario("disturbance", v, duration=a.duration)
    wind = make_wind((0.0, 5.0, 0.0))
    cases = [
        ("backstepping", None),
        ("integral-backstepping", None),
        ("coupled-integral-backstepping", None),
        ("pid", None),
        ("geometric", None),
        ("geometric", GeometricGains(attitude_error=np.float64(1.0))),
        ("geometric-pid", None),
    ]
    for name, gains in cases:
        label = name if gains is None else f"{name} (attitude_error=1)"
        r = simulate(
            name, Hover(), vehicle=v, gains=gains, config=cfg, perturbation=Perturbation(wind=wind)
        )
        e_w = r.pos_E[-1] - r.ref_pos_E[-1]
        g = gains if gains is not None else get_controller(name).default_gains()
        pred_w = pred_b = None
        if name == "geometric":
            R = np.asarray(quat_wxyz_to_R(r.quat_wxyz[-1]))
            F = R @ np.asarray(
                aero_force_B(R.T @ (r.vel_E[-1] - np.asarray(wind.steady_E)), r.rotor_speed[-1], v)
            )
            pred_w = float(np.hypot(F[0], F[1]) / float(g.kx))
            delta = float(np.linalg.norm(np.asarray(sc.disturbance.torque_B)[:2])) / math.sqrt(2.0)
            theta = (2.0 if float(g.attitude_error) > 0.5 else 1.0) * delta / float(g.kR1)
            pred_b = float(math.sqrt(2.0) * float(v.mass) * 9.81 * theta / float(g.kx))
        rb = simulate(
            name, sc.reference, vehicle=v, gains=gains, config=cfg, disturbance=sc.disturbance
        )
        e_b = rb.pos_E[-1] - rb.ref_pos_E[-1]
        print(
            json.dumps(
                {
                    "controller": label,
                    "wind_status": r.status_name,
                    "wind_offset_m": round(float(np.linalg.norm(e_w)), 4),
                    "wind_offset_horizontal_m": round(float(np.hypot(e_w[0], e_w[1])), 4),
                    "wind_static_prediction_m": pred_w and round(pred_w, 4),
                    "bias_status": rb.status_name,
                    "bias_offset_m": round(float(np.linalg.norm(e_b)), 4),
                    "bias_offset_horizontal_m": round(float(np.hypot(e_b[0], e_b[1])), 4),
                    "bias_static_prediction_m": pred_b and round(pred_b, 4),
                    "duration_s": a.duration,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
