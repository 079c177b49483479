"""Monte Carlo throughput (run by hand): flights/s, vehicle-steps/s and the 10,000-flight target.

    python benchmarks/bench_montecarlo.py             # N = 100, 1000, 10000: local and Ray-local
    python benchmarks/bench_montecarlo.py --target    # 10,000 ten-second flights, target <= 60 s
    python benchmarks/bench_montecarlo.py --target --scenario hover --controller geometric-pid

Flights of one controller (default ``geometric``) on flyart, RK4 and controller at 1 kHz,
drawn mass, inertia, motor lag and sensor delay, flown by
:func:`quadctl.campaigns.montecarlo.fly_batch` (one ``simulate_batch`` call per batch:
split over the host devices, each flying its share in chunks of ``DEFAULT_CHUNK``), in three
settings whose differences are the cost per step of each perturbation: ``nominal`` (no
wind, no sensor model), ``wind`` (steady wind 0-10 m/s + Dryden turbulence + drag),
``wind+noise`` (plus the IMU/motion-capture model ``optitrack-imu``). Every measurement
flies a warm-up round of other draws first (compilation, or loading it from the
persistent cache), timed apart; then the N flights are timed as a whole: wall clock and
this process's CPU time (all its threads; on an otherwise idle machine with two cores the
wall time approaches CPU / 2). Ray-local: two local actors, one batch each at a time (their
CPU time is not this process's and is not shown).

The default scan flies 1 s flights (flights/s scale with the flight length; vehicle-steps/s
do not) so that it runs in a few minutes; ``--target`` flies the target case, 10,000
ten-second flights of one controller in batches of 2,000, with and without wind + noise,
and prints each time against the 60 s target. The machine's core count and load averages
are printed with every line: on a shared machine the figures are what this process got.
"""

from __future__ import annotations

import argparse
import os
import time

TARGET_S = 60.0
"""The target: 10,000 ten-second flights of one controller on the 2-core machine [s]."""


def _spec(setting: str, controller: str, scenario: str, batch: int, duration: float):
    """Return a one-controller campaign with a ``[montecarlo]`` section for ``setting``."""
    from quadctl.campaigns.robustness_spec import MAX_FLIGHTS
    from quadctl.campaigns.spec import campaign_from_dict

    mc = {
        "flights": MAX_FLIGHTS,
        "batch": batch,
        "seed": 1,
        "log_rate_hz": 50.0,
        "max_sensor_delay_s": 0.02,
        "wind": {"turbulence": setting != "nominal"},
        "uncertainty": {
            "mass": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
            "inertia": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
            "motor_time_constant": {"dist": "uniform", "low": -0.3, "high": 0.3, "relative": True},
            "sensor_delay": {"dist": "uniform", "low": 0.005, "high": 0.02},
        },
    }
    sc = {"id": "bench", "scenario": scenario, "duration_s": duration}
    if scenario == "figure8":
        sc["omega_rad_s"] = 0.5
    if setting != "nominal":
        mc["uncertainty"]["wind_speed"] = {"dist": "uniform", "low": 0.0, "high": 10.0}
        mc["uncertainty"]["wind_direction"] = {"dist": "uniform", "low": 0.0, "high": 360.0}
    if setting == "wind+noise":
        mc["sensors"] = "optitrack-imu"
    doc = {
        "name": f"bench-{setting.replace('+', '-')}",
        "controllers": [{"name": controller}],
        "scenarios": [sc],
        "montecarlo": mc,
    }
    return campaign_from_dict(doc, "bench")


def measure(
    setting: str,
    controller: str,
    scenario: str,
    n: int,
    batch: int,
    duration: float,
    runner=None,
    workers: int = 1,
) -> dict:
    """Fly ``n`` flights in batches of ``batch`` after a warm-up round; return the figures.

    Local (``runner`` None): one batch at a time in this process. Ray: ``workers`` batches
    at a time, one per actor.
    """
    from quadctl.campaigns.montecarlo import fly_batch

    spec = _spec(setting, controller, scenario, batch, duration)
    label = spec.controllers[0].label
    per_round = 1 if runner is None else workers

    def fly(batches):
        if runner is None:
            return [fly_batch(spec, label, b) for b in batches]
        return runner(spec, label, batches)

    warm = [list(range(n + k * batch, n + (k + 1) * batch)) for k in range(per_round)]
    t0 = time.perf_counter()
    fly(warm)  # draws n, n+1, ...: not among the timed ones
    warmup = time.perf_counter() - t0
    batches = [list(range(i, min(i + batch, n))) for i in range(0, n, batch)]
    rounds = [batches[i : i + per_round] for i in range(0, len(batches), per_round)]
    load0 = os.getloadavg()[0]
    w0, c0 = time.perf_counter(), time.process_time()
    flown = sum(len(b) for r in rounds for b in fly(r))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    assert flown == n
    return {
        "setting": setting,
        "backend": "local" if runner is None else f"ray-local ({workers} actors)",
        "n": n,
        "batch": batch,
        "wall_s": wall,
        "cpu_s": None if runner is not None else cpu,
        "flights_per_s": n / wall,
        "steps_per_s": n * duration / spec.dt / wall,
        "warmup_s": warmup,
        "load": (load0, os.getloadavg()[0]),
    }


def _row(m: dict, target: float | None = None) -> str:
    cpu = "-" if m["cpu_s"] is None else f"{m['cpu_s']:.1f}"
    verdict = ""
    if target is not None:
        verdict = f" | {'met' if m['wall_s'] <= target else 'NOT met'} (<= {target:g} s)"
    return (
        f"| {m['setting']} | {m['backend']} | {m['n']} | {m['batch']} | {m['wall_s']:.1f} | {cpu} "
        f"| {m['flights_per_s']:.1f} | {m['steps_per_s']:.3g} | {m['warmup_s']:.0f} "
        f"| {m['load'][0]:.1f}-{m['load'][1]:.1f}{verdict} |"
    )


HEADER = (
    "| setting | backend | N | batch | wall [s] | CPU [s] | flights/s | vehicle-steps/s "
    "| warm-up [s] | load (1 min) |"
)


def main() -> None:
    """Run the scan (default) or the 10,000-flight target and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", action="store_true", help="10,000 ten-second flights vs 60 s")
    ap.add_argument("--controller", default="geometric")
    ap.add_argument("--scenario", default="figure8", choices=["figure8", "hover"])
    ap.add_argument("--n", type=int, nargs="+", default=None, help="flights (scan: 100 1000 10000)")
    ap.add_argument("--duration", type=float, default=None, help="flight length [s] (1; target 10)")
    ap.add_argument("--batch", type=int, default=None, help="flights per call (1000; target 2000)")
    ap.add_argument(
        "--settings", nargs="+", default=None, choices=["nominal", "wind", "wind+noise"]
    )
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray-local rows")
    a = ap.parse_args()
    import jax

    import quadctl  # noqa: F401  (XLA flags: one host device per core)

    if a.target:
        ns, duration, batch = a.n or [10_000], a.duration or 10.0, a.batch or 2000
        settings = a.settings or ["nominal", "wind+noise"]
    else:
        ns, duration, batch = a.n or [100, 1000, 10_000], a.duration or 1.0, a.batch or 1000
        settings = a.settings or ["nominal", "wind", "wind+noise"]
    print(
        f"Monte Carlo throughput: {a.controller}, {a.scenario}, {duration:g} s flights at 1 kHz, "
        f"{os.cpu_count()} cores, {len(jax.local_devices())} host devices, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    print(HEADER)
    print("|" + "---|" * 10)
    rows = []
    for setting in settings:
        for n in ns:
            m = measure(setting, a.controller, a.scenario, n, min(batch, n), duration)
            rows.append(m)
            print(_row(m, TARGET_S if a.target else None), flush=True)
    if not a.target and not a.no_ray:
        try:
            from quadctl.campaigns.montecarlo_ray import ray_runner

            runner = ray_runner(workers=2)
        except Exception as exc:  # the optional extra is absent: say so
            print(f"(Ray-local rows skipped: {exc})")
        else:
            for setting in ("nominal", "wind+noise"):
                if setting not in settings:
                    continue
                for n in ns:
                    m = measure(
                        setting, a.controller, a.scenario, n, min(batch, n), duration, runner, 2
                    )
                    print(_row(m), flush=True)
    local = {(m["setting"], m["n"]): m["steps_per_s"] for m in rows}
    n_max = max(ns)
    if ("nominal", n_max) in local:
        base = local[("nominal", n_max)]
        costs = [f"{s} {base / local[(s, n_max)]:.2f}x" for s in settings if (s, n_max) in local]
        print(f"cost per step against nominal (local, N = {n_max}): " + ", ".join(costs))


if __name__ == "__main__":
    main()
