"""Tracking of every shipped tuned set on the figure-8s and the disturbance hover.

Flies each ``<law>-tuned`` gain set (controllers/presets, made by ``quadctl tune --model
sim`` with tuning/presets/tuned-sets.toml) on the thesis campaign's two figure-8s (1.35 rad/s
for 20 s, 0.5 rad/s for 30 s) and the envelope campaign's ``disturbance`` hover (15 s), on
flyart at 1 kHz with the 10 ms sensor delay, and prints status and RMS tracking error per
axis, and for the disturbance hover the offset left at the end (the mean position error over
its last 2 s). Targets (docs/sampled_loop.md, "The shipped tuned sets"): every run ``ok``;
the disturbance offset of the sets with integral action on x, y (pid, geometric-pid) or on
roll and pitch (integral-backstepping, coupled) below 0.1 m (0.31-0.52 m when tuned without
the disturbance-rejection requirement D). Run by hand:

    python benchmarks/tuned_sets_tracking.py [--out DIR]

A few minutes on 2 cores (one campaign of 18 runs, batched per law).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from quadctl.campaigns import run_campaign
from quadctl.campaigns.spec import campaign_from_dict
from quadctl.controllers import CONTROLLERS, controller_names

INTEGRAL_LAWS = ("pid", "geometric-pid", "integral-backstepping", "coupled-integral-backstepping")
OFFSET_TARGET = 0.1  # m, the disturbance hover's final offset for INTEGRAL_LAWS

SCENARIOS = (
    {"id": "figure8-1.35", "scenario": "figure8", "omega_rad_s": 1.35, "duration_s": 20.0},
    {"id": "figure8-0.5", "scenario": "figure8", "omega_rad_s": 0.5, "duration_s": 30.0},
    {"id": "disturbance", "scenario": "disturbance", "duration_s": 15.0},
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="campaign folder (default: a temporary one)")
    args = ap.parse_args()
    laws = [n for n in controller_names() if CONTROLLERS[n].tunable]
    doc = {
        "name": "tuned-sets-tracking",
        "vehicle": "flyart",
        "settings": {"rate_hz": 1000.0, "sensor_delay_s": 0.01, "log_rate_hz": 200.0},
        "controllers": [
            {"name": n, "label": f"{n}-tuned", "gains_file": f"{n}-tuned"} for n in laws
        ],
        "scenarios": [dict(s) for s in SCENARIOS],
    }
    out = Path(args.out or tempfile.mkdtemp(prefix="tuned-sets-"))
    t0, c0 = time.perf_counter(), time.process_time()
    run_campaign(campaign_from_dict(doc, "tuned-sets-tracking"), out, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"{'scenario':14s} {'tuned set':38s} {'status':8s} {'x RMS':>8s} {'y RMS':>8s} "
          f"{'z RMS':>8s} {'offset':>8s}  target")  # fmt: skip
    ok = True
    for s in SCENARIOS:
        for n in laws:
            run = out / "runs" / f"{s['id']}__{n}-tuned"
            m = json.loads((run / "metrics.json").read_text())
            rms = [m["axes"][a]["rms_m"] for a in "xyz"]
            ok &= m["status"] == "ok"
            target, offset = "status ok", math.nan
            if s["id"] == "disturbance":
                offset = final_offset(run / "result.npz")
                if n in INTEGRAL_LAWS:
                    target += f", offset < {OFFSET_TARGET:g} m"
                    ok &= offset < OFFSET_TARGET
            print(f"{s['id']:14s} {n + '-tuned':38s} {m['status']:8s} "
                  + " ".join(f"{v:8.4f}" for v in rms) + f" {offset:8.4f}  {target}")  # fmt: skip
    print(f"\n{'all ok' if ok else 'NOT all ok'}; flown in {wall:.1f} s wall, {cpu:.1f} s CPU "
          f"(this process); runs in {out}")  # fmt: skip
    return 0 if ok else 1


def final_offset(result: Path, window: float = 2.0) -> float:
    """Norm of the mean position error over the last ``window`` seconds of a stored run [m]."""
    with np.load(result) as d:
        t, err = d["t"], d["pos_E"] - d["ref_pos_E"]
    return float(np.linalg.norm(err[t >= t[-1] - window].mean(axis=0)))


if __name__ == "__main__":
    raise SystemExit(main())
