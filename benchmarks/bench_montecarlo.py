"""Monte Carlo throughput (run by hand): flights/s and vehicle-steps/s.

    python benchmarks/bench_montecarlo.py                     # N = 100, 1000, 10000
    python benchmarks/bench_montecarlo.py --n 100 1000 --batch 500 --controller geometric-pid
    python benchmarks/bench_montecarlo.py --ray               # also through 2 local Ray actors

Ten-second figure-8 flights (0.5 rad/s) of one controller on flyart, RK4 and controller at
1 kHz, drawn mass/inertia/motor lag/delay, in three settings that show the cost of each
perturbation per step: ``nominal`` (no wind, no sensor model), ``wind`` (steady wind +
Dryden turbulence + drag), ``wind+noise`` (plus the IMU/motion-capture model). Batches are
flown with :func:`quadctl.campaigns.montecarlo.fly_batch` (sharded over the host
devices). The first batch of each setting (compilation) is timed apart; throughput is the
median over the remaining batches, scaled to N. Prints one JSON line per measurement, with
the machine's CPU count and load average (the numbers mean little on a loaded machine).
"""

from __future__ import annotations

import argparse
import json
import os
import time


def _spec(setting: str, controller: str, batch: int, duration: float):
    from quadctl.campaigns.montecarlo import mc_spec_from_dict

    d = {
        "name": f"bench-{setting}",
        "scenario": "figure8",
        "omega": 0.5,
        "duration": duration,
        "log_dt": 0.05,
        "flights": 10**9,
        "batch": batch,
        "seed": 1,
        "max_sensor_delay": 0.02,
        "wind": {"turbulence": setting != "nominal"},
        "uncertainty": {
            "mass": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
            "inertia": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
            "motor_time_constant": {"dist": "uniform", "low": -0.3, "high": 0.3, "relative": True},
            "sensor_delay": {"dist": "uniform", "low": 0.005, "high": 0.02},
        },
        "controllers": [{"name": controller}],
    }
    if setting != "nominal":
        d["uncertainty"]["wind_speed"] = {"dist": "uniform", "low": 0.0, "high": 10.0}
    if setting == "wind+noise":
        d["sensors"] = "optitrack-imu"
    return mc_spec_from_dict(d, "bench")


def measure(
    setting: str, controller: str, n: int, batch: int, duration: float, runner=None
) -> dict:
    """Fly ``n`` flights in batches of ``batch``; time the first batch apart."""
    from quadctl.campaigns.montecarlo import fly_batch

    spec = _spec(setting, controller, batch, duration)
    entry = spec.controllers[0]
    batches = [list(range(i, min(i + batch, n + batch))) for i in range(0, n + batch, batch)]
    t0 = time.perf_counter()
    fly = (
        (lambda b: fly_batch(spec, entry, b))
        if runner is None
        else (lambda b: runner(spec, entry, [b])[0])
    )
    fly(batches[0])
    first = time.perf_counter() - t0
    times = []
    for b in batches[1:]:
        t = time.perf_counter()
        fly(b)
        times.append(time.perf_counter() - t)
    per_batch = sorted(times)[len(times) // 2]
    total = per_batch * n / batch
    steps = n * duration / 1e-3
    return {
        "setting": setting,
        "controller": controller,
        "n": n,
        "batch": batch,
        "duration_s": duration,
        "first_batch_s": round(first, 2),
        "median_batch_s": round(per_batch, 3),
        "time_for_n_s": round(total, 2),
        "flights_per_s": round(n / total, 1),
        "vehicle_steps_per_s": round(steps / total),
        "backend": "local" if runner is None else "ray",
        "cpus": os.cpu_count(),
        "load": os.getloadavg()[0],
    }


def main() -> None:
    """Run the measurements and print JSON lines."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[100, 1000, 10000])
    ap.add_argument("--batch", type=int, default=500)
    ap.add_argument("--controller", default="geometric-pid")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--settings", nargs="+", default=["nominal", "wind", "wind+noise"])
    ap.add_argument("--ray", action="store_true", help="also through 2 local Ray actors")
    a = ap.parse_args()
    import quadctl  # noqa: F401  (XLA flags: host devices)

    for setting in a.settings:
        for n in a.n:
            print(
                json.dumps(measure(setting, a.controller, n, min(a.batch, n), a.duration)),
                flush=True,
            )
    if a.ray:
        from quadctl.campaigns.montecarlo_ray import ray_runner

        runner = ray_runner(workers=2)
        for n in a.n:
            print(
                json.dumps(measure("wind", a.controller, n, min(a.batch, n), a.duration, runner)),
                flush=True,
            )


if __name__ == "__main__":
    main()
