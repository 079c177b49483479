"""Paired A/B of the per-vehicle step against another quadctl tree, in one process (by hand).

    python benchmarks/paired_step.py --against OLD/src [--controllers geometric,pid]
        [--repeats 15] [--batch 10000 --precision float32 --chunk 250]

``OLD/src`` is the ``src`` folder of another tree (e.g. ``git archive COMMIT src | tar -x
-C OLD``); it is copied to a temporary folder as the package ``quadctl_old`` and imported
next to this tree's ``quadctl``. For each controller (its shipped gains, ``flyart``) the
20 s figure-8 (``Figure8(omega=0.5)``, the compiled rollout, 1 kHz RK4, 10 ms delay, log
100 Hz) is flown by both trees: the largest position difference is printed (equal to
round-off: 1e-12 m), beside what the same flight does with its start moved by 1e-15 m (a
flight that saturates its rotors amplifies round-off; the two then agree), then both are
timed alternately, ``--repeats`` pairs, and the median of the paired ratios old/new (> 1:
this tree is faster) is printed in wall and CPU time (``time.process_time``). ``--batch N``
adds the batched step the way ``benchmarks/bench_batch_layout.py`` flies it (hover from
random starts, 0.2 s, log 10 Hz, ``--chunk`` vehicles per device at a time, every host
device).
"""

from __future__ import annotations

import argparse
import atexit
import dataclasses
import importlib
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import quadctl  # noqa: F401  (the XLA:CPU setting before JAX starts)


def _import_old(src: Path) -> object:
    """Copy ``src/quadctl`` to a temporary folder as ``quadctl_old`` and import it."""
    tmp = Path(tempfile.mkdtemp(prefix="quadctl_old_"))
    atexit.register(shutil.rmtree, tmp, ignore_errors=True)  # the copy goes with the process
    dst = tmp / "quadctl_old"
    shutil.copytree(src / "quadctl", dst, ignore=shutil.ignore_patterns("__pycache__"))
    pattern = re.compile(r"\bquadctl(?=[.\s])")
    for path in dst.rglob("*.py"):
        text = path.read_text()
        path.write_text(pattern.sub("quadctl_old", text))
    sys.path.insert(0, str(tmp))
    return importlib.import_module("quadctl_old")


_MODULES = (
    "controllers",
    "sim.api",
    "sim.config",
    "references",
    "dynamics.rigid_body",
    "sensors.sensors",
    "vehicle",
    "dynamics.state",
)


def _modules(pkg: str) -> list[object]:
    """Return the modules ``_MODULES`` of ``pkg`` (``quadctl`` or ``quadctl_old``), in order."""
    return [importlib.import_module(f"{pkg}.{m}") for m in _MODULES]


def _call_args(pkg: str, args: tuple) -> tuple:
    """Return the rollout's arguments in ``pkg``'s form: one ``FlightInputs``, or positional."""
    loop = importlib.import_module(f"{pkg}.sim.loop")
    return (loop.FlightInputs(*args),) if hasattr(loop, "FlightInputs") else tuple(args)


def _single(pkg: str, name: str) -> tuple[object, tuple]:
    """Return the compiled 20 s figure-8 rollout of controller ``name`` in package ``pkg``."""
    ctrls, api, cfg_mod, refs, rb, sens, veh_mod, _ = _modules(pkg)
    ctrl = ctrls.get_controller(name)
    veh = veh_mod.load_vehicle("flyart")
    ref = refs.Figure8(omega=np.float64(0.5))
    args = api._as_f64(
        (
            api._flying_start(veh, ref),
            veh,
            ctrl.default_gains(),
            ref,
            rb.no_disturbance(),
            sens.SensorNoise(),
        )
    )
    cfg = cfg_mod.SimConfig(duration=20.0, log_dt=0.01)
    return api.compiled_rollout(ctrl, cfg, False), _call_args(pkg, args + (jax.random.PRNGKey(0),))


def _batch(pkg: str, n: int, precision: str, chunk: int) -> tuple[object, tuple]:
    """Return the batched hover rollout of ``bench_batch_layout.py`` in package ``pkg``."""
    ctrls, api, cfg_mod, refs, rb, sens, veh_mod, st = _modules(pkg)
    dtype = np.float64 if precision == "float64" else np.float32
    v = veh_mod.load_vehicle("flyart")
    rng = np.random.default_rng(0)
    x0 = jax.vmap(lambda p: st.hover_state(v, pos_E=p))(
        jnp.asarray(rng.uniform(-1, 1, (n, 3)) + np.array([0, 0, -3.0]))
    )
    ctrl = ctrls.get_controller("geometric")
    cfg = cfg_mod.SimConfig(duration=0.2, log_dt=0.1, precision=precision)
    args = api._as_float(
        (x0, v, ctrl.default_gains(), refs.Hover(), rb.no_disturbance(), sens.SensorNoise()), dtype
    ) + (jax.random.PRNGKey(0), None)
    per_device, devices = api.batch_layout(n, chunk)
    call = _call_args(pkg, args)
    if len(call) == 1:  # one FlightInputs record
        placed = (api._shard_batch(call[0], ("x0",), devices),)
    else:
        placed = api._shard_batch(call, ("x0",), devices)
    return api.compiled_rollout(ctrl, cfg, False, ("x0",), per_device, devices), placed


def _paired(fns: dict[str, tuple[object, tuple]], repeats: int) -> dict[str, np.ndarray]:
    """Alternate calls; (repeats, 2) arrays of wall and CPU seconds per tree."""
    out: dict[str, list[tuple[float, float]]] = {k: [] for k in fns}
    for fn, args in fns.values():
        jax.block_until_ready(fn(*args))
    for _ in range(repeats):
        for k, (fn, args) in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            jax.block_until_ready(fn(*args))
            out[k].append((time.perf_counter() - t0, time.process_time() - c0))
    return {k: np.array(v) for k, v in out.items()}


def main() -> None:
    """Run the comparisons and print one Markdown table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", required=True, help="src folder of the other tree")
    ap.add_argument("--controllers", default="geometric,geometric-pid")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--batch", type=int, default=0, help="N vehicles (0: no batch row)")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--chunk", type=int, default=250)
    a = ap.parse_args()
    _import_old(Path(a.against).resolve())
    rows = []
    with jax.enable_x64(True):
        for name in a.controllers.split(","):
            fns = {"old": _single("quadctl_old", name), "new": _single("quadctl", name)}
            logs = {k: fn(*args)[1] for k, (fn, args) in fns.items()}
            diff = float(
                np.max(np.abs(np.asarray(logs["old"].x.pos_E) - np.asarray(logs["new"].x.pos_E)))
            )
            # the flight's own sensitivity: this tree, the start moved by 1e-15 m
            fn, args = fns["new"]
            one_record = len(args) == 1
            x0 = args[0].x0 if one_record else args[0]
            moved = dataclasses.replace(x0, pos_E=np.asarray(x0.pos_E) + np.array([1e-15, 0, 0]))
            moved_args = (
                (dataclasses.replace(args[0], x0=moved),) if one_record else (moved,) + args[1:]
            )
            own = float(
                np.max(np.abs(np.asarray(fn(*moved_args)[1].x.pos_E) - logs["new"].x.pos_E))
            )
            t = _paired(fns, a.repeats)
            rows.append((f"{name}, 20 s figure-8, one vehicle", diff, own, t, 20_000))
    if a.batch:
        with jax.enable_x64(a.precision == "float64"):
            fns = {
                k: _batch(pkg, a.batch, a.precision, a.chunk)
                for k, pkg in (("old", "quadctl_old"), ("new", "quadctl"))
            }
            logs = {k: fn(*args)[1] for k, (fn, args) in fns.items()}
            diff = float(
                np.max(np.abs(np.asarray(logs["old"].x.pos_E) - np.asarray(logs["new"].x.pos_E)))
            )
            t = _paired(fns, max(3, a.repeats // 5))
            rows.append(
                (
                    f"geometric, N = {a.batch} {a.precision}, chunk {a.chunk}",
                    diff,
                    float("nan"),
                    t,
                    a.batch * 200,
                )
            )
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores, jax {jax.__version__}, "
        f"{jax.device_count()} device(s), against {a.against}"
    )
    print(
        "| run | max position difference old/new [m] | the same flight, start moved by 1e-15 m "
        "[m] | old CPU [µs/step] | new CPU [µs/step] | old/new wall | old/new CPU |\n"
        "|---|---|---|---|---|---|---|"
    )
    for name, diff, own, t, steps in rows:
        o, n = t["old"], t["new"]
        print(
            f"| {name} | {diff:.1e} | {own:.1e} | {np.median(o[:, 1]) / steps * 1e6:.3f} "
            f"| {np.median(n[:, 1]) / steps * 1e6:.3f} | {np.median(o[:, 0] / n[:, 0]):.3f} "
            f"| {np.median(o[:, 1] / n[:, 1]):.3f} |"
        )


if __name__ == "__main__":
    main()
