"""Batch layout and precision at large N (run by hand), one process.

    python benchmarks/bench_batch_layout.py N PRECISION CHUNKS [ROUNDS]
    python benchmarks/bench_batch_layout.py 10000 float32 0,250,1000 3

Geometric law (Table 3.8) on ``flyart``, hover from random starts, 0.2 s at 1 kHz, log
10 Hz, flown the way :func:`quadctl.sim.api.simulate_batch` flies it (the batch split over
the host devices, ``QUADCTL_HOST_DEVICES``, default one per core). ``CHUNKS``: vehicles
per device flown at a time; 0 is one ``jax.vmap`` over the whole batch, C > 0 is
``jax.lax.map(..., batch_size=C)`` on each device, whose working set stays in cache.
Rounds alternate over the layouts; prints vehicle-steps/s per layout (median over rounds)
and each layout's ratio to the first, paired per round.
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
from quadctl.sim.api import _as_float, _shard_batch, batch_layout, compiled_rollout
from quadctl.sim.config import SimConfig
from quadctl.vehicle import load_vehicle

N = int(sys.argv[1])
prec = sys.argv[2]
chunks = [int(c) for c in sys.argv[3].split(",")]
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
args = args + (jax.random.PRNGKey(0), None)
fns = {}
for c in chunks:
    chunk, devices = batch_layout(N, c)
    placed = _shard_batch(args, ("x0",), devices)
    fn = compiled_rollout(ctrl, cfg, False, ("x0",), chunk, devices)
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*placed))
    first = time.perf_counter() - t0
    print(f"chunk={c} (per device {chunk}, devices {devices}): first call {first:.1f} s")
    fns[c] = (fn, placed)
rates = {c: [] for c in chunks}
for r in range(rounds):
    order = chunks if r % 2 == 0 else chunks[::-1]
    for c in order:
        fn, placed = fns[c]
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*placed))
        rates[c].append(steps / (time.perf_counter() - t0))
base = chunks[0]
for c in chunks:
    ratio = statistics.median(a / b for a, b in zip(rates[c], rates[base]))
    ok = np.mean(np.asarray(fns[c][0](*fns[c][1])[0].status) == 0)
    print(
        f"N={N} {prec} chunk={c}: {statistics.median(rates[c]):.3g} veh-steps/s, "
        f"x{ratio:.2f} of chunk={base} (paired), ok fraction {ok:.2f}",
        flush=True,
    )
best = max(statistics.median(r) for r in rates.values())
print(
    f"target >= 4M vehicle-steps/s at N = 10,000: best layout {best:.3g} "
    f"({'met' if N == 10000 and best >= 4e6 else 'missed' if N == 10000 else 'N is not 10,000'})"
)
