"""Campaign runner, a pipeline: plan -> fly batches -> assess -> store (the report reads the store).

- **plan** (:func:`plan_campaign`): the vehicle is loaded once, each controller entry's
  gains are resolved once, each run's scenario is built once; runs of one law (every gain
  set of it: the table and the tuned sets fly side by side), mixer priority and
  feed-forward whose scenarios share a :meth:`~quadctl.sim.scenarios.Scenario.batch_key`
  (the loop, the reference's pytree structure and leaf shapes) and whose gain sets stack
  form a group, flown at the group's longest duration in :class:`Batch` es of one chunk
  (:data:`~quadctl.campaigns.store.CHUNK` runs) each. Every batch of a group has the same
  shapes, so a law compiles one rollout per loop and reference layout, not one per gain
  set and duration.
- **fly** (:func:`fly_batch`): one ``vmap``-ed call per batch (gains, start and reference
  batched), the chunk padded with copies of its last run, so every run flies in a batch of
  the same shape and its numbers do not depend on which other runs share it (XLA's
  vectorised numerics depend on the batch size). Each run is cut to its own duration
  (:meth:`~quadctl.sim.result.SimResult.until`) and judged alone (:func:`judge_alone`):
  a flight's samples up to a time do not depend on how long it goes on. Results are new
  objects; nothing is changed in place.
- **assess** (:func:`assess_run`): the scenario's metrics of each run.
- **store** (:func:`~quadctl.campaigns.store.store_run`): ``result.npz``, then the commit
  marker ``metrics.json`` (:mod:`quadctl.campaigns.store`: keys, checksums, resume).

A run whose batch cannot be flown (its gains, settings or the flight raise) is stored with
status ``error`` and its message; the others go on. A command holds ``DIR/.quadctl.lock``
while it writes, so a second one into the same folder stops with a clear error.
"""

from __future__ import annotations

import dataclasses
import os
import traceback
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np

from quadctl.campaigns.drawing import exit_with_campaign
from quadctl.campaigns.progress import Progress
from quadctl.campaigns.spec import CampaignSpec, ControllerEntry, RunSpec, scenario_for
from quadctl.campaigns.store import (
    LAST_CALL as LAST_CALL,
    RUNS_DIR as RUNS_DIR,
    check_run as check_run,
    chunk_size,
    entry_of,
    is_done as is_done,
    load_run_metrics as load_run_metrics,
    run_key as run_key,
    store_run,
    write_last_call,
)
from quadctl.core.pytree import stack_trees
from quadctl.runtime.outdir import locked, prepare_out_dir
from quadctl.sim.config import DEFAULT_MAX_WORK, SimConfig, SimError
from quadctl.sim.result import SimResult
from quadctl.sim.scenarios import Scenario
from quadctl.vehicle.params import VehicleParams

# ------------------------------------------------------------------ plan


@dataclasses.dataclass(frozen=True)
class PlannedRun:
    """A run of the campaign with its scenario, built once, and its store key."""

    run: RunSpec
    scenario: Scenario
    key: str


@dataclasses.dataclass(frozen=True)
class Batch:
    """Runs flown in one batched call: one law, loop, reference layout and duration."""

    entry: ControllerEntry
    """The first run's controller entry (the law, mixer priority and feed-forward of all)."""
    gains: tuple[Any, ...] | None
    """Each run's gain set (its entry's, resolved once per entry); ``None`` when ``error``."""
    config: SimConfig | None
    """The settings every run of the batch flies; ``None`` when ``error`` is set."""
    runs: tuple[PlannedRun, ...]
    error: str | None = None
    """Why the batch cannot fly (bad gains or settings): each of its runs records it."""

    @property
    def duration(self) -> float:
        """Return the duration the batch flies [s] (its group's longest run)."""
        if self.config is not None:
            return self.config.duration
        return max(p.scenario.duration for p in self.runs)

    @property
    def compile_key(self) -> tuple:
        """Return what decides whether the batch's rollout is compiled anew in a process."""
        return (self.entry.name, self.config, self.runs[0].scenario.batch_key())


@dataclasses.dataclass(frozen=True)
class Plan:
    """The vehicle (loaded once) and the batches that fly the pending runs."""

    vehicle: VehicleParams
    batches: tuple[Batch, ...]
    rate_hz: float

    @property
    def work(self) -> int:
        """Return the estimated physics steps x vehicles (padded chunks included)."""
        return sum(round(b.duration * self.rate_hz) * chunk_size() for b in self.batches)


def resolve_gains(entry: Any) -> Any:
    """Return the gain set a campaign entry flies: its gains file (or the preset), then its table.

    The gains type is the controller record's, so a plugin's gains are flown as given.
    """
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import gains_from_dict, gains_to_dict, load_gains

    record = get_controller(entry.name)
    base = load_gains(entry.name, entry.gains_file) if entry.gains_file else record.default_gains()
    if entry.gains:
        return gains_from_dict(record.gains_type, {**gains_to_dict(base), **entry.gains})
    return base


def _error_text(exc: BaseException) -> str:
    if os.environ.get("QUADCTL_DEBUG"):
        traceback.print_exc()
    return f"{type(exc).__name__}: {exc}"


def _batch(
    spec: CampaignSpec,
    entry: ControllerEntry,
    gains: list[Any],
    runs: list[PlannedRun],
    duration: float,
    max_work: float,
) -> Batch:
    first = runs[0]
    try:
        config = SimConfig(
            duration=duration,
            dt=1.0 / spec.rate_hz,
            sensor_delay=spec.sensor_delay_s,
            log_dt=1.0 / spec.log_rate_hz,
            attitude_only=first.scenario.attitude_only,
            mixer_priority=entry.mixer_priority,
            feedforward=first.run.feedforward,
            precision=spec.precision,
            max_work=max_work,
        )
    except Exception as exc:
        return Batch(entry, None, None, tuple(runs), _error_text(exc))
    return Batch(entry, tuple(gains), config, tuple(runs))


def _layout(tree: Any) -> tuple:
    """Return a pytree's structure and leaf shapes (trees of one layout stack)."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return treedef, tuple(np.shape(x) for x in leaves)


def plan_campaign(
    spec: CampaignSpec,
    pending: list[RunSpec],
    keys: dict[str, str],
    max_work: float = DEFAULT_MAX_WORK,
) -> Plan:
    """Plan the pending runs: each input loaded once, each scenario built once, batches formed.

    Parameters
    ----------
    spec
        The campaign.
    pending
        The runs to fly, in campaign order.
    keys
        Each run's store key (:func:`~quadctl.campaigns.store.run_key`) by run id.
    max_work
        Limit of physics steps x vehicles each batched call checks.
    """
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle(spec.vehicle)
    gains: dict[str, tuple[Any, str | None]] = {}  # by controller label: (gains, error)
    groups: OrderedDict[tuple, list[PlannedRun]] = OrderedDict()
    for r in pending:
        entry = entry_of(spec, r)
        if r.controller not in gains:
            try:
                gains[r.controller] = (resolve_gains(entry), None)
            except Exception as exc:
                gains[r.controller] = (None, _error_text(exc))
        g, error = gains[r.controller]
        sc = scenario_for(r, vehicle)
        law = (entry.name, entry.mixer_priority, r.feedforward, sc.batch_key())
        # an entry whose gains fail flies alone (its runs record the error)
        group = (*law, ("error", r.controller) if error is not None else _layout(g))
        groups.setdefault(group, []).append(PlannedRun(r, sc, keys[r.run_id]))
    batches = []
    n = chunk_size()
    for runs in groups.values():
        entry = entry_of(spec, runs[0].run)
        error = gains[runs[0].run.controller][1]
        duration = max(p.scenario.duration for p in runs)
        for i in range(0, len(runs), n):
            chunk = runs[i : i + n]
            if error is not None:
                batches.append(Batch(entry, None, None, tuple(chunk), error))
                continue
            chunk_gains = [gains[p.run.controller][0] for p in chunk]
            batches.append(_batch(spec, entry, chunk_gains, chunk, duration, max_work))
    return Plan(vehicle, tuple(batches), spec.rate_hz)


# ------------------------------------------------------------------ fly


def judge_alone(flown: SimResult, alone: SimResult, scenario: Scenario) -> SimResult:
    """Judge a run cut from a batched flight (``alone = flown.until(...)``) on its own samples.

    The loop's event is kept only if it falls inside, the saturation time is counted on these
    samples only (up to the event), and the run is judged on them (:mod:`quadctl.sim.assess`).
    """
    from quadctl.sim.assess import with_assessment
    from quadctl.sim.metrics import saturation_time

    status, t_event = alone.status, alone.t_event
    cut = alone.t.size < flown.t.size
    if cut and np.isfinite(t_event) and t_event > alone.t[-1] + 1e-12:  # after this run's end
        status, t_event = np.asarray(0), np.asarray(np.inf)
    t_end = float(t_event) if np.isfinite(t_event) else float(alone.t[-1]) + 1e-9
    alone = dataclasses.replace(alone, status=status, t_event=t_event)
    alone = dataclasses.replace(alone, saturation_time=np.asarray(saturation_time(alone, t_end)))
    return with_assessment(alone, scenario.attitude_only, scenario.criteria)


def _fly(vehicle: VehicleParams, batch: Batch) -> SimResult:
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.sim.api import simulate_batch

    scs = [p.scenario for p in batch.runs]
    flown = scs + [scs[-1]] * (chunk_size() - len(scs))  # padding: every call has the chunk's shape
    with jax.enable_x64(True):
        x0s = [s.initial_state(vehicle) for s in flown]
        dists = [s.disturbance if s.disturbance is not None else no_disturbance() for s in flown]
        gains = list(batch.gains) + [batch.gains[-1]] * (len(flown) - len(scs))
        return simulate_batch(
            get_controller(batch.entry.name),
            stack_trees([s.reference for s in flown]),
            batched=["x0", "reference", "disturbance", "gains"],
            vehicle=vehicle,
            gains=stack_trees(gains),
            x0=stack_trees(x0s),
            config=batch.config,
            disturbance=stack_trees(dists),
            criteria=False,
        )


def fly_batch(
    vehicle: VehicleParams, batch: Batch
) -> list[tuple[PlannedRun, SimResult | None, str | None]]:
    """Fly one batch in one call; returns (run, result flown alone, error) per run.

    Every run's result is cut to its scenario's duration and judged alone; its settings
    (``meta``) say which run, scenario and controller it is.
    """
    if batch.error is not None:
        return [(p, None, batch.error) for p in batch.runs]
    try:
        res = _fly(vehicle, batch)
    except Exception as exc:
        msg = _error_text(exc)
        return [(p, None, msg) for p in batch.runs]
    out = []
    for i, p in enumerate(batch.runs):
        flown = res.run(i)
        alone = judge_alone(flown, flown.until(p.scenario.duration), p.scenario)
        meta = {
            **res.meta,
            "status_reason": alone.meta.get("status_reason", ""),
            "batched": [],
            "scenario": p.run.scenario,
            "scenario_id": p.run.scenario_id,
            "run_id": p.run.run_id,
            "controller_label": p.run.controller,
            "controller": batch.entry.name,
            "scenario_params": p.scenario.params,
            "config": {**dataclasses.asdict(batch.config), "duration": p.scenario.duration},
        }
        out.append((p, dataclasses.replace(alone, meta=meta), None))
    return out


# ------------------------------------------------------------------ assess


def assess_run(result: SimResult, scenario: Scenario) -> dict[str, Any]:
    """Return the scenario's metrics of a run (a metric that raises is recorded, not raised)."""
    from quadctl.sim.metrics import scenario_metrics

    try:
        return scenario_metrics(result, scenario)
    except Exception as exc:
        return {
            "status": result.status_name,
            "metrics_error": f"{type(exc).__name__}: {exc}"[:500],
            "axes": {},
        }


# ------------------------------------------------------------------ fly, assess, store a batch


def run_batch(
    spec: CampaignSpec,
    vehicle: VehicleParams,
    batch: Batch,
    out: Path,
    on_stored: Callable[[RunSpec, dict[str, Any]], None] | None = None,
) -> list[str]:
    """Fly, assess and store one batch; returns the stored statuses.

    ``on_stored(run, metrics)`` is called after each run is stored (e.g. to draw its files).
    """
    statuses = []
    for p, result, error in fly_batch(vehicle, batch):
        metrics = None if error is not None else assess_run(result, p.scenario)
        m = store_run(out, spec, p.run, p.key, result, metrics, error)
        statuses.append(str(m["status"]))
        if on_stored is not None:
            on_stored(p.run, m)
    return statuses


def _batch_worker(args: tuple[CampaignSpec, Any, Batch, str]) -> list[str]:
    spec, vehicle, batch, out = args
    return run_batch(spec, vehicle, batch, Path(out))


def run_campaign(
    spec: CampaignSpec,
    out: str | Path,
    jobs: int = 1,
    progress: bool = True,
    on_group: Callable[[list[str]], None] | None = None,
    max_work: float = DEFAULT_MAX_WORK,
    on_stored: Callable[[RunSpec, dict[str, Any]], None] | None = None,
) -> dict[str, int]:
    """Fly every run of ``spec`` not yet done (intact, same inputs) in ``out``; count per status.

    Parameters
    ----------
    spec
        A validated campaign (:func:`quadctl.campaigns.spec.load_campaign`).
    out
        Output folder; ``out/runs/<run_id>/`` receives each run. Checked before any work,
        and locked while the runs are written.
    jobs
        Worker processes (each compiles its own batches; the JAX persistent cache is shared).
    progress
        Draw a progress bar on stderr.
    on_group
        Called with the statuses of each finished batch (used by tests to interrupt).
    max_work
        Limit of the estimated physics steps x vehicles of this call.
    on_stored
        Called with each run and its stored metrics once it is stored (``jobs == 1``): the
        CLI hands the run's page files to the drawing workers while the next batch flies.

    Raises
    ------
    OutputError
        If ``out`` cannot be written or another command holds its lock.
    SimError
        If the estimated work is over ``max_work``.
    """
    out = prepare_out_dir(out)
    with locked(out):
        (out / RUNS_DIR).mkdir(parents=True, exist_ok=True)
        keys = {r.run_id: run_key(spec, r) for r in spec.runs}
        why = {r.run_id: check_run(out, spec, r, keys[r.run_id]) for r in spec.runs}
        pending = [r for r in spec.runs if why[r.run_id] is not None]
        plan = plan_campaign(spec, pending, keys, max_work)
        if plan.work > max_work:
            raise SimError(
                f"campaign {spec.name}: estimated work {plan.work:.3g} physics steps x vehicles "
                f"for {len(pending)} runs is over the limit {max_work:.3g}; raise it with "
                f"--max-work if you mean it"
            )
        serial = jobs <= 1 or len(plan.batches) <= 1
        compiles, seen = [], set()  # whether each batch's rollout is new to the process flying it
        for b in plan.batches:
            compiles.append(not serial or b.compile_key not in seen)  # workers: each compiles
            seen.add(b.compile_key)
        bar = Progress() if progress else None
        if bar:
            bar.flying(
                [(len(b.runs), c) for b, c in zip(plan.batches, compiles)],
                already=len(spec.runs) - len(pending),
            )
        counts: dict[str, int] = {}
        write_last_call(out, spec, why)

        def account(statuses: list[str]) -> None:
            for s in statuses:
                counts[s] = counts.get(s, 0) + 1
            if bar:
                bar.finish_group(len(statuses))
            if on_group:
                on_group(statuses)

        try:
            if serial:
                for b, compiling in zip(plan.batches, compiles):
                    if bar:
                        bar.start_group(len(b.runs), compiling=compiling)
                    account(run_batch(spec, plan.vehicle, b, out, on_stored))
            else:
                import multiprocessing as mp

                with ProcessPoolExecutor(
                    max_workers=jobs,
                    mp_context=mp.get_context("spawn"),
                    initializer=exit_with_campaign,
                    initargs=(os.getpid(),),
                ) as pool:
                    args = [(spec, plan.vehicle, b, str(out)) for b in plan.batches]
                    for statuses in pool.map(_batch_worker, args):
                        if bar:  # timed from the previous group's return (the pool's pace)
                            bar.start_group(len(statuses), compiling=True, from_last=True)
                        account(statuses)
        finally:
            if bar:
                bar.close()
        return counts
