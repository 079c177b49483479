"""The Monte Carlo stage of a campaign: N perturbed flights per controller entry.

A campaign's ``[montecarlo]`` section (:mod:`quadctl.campaigns.robustness_spec`) names one
of its scenarios, the perturbations (steady wind with Dryden turbulence and drag, the
IMU/motion-capture model, parameter distributions of :mod:`quadctl.sim.uncertainty`), the
success criteria and the stopping rule. The stage is the pipeline's, per controller entry:

- **plan**: the draws not yet stored, in batches of :func:`batch_size` (every call of a
  campaign has this size: a shorter last or resumed batch is padded with copies of its
  last draw, dropped afterwards; one compiled function per law, and the layout a stored
  flight needs to be replayed bit for bit);
- **fly** (:func:`fly_batch`): one ``simulate_batch`` call per batch (split over the host
  devices, each flying its share in chunks of ``sim.api.DEFAULT_CHUNK``), the entry's gains
  resolved as every campaign run's (:func:`~quadctl.campaigns.run.resolve_gains`);
- **assess** (:func:`flight_metrics`): RMS and peak position error, saturation time and
  success of each flight;
- **store**: each batch is one record of the campaign store
  (``DIR/montecarlo/<label>/<first draw>-<key>/metrics.json``,
  :func:`~quadctl.campaigns.store.write_record`: checksummed, keyed by the contents of
  every input and the batch's draws and size). A stored batch is used only while its key
  is the one the current inputs give: a changed spec, vehicle, gains file or source flies
  into new keys and the old batches are left unread (:func:`stored_flights` counts them).

An entry stops early once the 95 % Clopper-Pearson interval of its success rate is narrower
than ``stop.ci_width``. :func:`summarise` gives the success rate with Wilson and
Clopper-Pearson 95 % intervals (``scipy.stats.binomtest``), percentiles of the tracking
error, the success rate per wind-speed bin and the worst draws; any draw is flown again with
:func:`replay_draw` (``quadctl montecarlo SPEC --replay LABEL:INDEX``): draw ``i`` of seed
``s`` does not depend on the others, and flown in a batch of its stored size at its stored
slot it equals the stored flight bit for bit.

Success: run status ok (judged with the scenario's envelope, ``Scenario.criteria``, as
``quadctl simulate`` and the campaign's runs are judged), RMS position error <=
``max_rms_error`` [m], peak position error <= ``max_error`` [m], rotor-saturation time <=
``max_saturation_time`` [s].
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np
from scipy import stats

from quadctl.campaigns.run import resolve_gains
from quadctl.campaigns.spec import (
    CampaignError,
    CampaignSpec,
    ControllerEntry,
    RunSpec,
    scenario_for,
    scenario_run,
    stage_run,
)
from quadctl.campaigns.store import (
    entry_inputs,
    file_digest,
    hash_key,
    read_record,
    stat_key,
    write_record,
)
from quadctl.core.pytree import stack_trees
from quadctl.runtime.outdir import inside, locked, prepare_out_dir
from quadctl.sim.uncertainty import NON_VEHICLE, apply_to_vehicle, draw

FLIGHTS_DIR = "montecarlo"
"""Folder of the Monte Carlo records inside a campaign's output folder."""
_NON_FINITE = ("rms_error", "max_error", "saturation_time")
"""Flight fields that may be infinite (stored as null, read back as inf)."""


class MonteCarloError(CampaignError):
    """A campaign without ``[montecarlo]``, or an invalid replay request."""


def montecarlo_of(spec: CampaignSpec) -> Any:
    """Return the campaign's :class:`~quadctl.campaigns.robustness_spec.MonteCarloSpec`.

    Raises
    ------
    MonteCarloError
        If the campaign has no ``[montecarlo]`` section.
    """
    if spec.montecarlo is None:
        raise MonteCarloError(f"campaign {spec.name} ({spec.source}) has no [montecarlo] section")
    return spec.montecarlo


def entry(spec: CampaignSpec, label: str) -> ControllerEntry:
    """Return the controller entry labelled ``label``."""
    return next(c for c in spec.controllers if c.label == label)


# ----- inputs of one draw ---------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _nominal_vehicle(name: str, stamp: tuple[int, int]) -> Any:
    """Return the campaign's vehicle, loaded and validated once per file version."""
    from quadctl.vehicle import load_vehicle

    del stamp  # cache key only
    return load_vehicle(name)


def nominal_vehicle(spec: CampaignSpec) -> Any:
    """Return the campaign's vehicle (loaded once per process and file version)."""
    return _nominal_vehicle(spec.vehicle, stat_key(spec.vehicle))


@functools.lru_cache(maxsize=16)
def _scenario(run: RunSpec, vehicle: str, stamp: tuple[int, int]) -> Any:
    return scenario_for(run, _nominal_vehicle(vehicle, stamp))


def stage_scenario(spec: CampaignSpec, scenario_id: str) -> Any:
    """Return the scenario a stage flies (built once for the nominal vehicle, every flight's)."""
    run = scenario_run(spec, scenario_id)
    run = dataclasses.replace(run, controller="", run_id="", feedforward="")
    return _scenario(run, spec.vehicle, stat_key(spec.vehicle))


@functools.lru_cache(maxsize=8)
def _sensors(name: str, dt: float) -> Any:
    """Return the sensor model, loaded once per process."""
    from quadctl.sensors.imu import load_sensors

    return load_sensors(name, dt)


@functools.lru_cache(maxsize=1)
def _flying_starts() -> Any:
    """:func:`quadctl.dynamics.state.flying_start` of a batch of vehicles, compiled once."""
    from quadctl.dynamics.state import flying_start

    return jax.jit(jax.vmap(flying_start, in_axes=(0, None)))


def _initial_states(scenario: Any, vehicles: Any) -> Any:
    """Return the initial states of stacked ``vehicles``: the scenario's own, or flying starts."""
    if scenario.x0 is not None:
        n = int(np.shape(jax.tree_util.tree_leaves(vehicles)[0])[0])
        return stack_trees([scenario.x0] * n)
    with jax.enable_x64(True):
        x0 = _flying_starts()(vehicles, scenario.reference)
        return jax.tree_util.tree_map(np.asarray, x0)


def control_every(rate_hz: float, dt: float) -> tuple[Any, float]:
    """Physics steps per controller update for a drawn controller rate, and the rate flown.

    The period ``1 / rate_hz`` is rounded to a whole number ``k >= 1`` of physics steps
    ``dt`` [s]; the rate flown is ``1 / (k dt)`` [Hz].

    Raises
    ------
    MonteCarloError
        If the drawn rate is not a positive finite number.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise MonteCarloError(f"a drawn controller rate must be positive, got {rate_hz!r} Hz")
    k = max(1, int(round(1.0 / (rate_hz * dt))))
    return np.int32(k), 1.0 / (k * dt)


def flight_seed(spec: CampaignSpec, index: int) -> int:
    """PRNG seed of draw ``index`` (turbulence and sensor noise)."""
    return montecarlo_of(spec).seed * 1_000_003 + index


def _flight_inputs(spec: CampaignSpec, index: int) -> tuple[Any, Any, dict[str, Any], Any]:
    """(vehicle, perturbation, drawn values, scenario) of draw ``index``.

    The scenario (reference, disturbance) is the nominal vehicle's, the same for every
    draw; the initial state is each draw's own (``scenario.initial_state(vehicle)``).
    """
    from quadctl.dynamics.wind import make_wind
    from quadctl.sim.perturbation import Perturbation

    mc = montecarlo_of(spec)
    dt = 1.0 / spec.rate_hz
    nominal = nominal_vehicle(spec)
    d = draw(mc.uncertainty, nominal, mc.seed, index)
    vehicle = apply_to_vehicle(nominal, d, mc.uncertainty)
    speed = d.values.get("wind_speed", 0.0)
    direction = math.radians(d.values.get("wind_direction", 0.0))
    steady = (speed * math.cos(direction), speed * math.sin(direction), 0.0)
    wind = make_wind(steady, turbulence_w20=speed if mc.turbulence else None, altitude=mc.altitude)
    if "wind_speed" not in mc.uncertainty and not mc.turbulence:
        wind = None  # no wind at all: the drag-free nominal plant
    delay = d.values.get("sensor_delay", spec.sensor_delay_s)
    steps = int(round(delay / dt))
    sensors = _sensors(mc.sensors, dt) if mc.sensors else None
    values = {**d.values, "sensor_delay": steps * dt}
    every = None
    if "controller_rate" in d.values:
        every, values["controller_rate"] = control_every(d.values["controller_rate"], dt)
    # a drawn mass, inertia or motor lag is a model error: the controller (and its mixer)
    # knows only the nominal vehicle, the plant flies the drawn one
    drawn_vehicle = any(name not in NON_VEHICLE for name in mc.uncertainty)
    pert = Perturbation(
        wind=wind,
        sensors=sensors,
        delay_steps=np.int32(steps),
        control_every=every,
        model=nominal if drawn_vehicle else None,
    )  # the Dryden filters: discretised on the host by simulate_batch (with_dryden)
    return vehicle, pert, values, stage_scenario(spec, mc.scenario_id)


def batch_size(spec: CampaignSpec) -> int:
    """Return the flights per batched call of the Monte Carlo.

    ``batch`` (at most ``flights``), rounded up to a multiple of the host devices so that
    every call splits over all of them.
    """
    mc = montecarlo_of(spec)
    devices = len(jax.local_devices())
    n = min(mc.batch, mc.flights)
    return -(-n // devices) * devices


def stage_sim_config(
    spec: CampaignSpec,
    scenario_id: str,
    label: str,
    *,
    max_sensor_delay: float,
    log_dt: float,
    control_dt: float | None = None,
) -> Any:
    """Return the ``SimConfig`` of entry ``label`` flying stage scenario ``scenario_id``.

    Parameters
    ----------
    spec
        The campaign.
    scenario_id
        The stage's scenario (sets the duration and the attitude-only mode).
    label
        The controller entry (sets the mixer priority and the feed-forward mode).
    max_sensor_delay
        Capacity of the delay line [s] for drawn or spiking delays.
    log_dt
        Logging period [s].
    control_dt
        Controller period [s]; default ``None``, the physics step.
    """
    from quadctl.sim.config import SimConfig

    sc = stage_scenario(spec, scenario_id)
    return SimConfig(
        duration=sc.duration,
        dt=1.0 / spec.rate_hz,
        control_dt=control_dt,
        sensor_delay=spec.sensor_delay_s,
        max_sensor_delay=max_sensor_delay,
        log_dt=log_dt,
        attitude_only=sc.attitude_only,
        mixer_priority=entry(spec, label).mixer_priority,
        feedforward=stage_run(spec, scenario_id, label).feedforward,
        precision=spec.precision,
    )


def sim_config(spec: CampaignSpec, label: str) -> Any:
    """Return the ``SimConfig`` every Monte Carlo flight of entry ``label`` shares."""
    mc = montecarlo_of(spec)
    return stage_sim_config(
        spec,
        mc.scenario_id,
        label,
        max_sensor_delay=mc.max_sensor_delay,
        log_dt=mc.log_dt,
        control_dt=mc.control_dt,
    )


# ----- fly and assess one batch ---------------------------------------------------------------
def flight_metrics(r: Any, bounds: Any) -> list[dict[str, Any]]:
    """Per-flight metrics of a batched result, judged against ``bounds``' success limits.

    ``r`` is a batched result (or a single flight, a batch of one); ``bounds`` has
    ``max_rms_error``, ``max_error`` [m] and ``max_saturation_time`` [s] (a
    :class:`~quadctl.campaigns.robustness_spec.MonteCarloSpec`); ``success`` is False when
    it has no saturation limit (the fault table judges survival itself).
    """
    pos, ref = np.asarray(r.pos_E), np.asarray(r.ref_pos_E)
    if pos.ndim == 2:  # a single flight: a batch of one
        pos, ref = pos[None], ref[None]
    err = np.linalg.norm(pos - ref, axis=-1)  # (B, T) [m]
    status = list(r.status_name) if isinstance(r.status_name, list) else [r.status_name]
    sat_all = np.atleast_1d(r.saturation_time)
    out = []
    for b in range(err.shape[0]):
        e = err[b]
        finite = np.all(np.isfinite(e))
        rms = float(np.sqrt(np.mean(e**2))) if finite else math.inf
        peak = float(np.max(e)) if finite else math.inf
        sat = float(sat_all[b])
        success = (
            str(status[b]) == "ok"
            and rms <= bounds.max_rms_error
            and peak <= bounds.max_error
            and sat <= getattr(bounds, "max_saturation_time", -math.inf)
        )
        out.append(
            {
                "status": str(status[b]),
                "rms_error": rms,
                "max_error": peak,
                "saturation_time": sat,
                "success": bool(success),
            }
        )
    return out


def _fly(
    spec: CampaignSpec, label: str, indices: list[int], size: int | None = None
) -> tuple[Any, list[Any]]:
    """Fly draws ``indices`` with entry ``label`` in one batched call of ``size`` flights.

    ``size`` defaults to :func:`batch_size`; the extra slots fly copies of the last draw.
    Returns (the batched SimResult of all ``size`` slots, the inputs of ``indices``).
    """
    from quadctl.sim.api import simulate_batch

    size = batch_size(spec) if size is None else size
    if not 0 < len(indices) <= size:
        raise MonteCarloError(f"a batch holds 1 to {size} draws, got {len(indices)}")
    inputs = [_flight_inputs(spec, i) for i in indices]
    padded = inputs + [inputs[-1]] * (size - len(inputs))
    seeds = [flight_seed(spec, i) for i in indices]
    seeds += [seeds[-1]] * (size - len(seeds))
    sc = inputs[0][3]
    vehicles = stack_trees([v for v, _, _, _ in padded])
    e = entry(spec, label)
    return simulate_batch(
        e.name,
        sc.reference,
        batched=("x0", "vehicle", "perturbation", "key"),
        vehicle=vehicles,
        gains=resolve_gains(e),
        x0=_initial_states(sc, vehicles),
        config=sim_config(spec, label),
        disturbance=sc.disturbance,
        perturbation=stack_trees([p for _, p, _, _ in padded]),
        seed=np.array(seeds, dtype=np.uint32),
        meta={"montecarlo": spec.name, "label": label},
        criteria=sc.criteria,  # the scenario's envelope, as every other run of it is judged
    ), inputs


def fly_batch(spec: CampaignSpec, label: str, indices: list[int]) -> list[dict[str, Any]]:
    """Fly and assess draws ``indices`` with entry ``label`` in one batched call.

    Each record holds the draw's metrics, its parameters and where it flew in the batch
    (``batch_size``, ``batch_slot``), which :func:`replay_draw` needs to reproduce it bit
    for bit.
    """
    size = batch_size(spec)
    r, inputs = _fly(spec, label, indices, size)
    recs = flight_metrics(r, montecarlo_of(spec))[: len(indices)]
    for slot, (rec, i, (_, _, values, _)) in enumerate(zip(recs, indices, inputs)):
        rec.update({"index": int(i), "params": values, "batch_size": size, "batch_slot": slot})
    return recs


# ----- the store ------------------------------------------------------------------------------
def batch_key(spec: CampaignSpec, label: str, indices: list[int], size: int) -> str:
    """Key of a stored batch: the entry's inputs, the stage's settings, the draws and size."""
    mc = montecarlo_of(spec)
    run = stage_run(spec, mc.scenario_id, label)
    what = {
        "stage": "montecarlo",
        "run": {k: v for k, v in dataclasses.asdict(run).items() if k != "run_id"},
        "uncertainty": {k: dataclasses.asdict(v) for k, v in sorted(mc.uncertainty.items())},
        "seed": mc.seed,
        "sensors": None
        if mc.sensors is None
        else (mc.sensors if not Path(mc.sensors).is_file() else file_digest(mc.sensors)),
        "wind": [mc.turbulence, mc.altitude],
        "log_dt": mc.log_dt,
        "control_dt": mc.control_dt,
        "max_sensor_delay": mc.max_sensor_delay,
        "success": [mc.max_rms_error, mc.max_error, mc.max_saturation_time],
        "indices": list(indices),
        "batch_size": size,
        **entry_inputs(spec, entry(spec, label), run.feedforward),
    }
    return hash_key(what)


def _label_dir(out: Path, label: str) -> Path:
    return inside(out, FLIGHTS_DIR, label)


def _from_json(rec: dict[str, Any]) -> dict[str, Any]:
    """Return a stored flight as it was flown: a non-finite error (stored as null) is inf."""
    return {k: (math.inf if k in _NON_FINITE and v is None else v) for k, v in rec.items()}


def stored_flights(out: Path, spec: CampaignSpec, label: str) -> tuple[list[dict[str, Any]], int]:
    """Return the intact stored flights of entry ``label`` flown with the current inputs.

    In draw order; and the number of stored batches left unread (other inputs, damaged).
    """
    folder = _label_dir(out, label)
    if not folder.is_dir():
        return [], 0
    flights: dict[int, dict[str, Any]] = {}
    stale = 0
    for d in sorted(p for p in folder.iterdir() if p.is_dir()):
        m, _ = read_record(d)
        ok = (
            m is not None
            and isinstance(m.get("indices"), list)
            and isinstance(m.get("batch_size"), int)
            and isinstance(m.get("flights"), list)
            and m.get("settings_key") == batch_key(spec, label, m["indices"], m["batch_size"])
        )
        if not ok:
            stale += 1
            continue
        for f in m["flights"]:
            flights.setdefault(int(f["index"]), _from_json(f))
    return [flights[i] for i in sorted(flights)], stale


def store_batch(out: Path, spec: CampaignSpec, label: str, recs: list[dict[str, Any]]) -> None:
    """Store one flown batch (a record of the campaign store, keyed by its inputs)."""
    indices = [int(r["index"]) for r in recs]
    size = int(recs[0]["batch_size"])
    key = batch_key(spec, label, indices, size)
    record = {"label": label, "indices": indices, "batch_size": size, "flights": recs}
    write_record(_label_dir(out, label) / f"{indices[0]:07d}-{key[:16]}", record, key)


# ----- the stage ------------------------------------------------------------------------------
def intervals(k: int, n: int) -> dict[str, Any]:
    """Success rate k/n with Wilson and Clopper-Pearson (exact) 95 % intervals."""
    if n == 0:
        return {
            "k": 0,
            "n": 0,
            "rate": math.nan,
            "wilson": (math.nan, math.nan),
            "clopper_pearson": (math.nan, math.nan),
        }
    t = stats.binomtest(k, n)
    w = t.proportion_ci(0.95, method="wilson")
    cp = t.proportion_ci(0.95, method="exact")
    return {
        "k": k,
        "n": n,
        "rate": k / n,
        "wilson": (float(w.low), float(w.high)),
        "clopper_pearson": (float(cp.low), float(cp.high)),
    }


def _stop(mc: Any, recs: list[dict[str, Any]]) -> bool:
    n = len(recs)
    if n >= mc.flights:
        return True
    if mc.ci_width <= 0 or n < mc.min_flights:
        return False
    lo, hi = intervals(sum(r["success"] for r in recs), n)["clopper_pearson"]
    return hi - lo < mc.ci_width


BatchRunner = Callable[[CampaignSpec, str, list[list[int]]], list[list[dict[str, Any]]]]


def local_runner(
    spec: CampaignSpec, label: str, batches: list[list[int]]
) -> list[list[dict[str, Any]]]:
    """Fly batches one after the other in this process (sharded over its host devices)."""
    return [fly_batch(spec, label, b) for b in batches]


def estimated_work(spec: CampaignSpec) -> int:
    """Physics steps x vehicles of every Monte Carlo flight of ``spec`` (padding included)."""
    mc = montecarlo_of(spec)
    steps = round(stage_scenario(spec, mc.scenario_id).duration * spec.rate_hz)
    calls = -(-mc.flights // mc.batch)
    return len(mc.controllers) * calls * batch_size(spec) * steps


def run_montecarlo(
    spec: CampaignSpec,
    out: str | Path,
    *,
    runner: BatchRunner = local_runner,
    parallel_batches: int = 1,
    progress: Callable[[str], None] | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Fly (or resume) every controller entry of the Monte Carlo; returns ``{label: flights}``.

    ``runner`` flies a list of batches (:func:`local_runner`, or the Ray backend of
    :mod:`quadctl.campaigns.montecarlo_ray`), ``parallel_batches`` at a time; between
    rounds the stopping rule is checked and the batches are stored, the output folder
    locked.

    Raises
    ------
    OutputError
        If ``out`` cannot be written or another command holds its lock.
    """
    mc = montecarlo_of(spec)
    out = prepare_out_dir(out)
    results: dict[str, list[dict[str, Any]]] = {}
    with locked(out):
        for label in mc.controllers:
            results[label] = _fly_entry(spec, out, label, runner, parallel_batches, progress)
    return results


def _fly_entry(
    spec: CampaignSpec,
    out: Path,
    label: str,
    runner: BatchRunner,
    parallel_batches: int,
    progress: Callable[[str], None] | None,
) -> list[dict[str, Any]]:
    """Fly (or resume) one entry's draws until its stopping rule holds; its flights."""
    mc = montecarlo_of(spec)
    recs, stale = stored_flights(out, spec, label)
    recs = [r for r in recs if r["index"] < mc.flights]
    if stale and progress:
        progress(
            f"{label}: {stale} stored Monte Carlo batches were flown with other inputs "
            "(or are damaged): not reused"
        )
    done = {r["index"] for r in recs}
    nxt = 0
    while not _stop(mc, recs):
        batches = []
        for _ in range(parallel_batches):
            idx = []
            while len(idx) < mc.batch and nxt < mc.flights:
                if nxt not in done:
                    idx.append(nxt)
                nxt += 1
            if idx:
                batches.append(idx)
        if not batches:
            break
        for new in runner(spec, label, batches):
            store_batch(out, spec, label, new)
            recs.extend(new)
            done.update(r["index"] for r in new)
        if progress:
            s = intervals(sum(r["success"] for r in recs), len(recs))
            progress(f"{label}: {len(recs)} flights, success {s['rate']:.3f}")
    return sorted(recs, key=lambda r: r["index"])


def read_flights(out: str | Path, spec: CampaignSpec) -> dict[str, list[dict[str, Any]]]:
    """Return the stored flights of every entry flown with the current inputs (none: left out)."""
    mc = montecarlo_of(spec)
    found = {}
    for label in mc.controllers:
        recs = [r for r in stored_flights(Path(out), spec, label)[0] if r["index"] < mc.flights]
        if recs:
            found[label] = recs
    return found


def summarise(mc: Any, flights: list[dict[str, Any]], worst: int = 5) -> dict[str, Any]:
    """Success rate with 95 % intervals, error percentiles, success per wind bin, worst draws."""
    n = len(flights)
    k = sum(f["success"] for f in flights)
    rms = np.array([f["rms_error"] for f in flights], dtype=float)
    finite = rms[np.isfinite(rms)]
    pct = {p: float(np.percentile(finite, p)) if finite.size else math.nan for p in (5, 50, 95, 99)}
    bins = []
    speeds = np.array([f["params"].get("wind_speed", 0.0) for f in flights])
    edges = mc.wind_bins
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = [f for f, s in zip(flights, speeds) if lo <= s < hi or (hi == edges[-1] and s == hi)]
        bins.append({"low": lo, "high": hi, **intervals(sum(f["success"] for f in sel), len(sel))})
    tolerated = 0.0
    for b in bins:  # empty bins (too few flights) neither extend nor end the range
        if not b["n"]:
            continue
        if b["rate"] < 0.9:
            break
        tolerated = b["high"]
    order = sorted(
        flights,
        key=lambda f: (f["success"], -(f["rms_error"] if math.isfinite(f["rms_error"]) else 1e300)),
    )
    return {
        **intervals(k, n),
        "rms_percentiles": pct,
        "wind_bins": bins,
        "wind_tolerated": tolerated,
        "worst": order[:worst],
        "failures": failure_reasons(mc, flights),
    }


def failure_reasons(mc: Any, flights: list[dict[str, Any]]) -> dict[str, int]:
    """Count the failed flights by reason; the counts add up to the failures.

    A flight whose status is not ``ok`` counts under its status; a flight that ended ``ok``
    but missed a success bound counts under the first bound it missed (RMS error, peak
    error, rotor saturation time, in that order, with the bound's value).
    """
    found: dict[str, int] = {}
    for f in flights:
        if f["success"]:
            continue
        if f["status"] != "ok":
            why = f["status"]
        elif not f["rms_error"] <= mc.max_rms_error:
            why = f"ok, RMS > {mc.max_rms_error:g} m"
        elif not f["max_error"] <= mc.max_error:
            why = f"ok, peak > {mc.max_error:g} m"
        else:
            why = f"ok, saturated > {mc.max_saturation_time:g} s"
        found[why] = found.get(why, 0) + 1
    return dict(sorted(found.items()))


def replay_draw(
    spec: CampaignSpec, label: str, index: int, stored: dict[str, Any] | None = None
) -> tuple[Any, dict[str, Any]]:
    """Fly draw ``index`` of entry ``label`` again; returns (SimResult, its metrics).

    With the ``stored`` record of the draw (from :func:`stored_flights`, holding
    ``batch_size`` and ``batch_slot``), the draw flies in a batch of the same size at the
    same slot, the other slots holding copies of it: the same compiled function on the same
    numbers, so the flight equals the stored one bit for bit (XLA's vectorised numerics
    depend on the batch layout, not on the other slots' values). Without it the draw flies
    alone (``simulate``), equal to rounding.

    Raises
    ------
    MonteCarloError
        If ``label`` is not an entry of the Monte Carlo or ``index`` is out of range.
    """
    from quadctl.sim.api import simulate

    mc = montecarlo_of(spec)
    if label not in mc.controllers:
        raise MonteCarloError(
            f"no controller labelled {label!r} in the Monte Carlo; have {list(mc.controllers)}"
        )
    if not 0 <= index < mc.flights:
        raise MonteCarloError(f"draw index must be in [0, {mc.flights}), got {index}")
    meta = {"montecarlo": spec.name, "label": label, "index": index}
    size, slot = (stored or {}).get("batch_size"), (stored or {}).get("batch_slot")
    if isinstance(size, int) and isinstance(slot, int) and 0 <= slot < size:
        rb, inputs = _fly(spec, label, [index], size)  # the other slots: copies of it
        m = flight_metrics(rb, mc)[slot]
        values = inputs[0][2]
        r = rb.run(slot)
        r.meta.update({**meta, "params": values, "batch_size": size, "batch_slot": slot})
        return r, {**m, "index": index, "params": values, "batch_size": size, "batch_slot": slot}
    vehicle, pert, values, sc = _flight_inputs(spec, index)
    e = entry(spec, label)
    r = simulate(
        e.name,
        sc.reference,
        vehicle=vehicle,
        gains=resolve_gains(e),
        x0=sc.x0,
        config=sim_config(spec, label),
        disturbance=sc.disturbance,
        perturbation=pert,
        seed=flight_seed(spec, index),
        meta={**meta, "params": values},
        criteria=sc.criteria,
    )
    m = flight_metrics(r, mc)[0]
    return r, {**m, "index": index, "params": values}
