"""Batch layout and precision at large N (run by hand), one process.

    python benchmarks/bench_batch_layout.py N PRECISION LAYOUTS [ROUNDS]
    python benchmarks/bench_batch_layout.py 10000 float32 vmap-of-scan:250,250,vehicles-last:250 3

Geometric law (Table 3.8) on ``flyart``, hover from random starts, 0.2 s at 1 kHz, log
10 Hz, flown the way :func:`quadctl.sim.api.simulate_batch` flies it (the batch split over
the host devices, ``QUADCTL_HOST_DEVICES``, default one per core). ``LAYOUTS``: a comma list
of ``LAYOUT:CHUNK`` or ``CHUNK`` (``LAYOUT`` one of :data:`quadctl.sim.api.BATCH_LAYOUTS`,
default the first, what ``simulate_batch`` flies; ``CHUNK`` vehicles per device flown at a
time, 0: all at once). Rounds alternate over the layouts; prints per layout the time to
trace and lower the rollout, the first call (compile included), vehicle-steps/s (median
over rounds), CPU time per vehicle-step (all threads) and the ratio to the first layout,
paired per round.
"""

import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from quadctl.controllers import get_controller
from quadctl.dynamics.rigid_body import no_disturbance
from quadctl.dynamics.state import hover_state
from quadctl.references import Hover
from quadctl.sensors.sensors import SensorNoise
from quadctl.sim.api import (
    BATCH_LAYOUTS,
    _as_float,
    _shard_batch,
    batch_layout,
    compiled_rollout,
)
from quadctl.sim.config import SimConfig
from quadctl.sim.loop import FlightInputs
from quadctl.vehicle import load_vehicle

N = int(sys.argv[1])
prec = sys.argv[2]
layouts = []
for item in sys.argv[3].split(","):
    name, _, c = item.rpartition(":")
    layouts.append((name or BATCH_LAYOUTS[0], int(c)))
rounds = int(sys.argv[4]) if len(sys.argv) > 4 else 3
x64 = prec == "float64"
jax.config.update("jax_enable_x64", x64)
dtype = np.float64 if x64 else np.float32
v = load_vehicle("flyart")
rng = np.random.default_rng(0)
x0 = jax.vmap(lambda p: hover_state(v, pos_E=p))(
    jnp.asarray(rng.uniform(-1, 1, (N, 3)) + np.array([0, 0, -3.0]))
)
ctrl = get_controller("geometric")
cfg = SimConfig(duration=0.2, log_dt=0.1, precision=prec)
steps = N * round(cfg.duration / cfg.dt)
args = _as_float((x0, v, ctrl.default_gains(), Hover(), no_disturbance(), SensorNoise()), dtype)
args = FlightInputs(*args, jax.random.PRNGKey(0), None)
print(f"{jax.device_count()} devices, {steps:.3g} vehicle-steps a call", flush=True)
fns = {}
for lay in layouts:
    name, c = lay
    chunk, devices = batch_layout(N, c)
    placed = (_shard_batch(args, ("x0",), devices),)
    fn = compiled_rollout(ctrl, cfg, False, ("x0",), chunk, devices, name)
    t0 = time.perf_counter()
    fn.lower(*placed)
    trace = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*placed))
    first = time.perf_counter() - t0
    print(
        f"{name}:{c} (per device {chunk}, devices {devices}): trace+lower {trace:.2f} s, "
        f"first call {first:.1f} s",
        flush=True,
    )
    fns[lay] = (fn, placed)
rates = {lay: [] for lay in layouts}
cpu = {lay: [] for lay in layouts}
for r in range(rounds):
    order = layouts if r % 2 == 0 else layouts[::-1]
    for lay in order:
        fn, placed = fns[lay]
        t0, p0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn(*placed))
        rates[lay].append(steps / (time.perf_counter() - t0))
        cpu[lay].append((time.process_time() - p0) / steps)
base = layouts[0]
print(f"\n| layout:chunk | vehicle-steps/s | CPU us/vehicle-step | vs {base[0]}:{base[1]} | ok |")
print("|---|---|---|---|---|")
for lay in layouts:
    ratio = statistics.median(a / b for a, b in zip(rates[lay], rates[base]))
    ok = np.mean(np.asarray(fns[lay][0](*fns[lay][1])[0].status) == 0)
    print(
        f"| {lay[0]}:{lay[1]} | {statistics.median(rates[lay]):.3g} | "
        f"{1e6 * statistics.median(cpu[lay]):.3f} | x{ratio:.2f} | {ok:.2f} |",
        flush=True,
    )
best = max(statistics.median(r) for r in rates.values())
print(
    f"\nN={N} {prec}: target >= 4M vehicle-steps/s at N = 10,000: best layout {best:.3g} "
    f"({'met' if N == 10000 and best >= 4e6 else 'missed' if N == 10000 else 'N is not 10,000'})"
)
