"""Campaign runner: batch runs that share a shape, write run by run, resume, never stop.

Runs of one controller whose references have the same type and loop mode (e.g. the
pitch, roll and yaw steps, or a figure-8 frequency sweep) are flown in one ``vmap``-ed
call, at the longest of their durations; each run is then cut to its own duration. Each
run is written atomically to ``DIR/runs/<run_id>/`` (``result.npz``, then
``metrics.json`` last, which marks it done), so an interrupted campaign loses nothing and
a second call skips finished runs whose settings are unchanged. A group that raises is
recorded run by run with status ``error`` and its message; the others go on.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
import traceback
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np

from quadctl.campaigns.spec import CampaignSpec, RunSpec
from quadctl.sim.result import SimResult, _atomic_write

RUNS_DIR = "runs"


def _run_dir(out: Path, run: RunSpec) -> Path:
    return out / RUNS_DIR / run.run_id


def _settings_key(spec: CampaignSpec, run: RunSpec, entry: Any) -> str:
    import hashlib

    blob = json.dumps(
        {"run": run.key(), "vehicle": spec.vehicle, "rate": spec.rate_hz, "delay": spec.sensor_delay_s,
         "log": spec.log_rate_hz, "gains_file": entry.gains_file, "gains": entry.gains,
         "mixer": entry.mixer_priority},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def is_done(out: Path, spec: CampaignSpec, run: RunSpec) -> bool:
    """True if the run's metrics exist and were produced with the same settings."""
    p = _run_dir(out, run) / "metrics.json"
    if not p.is_file():
        return False
    try:
        m = json.loads(p.read_text())
    except (OSError, ValueError):
        return False
    return m.get("settings_key") == _settings_key(spec, run, _entry(spec, run))


def _entry(spec: CampaignSpec, run: RunSpec) -> Any:
    return next(c for c in spec.controllers if c.label == run.controller)


def _gains(entry: Any) -> Any:
    from quadctl.controllers.gains import GAIN_TYPES, gains_from_dict, gains_to_dict, load_gains

    if entry.name not in GAIN_TYPES:
        return None
    base = load_gains(entry.name, entry.gains_file) if entry.gains_file else GAIN_TYPES[entry.name]()
    if entry.gains:
        return gains_from_dict(GAIN_TYPES[entry.name], {**gains_to_dict(base), **entry.gains})
    return base


def _group_key(run: RunSpec, sc: Any) -> tuple:
    return (run.controller, type(sc.reference).__name__, sc.attitude_only)


def _stack(items: list[Any]) -> Any:
    return jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *items)


def _fly_group(spec: CampaignSpec, runs: list[RunSpec]) -> list[tuple[RunSpec, SimResult | None, Any, str | None]]:
    """Fly one group of runs in one batched call; returns (run, result, scenario, error)."""
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.dynamics.state import hover_state
    from quadctl.sim.api import simulate_batch
    from quadctl.sim.config import SimConfig
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle(spec.vehicle)
    entry = _entry(spec, runs[0])
    ctrl = get_controller(entry.name)
    gains = _gains(entry)
    scs = [build_scenario(r.scenario, vehicle, amplitude_deg=r.amplitude_deg, omega=r.omega_rad_s, duration=r.duration_s, accel_feedforward=r.accel_feedforward) for r in runs]
    duration = max(s.duration for s in scs)
    dt = 1.0 / spec.rate_hz
    log_dt = max(dt, round((1.0 / spec.log_rate_hz) / dt) * dt)
    cfg = SimConfig(duration=duration, dt=dt, sensor_delay=spec.sensor_delay_s, log_dt=log_dt,
                    attitude_only=scs[0].attitude_only, mixer_priority=entry.mixer_priority)
    with jax.enable_x64(True):
        x0s = []
        for s in scs:
            if s.x0 is not None:
                x0s.append(s.x0)
            else:
                r0 = jax.tree_util.tree_map(np.asarray, s.reference.at(np.float64(0.0)))
                x0s.append(hover_state(vehicle, pos_E=r0.pos_E, vel_E=r0.vel_E))
        dists = [s.disturbance if s.disturbance is not None else no_disturbance() for s in scs]
        res = simulate_batch(
            ctrl, _stack([s.reference for s in scs]), batched=["x0", "reference", "disturbance"], vehicle=vehicle,
            gains=gains, x0=_stack(x0s), config=cfg, disturbance=_stack(dists),
        )
    out = []
    for i, (r, s) in enumerate(zip(runs, scs)):
        one = res.run(i)
        n = min(one.t.size, int(round(s.duration / log_dt)))
        one = _truncate(one, n)
        one.meta = {**res.meta, "batched": [], "scenario": r.scenario, "scenario_id": r.scenario_id, "run_id": r.run_id,
                    "controller_label": r.controller, "controller": entry.name, "scenario_params": s.params,
                    "config": {**dataclasses.asdict(cfg), "duration": s.duration}}
        out.append((r, one, s, None))
    return out


def _truncate(r: SimResult, n: int) -> SimResult:
    kw = {}
    for f in dataclasses.fields(r):
        v = getattr(r, f.name)
        kw[f.name] = v[:n] if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == r.t.shape[0] else v
    out = SimResult(**kw)
    if np.isfinite(out.t_event) and out.t_event > out.t[-1] + 1e-12:  # event after this run's end
        out.status, out.t_event = np.asarray(0), np.asarray(np.inf)
    return out


def _write_run(out: Path, spec: CampaignSpec, run: RunSpec, res: SimResult | None, sc: Any, error: str | None) -> dict:
    from quadctl.sim.metrics import scenario_metrics

    d = _run_dir(out, run)
    d.mkdir(parents=True, exist_ok=True)
    if error is None:
        res.save_npz(d / "result.npz")
        m = scenario_metrics(res, sc)
    else:
        m = {"status": "error", "error": error, "axes": {}}
    m.update({"run_id": run.run_id, "scenario_id": run.scenario_id, "scenario": run.scenario, "controller": run.controller,
              "amplitude_deg": run.amplitude_deg, "omega_rad_s": run.omega_rad_s,
              "settings_key": _settings_key(spec, run, _entry(spec, run))})
    text = json.dumps(m, indent=2, default=_json_default)
    _atomic_write(d / "metrics.json", lambda fh: fh.write(text.encode()))
    return m


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _group_worker(args: tuple[CampaignSpec, list[RunSpec], str]) -> list[str]:
    spec, runs, out = args
    return _do_group(spec, runs, Path(out))


def _do_group(spec: CampaignSpec, runs: list[RunSpec], out: Path) -> list[str]:
    try:
        flown = _fly_group(spec, runs)
    except Exception as exc:  # recorded per run; the campaign goes on
        msg = f"{type(exc).__name__}: {exc}"
        if os.environ.get("QUADCTL_DEBUG"):
            traceback.print_exc()
        flown = [(r, None, None, msg) for r in runs]
    statuses = []
    for r, res, sc, err in flown:
        m = _write_run(out, spec, r, res, sc, err)
        statuses.append(str(m["status"]))
    return statuses


def plan_groups(spec: CampaignSpec, pending: list[RunSpec]) -> list[list[RunSpec]]:
    """Group pending runs that can share one batched call."""
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle(spec.vehicle)
    groups: OrderedDict[tuple, list[RunSpec]] = OrderedDict()
    for r in pending:
        sc = build_scenario(r.scenario, vehicle, amplitude_deg=r.amplitude_deg, omega=r.omega_rad_s, duration=r.duration_s, accel_feedforward=r.accel_feedforward)
        groups.setdefault(_group_key(r, sc), []).append(r)
    return list(groups.values())


class Progress:
    """A one-line progress bar on stderr: runs done, elapsed and estimated time left."""

    def __init__(self, total: int, already: int, stream: Any = sys.stderr) -> None:
        self.total, self.done, self.t0, self.stream = total, already, time.perf_counter(), stream
        self.start_done = already

    def update(self, n: int) -> None:
        """Count ``n`` more finished runs and redraw."""
        self.done += n
        el = time.perf_counter() - self.t0
        new = self.done - self.start_done
        left = (self.total - self.done) * el / new if new else math.nan
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        eta = "?" if math.isnan(left) else f"{left:.0f} s"
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} runs, {el:.0f} s elapsed, ~{eta} left ")
        self.stream.flush()
        if self.done >= self.total:
            self.stream.write("\n")


def run_campaign(spec: CampaignSpec, out: str | Path, jobs: int = 1, progress: bool = True,
                 on_group: Callable[[list[str]], None] | None = None) -> dict[str, int]:
    """Fly every run of ``spec`` not yet done in ``out``; returns counts per status.

    Parameters
    ----------
    spec
        A validated campaign (:func:`quadctl.campaigns.spec.load_campaign`).
    out
        Output folder; ``out/runs/<run_id>/`` receives each run.
    jobs
        Worker processes (each compiles its own groups; the JAX persistent cache is shared).
    progress
        Draw a progress bar on stderr.
    on_group
        Called with the statuses of each finished group (used by tests to interrupt).
    """
    out = Path(out)
    (out / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    pending = [r for r in spec.runs if not is_done(out, spec, r)]
    bar = Progress(len(spec.runs), len(spec.runs) - len(pending)) if progress else None
    if bar and not pending:
        bar.update(0)
    groups = plan_groups(spec, pending)
    counts: dict[str, int] = {}

    def account(statuses: list[str]) -> None:
        for s in statuses:
            counts[s] = counts.get(s, 0) + 1
        if bar:
            bar.update(len(statuses))
        if on_group:
            on_group(statuses)

    if jobs <= 1 or len(groups) <= 1:
        for g in groups:
            account(_do_group(spec, g, out))
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            for statuses in pool.map(_group_worker, [(spec, g, str(out)) for g in groups]):
                account(statuses)
    return counts


def load_run_metrics(out: str | Path, spec: CampaignSpec) -> list[dict]:
    """Metrics of every finished run of ``spec`` in ``out``, in campaign order."""
    ms = []
    for r in spec.runs:
        p = _run_dir(Path(out), r) / "metrics.json"
        if p.is_file():
            ms.append(json.loads(p.read_text()))
    return ms
