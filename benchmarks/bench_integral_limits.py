"""Steady errors and overshoots of the laws with integral action (docs/design.md figures).

Steady position error [cm] (mean over the last 2 s of 60 s of hover at 2 m) against a
vehicle 20 % heavier than its model, rotor 1 at 90 % thrust and a steady 10 m/s North wind
(drag on); the overshoot of a 60 deg pitch step [%] and the roll past level recovering from
the 150 deg upset [deg]. Tuned sets (the default gains); the integral-backstepping family
with lam_x = lam_y = lam_z = 1 (its sets have no position integrator). Run it on any
checkout: ``PYTHONPATH=src python benchmarks/bench_integral_limits.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import quadctl
from quadctl.actuators.faults import no_faults
from quadctl.controllers.gain_presets import resolve_gains_path
from quadctl.controllers.gains import load_gains
from quadctl.core.pytree import stack_trees
from quadctl.dynamics.wind import make_wind
from quadctl.sim.metrics import scenario_metrics
from quadctl.sim.perturbation import Perturbation
from quadctl.sim.scenarios import build_scenario

LAWS = ("pid", "geometric-pid", "integral-backstepping", "coupled-integral-backstepping")
HOLD = np.array([0.0, 0.0, -2.0])


def gains_of(law: str):
    g = load_gains(law, resolve_gains_path(f"{law}-tuned"))
    if hasattr(g, "lam_x"):
        g = dataclasses.replace(g, **{k: np.float64(1.0) for k in ("lam_x", "lam_y", "lam_z")})
    return g


def steady(law: str, v, duration: float = 60.0) -> np.ndarray:
    heavy = dataclasses.replace(v, mass=np.float64(1.2 * float(v.mass)))
    weak = dataclasses.replace(
        no_faults(), effectiveness=np.array([0.9, 1.0, 1.0, 1.0]), loe_start=np.float64(0.0)
    )
    calm, wind = make_wind((0.0, 0.0, 0.0)), make_wind((10.0, 0.0, 0.0))
    perts = [
        Perturbation(wind=calm, faults=no_faults(), model=v),
        Perturbation(wind=calm, faults=weak, model=v),
        Perturbation(wind=wind, faults=no_faults(), model=v),
    ]
    r = quadctl.simulate_batch(
        law,
        quadctl.Hover(pos_E=HOLD),
        vehicle=stack_trees([heavy, v, v]),
        gains=gains_of(law),
        x0=stack_trees([quadctl.hover_state(v, pos_E=HOLD)] * 3),
        batched=("vehicle", "perturbation", "x0"),
        perturbation=stack_trees(perts),
        config=quadctl.SimConfig(duration=duration, log_dt=0.05),
    )
    t = np.asarray(r.t)
    e = np.linalg.norm(np.asarray(r.pos_E) - np.asarray(r.ref_pos_E), axis=-1)
    return e[:, t >= t[-1] - 2.0].mean(axis=1)


def overshoots(law: str, v) -> tuple[float, float]:
    g = gains_of(law)
    sc = build_scenario("pitch-step", v, amplitude_deg=60.0)
    r = quadctl.simulate(
        law, sc.reference, config=quadctl.SimConfig(duration=sc.duration, attitude_only=True),
        gains=g,
    )  # fmt: skip
    step = scenario_metrics(r, sc)["axes"]["pitch"]["overshoot_pct"]
    sc = build_scenario("upset", v)
    r = quadctl.simulate(
        law, sc.reference, x0=sc.x0, config=quadctl.SimConfig(duration=sc.duration), gains=g
    )
    roll = np.degrees(np.asarray(r.euler))[:, 0]
    side = np.sign(roll[0])
    k = int(np.argmax(side * roll <= 0.0))
    return float(step), float(np.max(-side * roll[k:]))


def main() -> None:
    v = quadctl.load_vehicle("flyart")
    print(f"{'law':32s}{'mass+20%':>10s}{'weak rotor':>12s}{'wind 10':>10s}"
          f"{'60deg OS%':>11s}{'upset deg':>11s}")  # fmt: skip
    for law in LAWS:
        e = 100.0 * steady(law, v)
        step, upset = overshoots(law, v)
        print(f"{law:32s}{e[0]:10.3f}{e[1]:12.3f}{e[2]:10.3f}{step:11.2f}{upset:11.2f}")


if __name__ == "__main__":
    main()
