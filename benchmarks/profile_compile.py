"""Where a first ``simulate()`` call's time goes, cold and from the persistent cache (run by hand).

    python benchmarks/profile_compile.py [--rounds 1] [--duration 20] [--flags "XLA flags"]

Each stage is timed in a fresh process: ``import jax`` (and NumPy), then ``import quadctl``
(its modules, the registry), the Python work of ``simulate()`` before the compiled call
(argument preparation, checks: the contract is traced abstractly once), tracing the
rollout (``jax.jit(f).trace``), lowering it to StableHLO (``.lower()``), the XLA compilation
(``.compile()``: from an empty cache, then in a second process from the cache the first
filled, where it is the cache load), the first execution and the whole first ``simulate()``
call of the README's 20 s figure-8 (geometric law, default settings). ``--flags`` adds XLA
options to ``XLA_FLAGS`` (an A/B of compile options). The table prints the median over
``--rounds`` pairs of processes (cold, cached), wall and CPU time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

_CHILD = r"""
import json, sys, time, resource
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
out = {}
def mark(name, t0, c0):
    out[name] = (time.perf_counter() - t0, cpu() - c0)
t0, c0 = time.perf_counter(), cpu()
import numpy as np
import jax
mark("import jax", t0, c0)
t0, c0 = time.perf_counter(), cpu()
import quadctl
from quadctl.references import Figure8
from quadctl.sim import api
from quadctl.sim.config import SimConfig
from quadctl.sim.perturbation import with_dryden
mark("import quadctl", t0, c0)
cfg = SimConfig(duration=float(sys.argv[1]))
ref = Figure8(omega=np.float64(0.5))
t0, c0 = time.perf_counter(), cpu()
ctrl, veh, g = api._prepare("geometric", "flyart", None)
with jax.enable_x64(True):
    x0 = api._flying_start(veh, ref)
    args = api._as_f64((x0, veh, g, ref, api._no_disturbance_np(), api.SensorNoise()))
    api.check_contract(ctrl, args[1], args[2], args[0], args[3], cfg)
    args = args + (jax.random.PRNGKey(0), api._as_f64(with_dryden(None, cfg.dt)))
    inputs = api.FlightInputs(*args)
mark("Python before the compiled call", t0, c0)
from quadctl.runtime.compilation_cache import enable_compilation_cache
enable_compilation_cache()
from quadctl.sim.loop import build_rollout
with jax.enable_x64(True):
    t0, c0 = time.perf_counter(), cpu()
    traced = jax.jit(build_rollout(ctrl, cfg, False)).trace(inputs)
    mark("trace", t0, c0)
    t0, c0 = time.perf_counter(), cpu()
    lowered = traced.lower()
    mark("lower", t0, c0)
    t0, c0 = time.perf_counter(), cpu()
    compiled = lowered.compile()
    mark("XLA compile (or cache load)", t0, c0)
    t0, c0 = time.perf_counter(), cpu()
    jax.block_until_ready(compiled(inputs))
    mark("first execution", t0, c0)
    out["hlo ops"] = (float(lowered.as_text().count(" = ")), 0.0)
t0, c0 = time.perf_counter(), cpu()
api.simulate("geometric", ref, config=cfg)  # a new jit object: traced, lowered, cache hit
mark("first simulate() after the stages", t0, c0)
print(json.dumps(out))
"""

_FIRST = r"""
import json, sys, time, resource
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
import numpy as np
import quadctl
from quadctl.references import Figure8
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
cfg = SimConfig(duration=float(sys.argv[1]))
ref = Figure8(omega=np.float64(0.5))
t0, c0 = time.perf_counter(), cpu()
simulate("geometric", ref, config=cfg)
first = (time.perf_counter() - t0, cpu() - c0)
t0, c0 = time.perf_counter(), cpu()
simulate("geometric", ref, config=cfg)
second = (time.perf_counter() - t0, cpu() - c0)
print(json.dumps({"first simulate()": first, "second simulate()": second}))
"""


def _run(code: str, cache: str, duration: float, flags: str) -> dict[str, list[float]]:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS",)}
    env.update(QUADCTL_CACHE_DIR=cache, JAX_COMPILATION_CACHE_DIR="")
    if flags:
        env["XLA_FLAGS"] = flags
    p = subprocess.run(
        [sys.executable, "-c", code, str(duration)], capture_output=True, text=True, env=env
    )
    if p.returncode:
        raise SystemExit(p.stderr[-3000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    """Run the stage profile cold and cached, then the whole first call, and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--flags", default="", help="extra XLA_FLAGS (quadctl adds its own)")
    a = ap.parse_args()
    got: dict[str, dict[str, list]] = {"cold": {}, "cached": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.rounds):
            for kind, code in (("stages", _CHILD), ("whole", _FIRST)):
                cache = os.path.join(tmp, f"cache-{kind}-{i}")
                for label in ("cold", "cached"):
                    for k, v in _run(code, cache, a.duration, a.flags).items():
                        got[label].setdefault(k, []).append(v)
    load = os.getloadavg()
    print(
        f"20 s figure-8 (geometric, README call), {a.rounds} round(s), {os.cpu_count()} CPUs, "
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}{', XLA_FLAGS ' + a.flags if a.flags else ''}"
    )
    print("| stage | cold wall [s] | cold CPU [s] | cached wall [s] | cached CPU [s] |")
    print("|---|---|---|---|---|")
    for k in got["cold"]:
        cold, warm = got["cold"][k], got["cached"].get(k, [])
        if k == "hlo ops":
            print(f"| StableHLO operations | {statistics.median(c[0] for c in cold):.0f} | | | |")
            continue
        cells = [statistics.median(c[j] for c in cold) for j in (0, 1)]
        cells += [statistics.median(c[j] for c in warm) for j in (0, 1)] if warm else [0, 0]
        print(f"| {k} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")


if __name__ == "__main__":
    main()
