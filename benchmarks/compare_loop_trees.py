"""Bit-identity of the closed loop against another quadctl tree, in one process (by hand).

    python benchmarks/compare_loop_trees.py --against OLD/src [--out FILE.json]

``OLD/src`` is the ``src`` folder of another tree (e.g. ``git worktree add /tmp/old COMMIT``);
it is imported next to this tree's ``quadctl`` as ``quadctl_old`` (the helper of
``benchmarks/paired_step.py``). Each case below is flown through the public
``simulate``/``simulate_batch`` of both trees, and every logged array of the two results
(time histories, status, event time, saturation time) is compared byte for byte
(``ndarray.tobytes``: -0.0 and 0.0 differ, NaNs must match). Nominal flights (several laws,
a step disturbance, a slower controller, noise) and perturbed ones (wind with gust and
turbulence, faults, the IMU model, a drawn delay, a per-run controller rate, a model
error, batches over the perturbation and the start). Prints one line per case and exits 1
if any differs.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np
from paired_step import _import_old


def _mods(pkg: str) -> Any:
    names = (
        "sim.api",
        "sim.config",
        "sim.perturbation",
        "references",
        "dynamics.rigid_body",
        "dynamics.wind",
        "dynamics.state",
        "actuators.faults",
        "sensors.sensors",
        "sensors.imu",
        "vehicle",
        "core.pytree",
    )
    return type("M", (), {n.split(".")[-1]: importlib.import_module(f"{pkg}.{n}") for n in names})


def _faults(m: Any) -> Any:
    f = m.faults.no_faults()
    return dataclasses.replace(
        f,
        effectiveness=np.array([0.7, 1.0, 1.0, 1.0]),
        loe_start=np.float64(0.3),
        spike_delay_steps=np.int32(12),
        spike_start=np.float64(0.5),
        spike_end=np.float64(0.7),
    )


def _cases(pkg: str) -> dict[str, Callable[[], Any]]:
    m = _mods(pkg)
    api, Cfg, P = m.api, m.config.SimConfig, m.perturbation.Perturbation
    fig8 = m.references.Figure8(omega=np.float64(0.5))
    hover = m.references.Hover()
    veh = m.vehicle.load_vehicle("flyart")
    cfg = Cfg(duration=1.5, log_dt=1e-3)
    wind = m.wind.make_wind(
        (0.0, 4.0, 0.0), turbulence_w20=4.0, gust_E=(2.0, 0.0, 0.0), gust_start=0.5
    )
    step = m.rigid_body.Disturbance(
        force_E=np.array([0.5, 0.0, 0.0]),
        torque_B=np.array([0.0, 0.02, 0.0]),
        force_B=np.array([0.0, 0.0, -0.3]),
        t_start=np.float64(0.2),
    )
    noise = m.sensors.SensorNoise(
        pos_std=np.float64(0.01),
        vel_std=np.float64(0.02),
        att_std=np.float64(0.002),
        gyro_std=np.float64(0.01),
        gyro_bias_std=np.float64(0.005),
        att_bias_std=np.float64(0.003),
    )
    imu = m.imu.load_sensors("optitrack-imu", 1e-3)
    heavy = dataclasses.replace(veh, mass=veh.mass * np.float64(1.2))
    longer = Cfg(duration=1.5, log_dt=1e-3, max_sensor_delay=0.02)
    x0s = m.pytree.stack_trees(
        [m.state.hover_state(veh, pos_E=np.array([0.1 * i, 0.0, -2.0])) for i in range(4)]
    )

    def sim(ctrl: str, ref: Any = fig8, **kw: Any) -> Any:
        return api.simulate(ctrl, ref, **{"config": cfg, **kw})

    return {
        "nominal geometric figure-8": lambda: sim("geometric"),
        "nominal backstepping figure-8": lambda: sim("backstepping"),
        "nominal pid, step disturbance": lambda: sim("pid", hover, disturbance=step),
        "nominal geometric-pid, control 2 ms": lambda: sim(
            "geometric-pid", config=Cfg(duration=1.5, control_dt=2e-3)
        ),
        "nominal backstepping attitude-only": lambda: sim(
            "backstepping", config=Cfg(duration=1.0, attitude_only=True)
        ),
        "sensor noise (SensorNoise)": lambda: sim("geometric", noise=noise, seed=7),
        "wind, gust and turbulence": lambda: sim("geometric", perturbation=P(wind=wind), seed=3),
        "faults + wind + delay": lambda: sim(
            "geometric",
            config=longer,
            perturbation=P(wind=wind, faults=_faults(m), delay_steps=np.int32(8)),
        ),
        "IMU + wind": lambda: sim("geometric", perturbation=P(sensors=imu, wind=wind), seed=5),
        "drawn delay": lambda: sim(
            "backstepping", config=longer, perturbation=P(delay_steps=np.int32(17))
        ),
        "controller rate (every 4 steps)": lambda: sim(
            "pid", perturbation=P(control_every=np.int32(4))
        ),
        "model error (software knows 1.2 m)": lambda: sim(
            "geometric", vehicle=heavy, perturbation=P(model=veh)
        ),
        "batch over x0 (nominal)": lambda: api.simulate_batch(
            "geometric", hover, batched=("x0",), x0=x0s, config=cfg
        ),
        "batch over perturbation (wind, faults)": lambda: api.simulate_batch(
            "geometric",
            hover,
            batched=("perturbation", "key"),
            x0=m.state.hover_state(veh, pos_E=np.array([0.0, 0.0, -2.0])),
            seed=np.arange(4),
            config=longer,
            perturbation=m.pytree.stack_trees(
                [
                    P(
                        wind=m.wind.make_wind((0.0, s, 0.0), turbulence_w20=s),
                        faults=_faults(m),
                        delay_steps=np.int32(i),
                    )
                    for i, s in enumerate((1.0, 2.0, 3.0, 4.0))
                ]
            ),
        ),
    }


def _arrays(r: Any) -> dict[str, np.ndarray]:
    return {
        f.name: np.asarray(getattr(r, f.name))
        for f in dataclasses.fields(r)
        if isinstance(getattr(r, f.name), np.ndarray)
    }


def main() -> None:
    """Fly every case with both trees and compare their logs byte for byte."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", required=True, help="src folder of the other tree")
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--only", default="", help="fly only the cases whose name contains this")
    a = ap.parse_args()
    _import_old(Path(a.against).resolve())
    old, new = _cases("quadctl_old"), _cases("quadctl")
    rows, bad = [], 0
    for name in (n for n in new if a.only in n):
        ro, rn = _arrays(old[name]()), _arrays(new[name]())
        differ = [k for k in rn if k not in ro or ro[k].tobytes() != rn[k].tobytes()]
        worst = max(
            (float(np.nanmax(np.abs(ro[k] - rn[k]))) for k in differ if k in ro), default=0.0
        )
        rows.append({"case": name, "fields": len(rn), "differing": differ, "max_abs_diff": worst})
        bad += bool(differ)
        verdict = "bit-identical" if not differ else f"DIFFERS in {differ} (max {worst:.2e})"
        print(f"{name:45s} {len(rn):3d} arrays  {verdict}", flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps({"against": a.against, "cases": rows}, indent=1) + "\n")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
