"""The DiffTune benchmark (Cheng et al., IEEE T-RO 2024) with quadctl's trajectory tuner.

    .venv/bin/python benchmarks/bench_difftune.py [--steps 10] [--lr 0.3] [--mode forward]

Set-up (docs/tuning.md): Lee's geometric controller (``geometric``) on the ``lee2010``
vehicle (m = 4.34 kg, J = diag(0.082, 0.0845, 0.1377) kg m^2; rotor and motor values
assumed), initial gains k_x = 16, k_v = 5.6, k_R = 8.81, k_Omega = 2.54 on every axis (12
gains tuned, as DiffTune's 12-dimensional parameter space), the circle
x_d = (2(1 - cos t), 2 sin t, 0.1 sin t) m over 10 s (2 m up), started at rest at its first
point, the simulator's defaults otherwise (1 kHz RK4, 10 ms sensor delay, motor lag).
Target: position RMS at least 3.5x lower after at most 10 gradient steps, in at most 60 s,
with phase margin >= 30 deg and gain margin >= 6 dB on the linearised loop kept.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from quadctl.runtime.xla_flags import enable_fast_cpu_loops

enable_fast_cpu_loops(host_devices=2)

import numpy as np  # noqa: E402

from quadctl.controllers import get_controller  # noqa: E402
from quadctl.dynamics.state import hover_state  # noqa: E402
from quadctl.references import Circle  # noqa: E402
from quadctl.sim.config import SimConfig  # noqa: E402
from quadctl.tuning.trajectory import (  # noqa: E402
    DIFFTUNE_INITIAL_GAINS as INITIAL,
    MarginLimits,
    TrajectoryCase,
    tune_trajectory,
)
from quadctl.vehicle import load_vehicle  # noqa: E402

NAMES = ("kx", "ky", "kz", "kvx", "kvy", "kvz", "kR1", "kR2", "kR3", "kw1", "kw2", "kw3")
TARGET_RATIO, TARGET_STEPS, TARGET_SECONDS = 3.5, 10, 60.0


def initial_gains() -> object:
    """Geometric gains of the benchmark: ``INITIAL`` on every axis, the rest the preset's."""
    g = get_controller("geometric").default_gains()
    return dataclasses.replace(g, **{k: np.float64(v) for k, v in INITIAL.items()})


def case(duration: float = 10.0, delay: float = 0.01) -> TrajectoryCase:
    """Return the circle, flown from rest at its first point (2 m above the ground)."""
    veh = load_vehicle("lee2010")
    ref = Circle()
    x0 = hover_state(veh, pos_E=np.array([0.0, 0.0, -2.0]))
    return TrajectoryCase("circle", ref, SimConfig(duration=duration, sensor_delay=delay), x0=x0)


def main() -> None:
    """Run the benchmark once and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=TARGET_STEPS)
    ap.add_argument("--lr", type=float, default=0.3)
    ap.add_argument("--mode", default="forward")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--delay", type=float, default=0.01, help="sensor delay [s]")
    ap.add_argument("--pm", type=float, default=30.0, help="phase margin limit [deg]")
    ap.add_argument("--gm", type=float, default=6.0, help="gain margin limit [dB]")
    ap.add_argument("--plot", default=None, metavar="PNG", help="write the flights before/after")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")
    t0, c0 = time.perf_counter(), time.process_time()
    r = tune_trajectory(
        "geometric",
        "lee2010",
        initial_gains(),
        NAMES,
        [case(args.duration, args.delay)],
        steps=args.steps,
        learning_rate=args.lr,
        mode=args.mode,
        limits=MarginLimits(args.pm, args.gm),
    )
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    for k, h in enumerate(r.history):
        print(f"step {k:2d}: J {h.loss:.4f}, RMS {h.rms[0]:.4f} m, {h.margins}; {h.note}")
    before, after = r.rms_before["circle"], r.rms_after["circle"]
    ratio = before / after
    print(
        f"position RMS {before:.4f} m -> {after:.4f} m: {ratio:.2f}x lower "
        f"(target >= {TARGET_RATIO}x: {'OK' if ratio >= TARGET_RATIO else 'MISSED'})"
    )
    print(f"margins before: {r.margins_before.summary()}")
    print(f"margins after:  {r.margins_after.summary()}")
    print(f"{r.n_gradients} gradient evaluations, {len(r.history)} steps; wall {wall:.1f} s, "
          f"CPU {cpu:.1f} s "
          f"(first evaluation incl. compilation {r.seconds_compile:.1f} s; target <= "
          f"{TARGET_SECONDS:.0f} s: {'OK' if wall <= TARGET_SECONDS else 'MISSED'})")  # fmt: skip
    print(f"time in flights and gradients {r.seconds_flights:.1f} s, in linearisations and "
          f"margins {r.seconds_margins:.1f} s")  # fmt: skip
    print("tuned: " + ", ".join(f"{k} {v:.3g}" for k, v in r.params.items()))
    if args.plot:
        plot(r, case(args.duration, args.delay), args.plot)


def plot(r: object, c: TrajectoryCase, path: str) -> None:
    """Fly the case with the starting and the tuned gains (``simulate``) and plot both."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quadctl import simulate

    fig, (ax_xy, ax_e, ax_w) = plt.subplots(1, 3, figsize=(15, 4.5))
    for label, gains in (("initial", initial_gains()), ("tuned", r.gains)):
        f = simulate("geometric", c.reference, vehicle="lee2010", gains=gains, x0=c.x0,
                     config=c.config)  # fmt: skip
        err = np.linalg.norm(f.pos_E - f.ref_pos_E, axis=1)
        ax_xy.plot(f.pos_E[:, 1], f.pos_E[:, 0], label=f"{label} ({f.status_name})")
        ax_e.plot(f.t, err, label=f"{label}: RMS {np.sqrt(np.mean(err**2)):.3f} m")
        if label == "tuned":
            ax_w.plot(f.t, f.rotor_speed, lw=0.6)
    ax_xy.plot(f.ref_pos_E[:, 1], f.ref_pos_E[:, 0], "k--", lw=0.8, label="reference")
    ax_xy.set_xlabel("y (East) [m]")
    ax_xy.set_ylabel("x (North) [m]")
    ax_xy.set_aspect("equal")
    ax_xy.legend()
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel("|x - x_d| [m]")
    ax_e.legend()
    ax_w.set_xlabel("t [s]")
    ax_w.set_ylabel("rotor speeds, tuned [rad/s]")
    fig.suptitle("DiffTune circle, geometric on lee2010: initial vs tuned gains")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
