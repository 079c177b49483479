"""Benchmark of the tuners (run by hand; prints medians).

    .venv/bin/python benchmarks/bench_tuning.py [--repeat N] [--repeat-slow M] [--only thesis|sim]
                                                [--profile]

Thesis model (on a 2-core machine): one two-parameter tuning (backstepping, one
attitude axis: a1, a2) in at most 1 s; one three-parameter tuning (integral backstepping:
a1, a2, lambda) in at most 3 s.  Both with the thesis weights, the 0.02 s exact delay,
the default multi-start (Sobol sample + 4 Nelder-Mead runs + polish + tie-break).

Linearised simulated loop (flyart, 1 kHz, 10 ms delay, thesis weights):
linearisation plus margins of one controller (both loops, 7 axes) at most 1 s after
compilation; the H-infinity tune of a 2-parameter loop (backstepping roll: a1, a2) at most
2 s; the 6-parameter geometric tune (kR1, kw1, kR2, kw2, kR3, kw3: roll, pitch, yaw in
turn) at most 20 s. Each is run once first (compilation), then timed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from quadctl.tuning.laws import backstepping_pd, integral_backstepping_pid
from quadctl.tuning.loops import attitude_plant, position_plant
from quadctl.tuning.tuner import TuningProblem, default_grid, tune
from quadctl.tuning.weights import thesis_weights


def _problem(kind: str) -> TuningProblem:
    if kind == "2-param attitude (backstepping a3, a4)":
        ws = thesis_weights("backstepping", "attitude")
        return TuningProblem(attitude_plant(), 0.02, ws, ("a3", "a4"),
                             lambda p: backstepping_pd(*p), ((0.01, 100.0),) * 2,
                             default_grid(ws), seeds=((6.271, 6.271),))  # fmt: skip
    if kind == "2-param position (backstepping a9, a10, unit inner)":
        ws = thesis_weights("backstepping", "position")
        return TuningProblem(position_plant("x"), 0.02, ws, ("a9", "a10"),
                             lambda p: backstepping_pd(*p), ((0.01, 100.0),) * 2,
                             default_grid(ws), seeds=((0.014, 7.88),))  # fmt: skip
    ws = thesis_weights("integral-backstepping", "attitude")
    return TuningProblem(attitude_plant(), 0.02, ws, ("a3", "a4", "lam_theta"),
                         lambda p: integral_backstepping_pid(*p), ((0.01, 100.0),) * 3,
                         default_grid(ws), seeds=((7.3033, 7.3007, 0.010),))  # fmt: skip


KINDS = {
    "2-param attitude (backstepping a3, a4)": 1.0,
    "2-param position (backstepping a9, a10, unit inner)": 1.0,
    "3-param attitude (integral backstepping a3, a4, lam)": 3.0,
}


def _median_time(fn: object, repeat: int) -> tuple[float, float, float, object]:
    """Return the median, min and max wall time [s] of ``repeat`` calls, and more.

    The last item is ``(median CPU time of this process [s], last result)``: the CPU time
    is about what the calls would take on cores of their own.
    """
    times, cpu, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(times), min(times), max(times), (statistics.median(cpu), out)


def sampled_benchmarks(repeat: int, repeat_slow: int) -> None:
    """Time the analysis and the H-infinity tunes of the linearised simulated loop."""
    from quadctl.controllers import get_controller
    from quadctl.sim.config import SimConfig
    from quadctl.tuning.linearise import linearise
    from quadctl.tuning.sampled import analyse_axes, loop_config
    from quadctl.tuning.sampled_tune import tune_sampled_axis, tune_sampled_controller
    from quadctl.vehicle import load_vehicle

    veh, cfg = load_vehicle("flyart"), SimConfig()
    for name in ("backstepping", "geometric"):
        ctrl = get_controller(name)

        def analysis(ctrl: object = ctrl) -> list:
            return [analyse_axes(linearise(ctrl, veh, None, loop_config(cfg, lp)), lp)
                    for lp in ("attitude", "position")]  # fmt: skip

        t0 = time.perf_counter()
        analysis()
        first = time.perf_counter() - t0
        med, lo, hi, (cpu, _) = _median_time(analysis, repeat)
        print(f"linearise + margins, {name}, both loops (7 axes): median {med:.3f} s "
              f"(min {lo:.3f}, max {hi:.3f}; CPU {cpu:.3f} s; first call incl. compilation "
              f"{first:.1f} s) "
              f"target <= 1 s: {'OK' if med <= 1.0 else 'MISSED'}")  # fmt: skip
    bs, geo = get_controller("backstepping"), get_controller("geometric")
    w_bs, w_geo = thesis_weights(bs.name, "attitude"), thesis_weights(geo.name, "attitude")

    def two() -> object:
        return tune_sampled_axis(bs, veh, bs.default_gains(), "roll", ("a1", "a2"), w_bs, cfg)

    def six() -> object:
        axes = ("roll", "pitch", "yaw")
        return tune_sampled_controller(geo, veh, geo.default_gains(), dict.fromkeys(axes, w_geo),
                                       cfg, axes=axes)  # fmt: skip

    for label, fn, target, n in (
        ("H-inf, 2 parameters (backstepping roll: a1, a2)", two, 2.0, repeat),
        ("H-inf, 6 parameters (geometric kR, kw on roll, pitch, yaw)", six, 20.0, repeat_slow),
    ):
        fn()  # warm-up: compilation of the Jacobian
        med, lo, hi, (cpu, r) = _median_time(fn, n)
        rs = r if isinstance(r, list) else [r]
        evals = sum(x.n_evals for x in rs)
        gammas = ", ".join(f"{x.gamma:.3f}" for x in rs)
        print(f"{label}: median {med:.2f} s (min {lo:.2f}, max {hi:.2f}; CPU {cpu:.2f} s; "
              f"{n} runs; {evals} evaluations; gamma {gammas}) target <= "
              f"{target:g} s: {'OK' if med <= target else 'MISSED'}")  # fmt: skip


def profile_two_parameter_tune() -> None:
    """Print where the time of the 2-parameter sampled tune goes (cProfile, after a warm-up)."""
    import cProfile
    import pstats

    from quadctl.controllers import get_controller
    from quadctl.sim.config import SimConfig
    from quadctl.tuning.sampled_tune import tune_sampled_axis
    from quadctl.vehicle import load_vehicle

    veh, bs = load_vehicle("flyart"), get_controller("backstepping")
    ws = thesis_weights(bs.name, "attitude")

    def two() -> object:
        return tune_sampled_axis(bs, veh, bs.default_gains(), "roll", ("a1", "a2"), ws,
                                 SimConfig())  # fmt: skip

    two()
    prof = cProfile.Profile()
    c0 = time.process_time()
    prof.enable()
    r = two()
    prof.disable()
    cpu = time.process_time() - c0
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]

    def cum(path: str, func: str) -> float:
        return sum(v[3] for k, v in stats.items() if k[0].endswith(path) and k[2] == func)

    total = cum("tuning/sampled_tune.py", "tune_sampled_axis")
    parts = {
        "linearise (jitted Jacobian of the period)": cum("tuning/linearise.py", "linearise"),
        "frequency responses (norm grid)": cum("tuning/sampled.py", "_closed_loop_response"),
        "stability (unstable-pole test)": cum("tuning/sampled.py", "unstable_poles"),
        "analyses before/after (margins)": cum("tuning/sampled.py", "analyse_axes"),
    }
    parts["the rest (weights, optimiser, Python)"] = total - sum(parts.values())
    print(f"profile of the 2-parameter tune ({r.n_evals} evaluations; cProfile, "
          f"{total:.2f} s wall, {cpu:.2f} s CPU with the profiler):")  # fmt: skip
    for what, sec in parts.items():
        print(f"  {what:45s} {sec:6.3f} s  {100 * sec / total:5.1f} %  "
              f"{1e3 * sec / r.n_evals:6.2f} ms per evaluation")  # fmt: skip


def main() -> None:
    """Run each tuning ``--repeat`` times and print the median wall time."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--repeat-slow", type=int, default=3, help="runs of the 6-parameter tune")
    ap.add_argument("--only", default=None, help="thesis | sim (default: both)")
    ap.add_argument("--profile", action="store_true", help="where the 2-parameter tune's time goes")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, repeats: {args.repeat}, load average "
          f"{os.getloadavg()[0]:.1f}")  # fmt: skip
    if args.profile:
        profile_two_parameter_tune()
    if args.only != "thesis":
        sampled_benchmarks(args.repeat, args.repeat_slow)
    if args.only == "sim":
        return
    for kind, target in KINDS.items():
        pb = _problem(kind)
        tune(pb)  # warm-up (imports, caches)
        times, evals = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            r = tune(pb)
            times.append(time.perf_counter() - t0)
            evals.append(r.n_evals)
        med = statistics.median(times)
        print(
            f"{kind:55s} median {med:.3f} s (min {min(times):.3f}, max {max(times):.3f}; "
            f"{int(statistics.median(evals))} evals; gamma {r.gamma:.4f}) "
            f"target <= {target:.0f} s: {'OK' if med <= target else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
