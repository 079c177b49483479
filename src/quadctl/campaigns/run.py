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
         "mixer": entry.mixer_priority, "feedforward": run.feedforward,
         **({"precision": spec.precision} if spec.precision != "float64" else {})},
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


def scenario_for(run: RunSpec, vehicle: Any) -> Any:
    """The :class:`~quadctl.sim.scenarios.Scenario` a run flies (named, or from its file)."""
    from quadctl.sim.scenarios import build_scenario, file_scenario

    if run.reference_file is not None:
        return file_scenario(
            run.reference_file, vehicle, kind=run.reference_kind, duration=run.duration_s,
            tolerance_m=run.reference_tolerance_m, tolerance_rad=run.reference_tolerance_rad,
        )
    return build_scenario(
        run.scenario, vehicle, amplitude_deg=run.amplitude_deg, omega=run.omega_rad_s,
        duration=run.duration_s,
    )


def _group_key(run: RunSpec, sc: Any) -> tuple:
    # references of one type and shape stack into one batch (e.g. two waypoint files with
    # as many segments)
    shapes = tuple(np.shape(leaf) for leaf in jax.tree_util.tree_leaves(sc.reference))
    return (run.controller, type(sc.reference).__name__, shapes, sc.attitude_only, run.feedforward)


def _stack(items: list[Any]) -> Any:
    return jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *items)


def _fly_group(spec: CampaignSpec, runs: list[RunSpec]) -> list[tuple[RunSpec, SimResult | None, Any, str | None]]:
    """Fly one group of runs in one batched call; returns (run, result, scenario, error)."""
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.dynamics.state import hover_state
    from quadctl.sim.api import simulate_batch
    from quadctl.sim.config import SimConfig
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle(spec.vehicle)
    entry = _entry(spec, runs[0])
    ctrl = get_controller(entry.name)
    gains = _gains(entry)
    scs = [scenario_for(r, vehicle) for r in runs]
    duration = max(s.duration for s in scs)
    dt = 1.0 / spec.rate_hz
    log_dt = max(dt, round((1.0 / spec.log_rate_hz) / dt) * dt)
    cfg = SimConfig(duration=duration, dt=dt, sensor_delay=spec.sensor_delay_s, log_dt=log_dt,
                    attitude_only=scs[0].attitude_only, mixer_priority=entry.mixer_priority,
                    feedforward=runs[0].feedforward, precision=spec.precision)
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
            gains=gains, x0=_stack(x0s), config=cfg, disturbance=_stack(dists), criteria=False,
        )
    out = []
    for i, (r, s) in enumerate(zip(runs, scs)):
        one = res.run(i)
        n = min(one.t.size, int(round(s.duration / log_dt)))
        one = _truncate(one, n, s)
        one.meta = {**res.meta, "status_reason": one.meta.get("status_reason", ""), "batched": [], "scenario": r.scenario, "scenario_id": r.scenario_id, "run_id": r.run_id,
                    "controller_label": r.controller, "controller": entry.name, "scenario_params": s.params,
                    "config": {**dataclasses.asdict(cfg), "duration": s.duration}}
        out.append((r, one, s, None))
    return out


def _truncate(r: SimResult, n: int, scenario: Any) -> SimResult:
    """The first ``n`` samples of a run flown in a longer batch, as if flown alone: the
    loop's event is kept only if it falls inside, the saturation time is counted on these
    samples only (up to the event), and the run is judged on them (:mod:`quadctl.sim.assess`)."""
    from quadctl.sim.metrics import saturation_time
    from quadctl.sim.assess import with_assessment

    kw = {}
    for f in dataclasses.fields(r):
        v = getattr(r, f.name)
        kw[f.name] = v[:n] if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == r.t.shape[0] else v
    out = SimResult(**kw)
    if np.isfinite(out.t_event) and out.t_event > out.t[-1] + 1e-12:  # event after this run's end
        out.status, out.t_event = np.asarray(0), np.asarray(np.inf)
    t_end = float(out.t_event) if np.isfinite(out.t_event) else float(out.t[-1]) + 1e-9
    out.saturation_time = np.asarray(saturation_time(out, t_end))
    return with_assessment(out, scenario.attitude_only, scenario.criteria)


def _write_run(out: Path, spec: CampaignSpec, run: RunSpec, res: SimResult | None, sc: Any, error: str | None) -> dict:
    from quadctl.sim.metrics import scenario_metrics

    d = _run_dir(out, run)
    d.mkdir(parents=True, exist_ok=True)
    if error is None:
        res.save_npz(d / "result.npz")
        m = scenario_metrics(res, sc)
    else:
        m = {"status": "error", "error": error, "axes": {}}
    entry = _entry(spec, run)
    m.update({"controller_name": entry.name, "preset_gains": not entry.gains_file and not entry.gains,
              "mixer_priority": entry.mixer_priority, "feedforward": run.feedforward})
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
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle(spec.vehicle)
    groups: OrderedDict[tuple, list[RunSpec]] = OrderedDict()
    for r in pending:
        sc = scenario_for(r, vehicle)
        groups.setdefault(_group_key(r, sc), []).append(r)
    return list(groups.values())


class Progress:
    """Campaign progress on stderr, drawn with rich.

    On a terminal: a live bar with the runs done, the elapsed time and the time left. While
    a group runs whose compiled rollout is new (its first group of a controller and loop
    mode), the bar says "compiling (first run only)", and the time left is estimated from
    the groups that did not compile only (XLA's compile time says nothing about the runs
    after it). Not on a terminal (a log file, a pipe): one plain line per finished group,
    never a carriage return.
    """

    def __init__(self, total: int, already: int, stream: Any = None, clock: Callable[[], float] = time.perf_counter) -> None:
        from rich.console import Console

        self.console = Console(file=stream if stream is not None else sys.stderr, highlight=False)
        self.total, self.done, self.clock = total, already, clock
        self.t0 = clock()
        self.warm_time, self.warm_runs = 0.0, 0
        self.group_start, self.compiling = self.t0, False
        self.bar = None
        if self.console.is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeElapsedColumn

            self.bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
                           TimeElapsedColumn(), TextColumn("{task.fields[left]}"), console=self.console)
            self.task = self.bar.add_task("flying", total=total, completed=already, left="")
            self.bar.start()

    def _left(self) -> str:
        if not self.warm_runs:
            return "time left: after the first compiled group"
        return f"~{(self.total - self.done) * self.warm_time / self.warm_runs:.0f} s left"

    def start_group(self, n_runs: int, compiling: bool) -> None:
        """A group of ``n_runs`` starts; ``compiling`` if its rollout is compiled first."""
        self.group_start, self.compiling = self.clock(), compiling
        if self.bar is not None:
            what = "compiling (first run only)" if compiling else "flying"
            self.bar.update(self.task, description=what)

    def finish_group(self, n_runs: int) -> None:
        """Count ``n_runs`` more finished runs and redraw (or print one line)."""
        now = self.clock()
        self.done += n_runs
        if not self.compiling:
            self.warm_time += now - self.group_start
            self.warm_runs += n_runs
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, left=self._left())
        else:
            what = " (compiled first)" if self.compiling else ""
            self.console.print(f"{self.done}/{self.total} runs{what}, {now - self.t0:.0f} s elapsed, {self._left()}",
                               markup=False, soft_wrap=True)

    def close(self) -> None:
        """Stop the live bar (a no-op off a terminal)."""
        if self.bar is not None:
            self.bar.stop()


def _compile_key(spec: CampaignSpec, group: list[RunSpec], vehicle: Any) -> tuple:
    """What decides whether a group's rollout is compiled anew in this process."""
    run = group[0]
    entry = _entry(spec, run)
    return (entry.name, entry.mixer_priority, _group_key(run, scenario_for(run, vehicle))[1:], len(group))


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
    groups = plan_groups(spec, pending)
    counts: dict[str, int] = {}

    def account(statuses: list[str]) -> None:
        for s in statuses:
            counts[s] = counts.get(s, 0) + 1
        if bar:
            bar.finish_group(len(statuses))
        if on_group:
            on_group(statuses)

    try:
        if jobs <= 1 or len(groups) <= 1:
            from quadctl.vehicle import load_vehicle

            vehicle, compiled = load_vehicle(spec.vehicle), set()
            for g in groups:
                key = _compile_key(spec, g, vehicle)
                if bar:
                    bar.start_group(len(g), compiling=key not in compiled)
                compiled.add(key)
                account(_do_group(spec, g, out))
        else:
            import multiprocessing as mp

            if bar:  # every worker compiles its own groups: no warm estimate until one is back
                bar.start_group(0, compiling=True)
            with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
                for statuses in pool.map(_group_worker, [(spec, g, str(out)) for g in groups]):
                    account(statuses)
    finally:
        if bar:
            bar.close()
    return counts


def load_run_metrics(out: str | Path, spec: CampaignSpec) -> list[dict]:
    """Metrics of every finished run of ``spec`` in ``out``, in campaign order."""
    ms = []
    for r in spec.runs:
        p = _run_dir(Path(out), r) / "metrics.json"
        if p.is_file():
            ms.append(json.loads(p.read_text()))
    return ms
