"""Monte Carlo robustness campaigns: N perturbed flights per controller and gain set.

A spec (TOML, :func:`load_mc_spec`; shipped: ``robustness``) names a vehicle, a scenario,
the perturbations (steady wind with Dryden turbulence and drag, the IMU/motion-capture
model, parameter distributions of :mod:`quadctl.sim.uncertainty`), the success criteria and
the controllers. :func:`run_montecarlo` flies the draws in batches of :func:`batch_size`
(one ``simulate_batch`` call each: split over the host devices, each device flying its
share in chunks of ``sim.api.DEFAULT_CHUNK``; a batch of any size flies each draw as a
batch smaller than a chunk does, bit for bit, tested), appends one JSON line per flight to
``DIR/<label>/flights.jsonl`` after each batch (resumable: finished draws are skipped, a
killed run loses at most the batch in flight), and stops a
controller early once the 95 % Clopper-Pearson interval of its success rate is narrower
than ``stop.ci_width``. :func:`summarise` gives the success rate with Wilson and
Clopper-Pearson 95 % intervals (``scipy.stats.binomtest``), percentiles of the tracking
error, the success rate per wind-speed bin and the worst draws with their parameters; any
draw is flown again with :func:`replay_draw` (``quadctl montecarlo SPEC --replay
LABEL:INDEX``): draw ``i`` of seed ``s`` does not depend on the others, and flown in a
batch of its stored size at its stored slot it equals the stored flight bit for bit.

Success (``[success]``): run status ok (judged with the scenario's envelope,
``Scenario.criteria``, as ``quadctl simulate`` and the campaigns judge it: the figure-8's is
its 1 m amplitude), RMS position error <= ``max_rms_error`` [m], peak
position error <= ``max_error`` [m], rotor-saturation time <= ``max_saturation_time`` [s].
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np
from scipy import stats

from quadctl.core.errors import QuadctlError
from quadctl.core.pytree import stack_trees
from quadctl.sim.uncertainty import (
    NON_VEHICLE,
    Distribution,
    apply_to_vehicle,
    distribution_from_dict,
    draw,
)

FLIGHTS_FILE = "flights.jsonl"


class MonteCarloError(QuadctlError):
    """An invalid Monte Carlo spec or replay request."""


@dataclass(frozen=True)
class MCController:
    """One controller and gain set of a spec."""

    name: str
    label: str
    gains_file: str | None = None


@dataclass(frozen=True)
class MCSpec:
    """A Monte Carlo spec (see the module docstring); units SI, angles in degrees."""

    name: str
    controllers: tuple[MCController, ...]
    uncertainty: dict[str, Distribution]
    vehicle: str = "flyart"
    scenario: str = "figure8"
    omega: float | None = None
    duration: float = 10.0
    dt: float = 1e-3
    control_dt: float | None = None
    sensor_delay: float = 0.01
    max_sensor_delay: float = 0.02
    log_dt: float = 0.02
    flights: int = 100
    batch: int = 100
    seed: int = 0
    turbulence: bool = True
    altitude: float = 2.0
    sensors: str | None = None
    max_rms_error: float = 0.5
    max_error: float = 1.5
    max_saturation_time: float = 1.0
    ci_width: float = 0.0
    min_flights: int = 100
    wind_bins: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0)
    description: str = ""
    source: str = field(default="", compare=False)


_TOP = {
    "name",
    "description",
    "vehicle",
    "scenario",
    "omega",
    "duration",
    "dt",
    "control_dt",
    "sensor_delay",
    "max_sensor_delay",
    "log_dt",
    "flights",
    "batch",
    "seed",
    "sensors",
    "wind",
    "success",
    "stop",
    "uncertainty",
    "controllers",
    "wind_bins",
}


def _num(
    d: dict[str, Any], k: str, src: str, *, positive: bool = True, integer: bool = False
) -> Any:
    v = d[k]
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(v) or (v <= 0 if positive else v < 0):
        kind = (
            "a positive integer"
            if integer
            else ("a positive number" if positive else "a number >= 0")
        )
        raise MonteCarloError(f"{src}: '{k}' must be {kind}, got {v!r}")
    return int(v) if integer else float(v)


def mc_spec_from_dict(d: dict[str, Any], source: str = "spec") -> MCSpec:
    """Validate a Monte Carlo spec table.

    Raises
    ------
    MonteCarloError
        Unknown keys, missing controllers, non-positive numbers, unknown controllers,
        scenario or sensors, invalid distributions.
    """
    from quadctl.controllers import get_controller
    from quadctl.sim.scenarios import SCENARIOS
    from quadctl.sim.uncertainty import UncertaintyError

    unknown = sorted(set(d) - _TOP)
    if unknown:
        raise MonteCarloError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(_TOP)}")
    kw: dict[str, Any] = {}
    for k in (
        "duration",
        "dt",
        "log_dt",
        "omega",
        "control_dt",
        "max_sensor_delay",
        "sensor_delay",
    ):
        if k in d:
            kw[k] = _num(d, k, source, positive=k != "sensor_delay")
    for k in ("flights", "batch"):
        if k in d:
            kw[k] = _num(d, k, source, integer=True)
    if "seed" in d:
        if isinstance(d["seed"], bool) or not isinstance(d["seed"], int) or d["seed"] < 0:
            raise MonteCarloError(f"{source}: 'seed' must be an integer >= 0")
        kw["seed"] = d["seed"]
    for k in ("name", "description", "vehicle", "scenario", "sensors"):
        if k in d:
            if not isinstance(d[k], str):
                raise MonteCarloError(f"{source}: '{k}' must be a string")
            kw[k] = d[k]
    if kw.get("scenario", "figure8") not in SCENARIOS:
        raise MonteCarloError(
            f"{source}: unknown scenario {kw['scenario']!r}; known: {', '.join(SCENARIOS)}"
        )
    wind = d.get("wind", {})
    if not isinstance(wind, dict) or set(wind) - {"turbulence", "altitude"}:
        raise MonteCarloError(f"{source}: [wind] takes 'turbulence' (bool) and 'altitude' (m)")
    if "turbulence" in wind:
        if not isinstance(wind["turbulence"], bool):
            raise MonteCarloError(f"{source}: wind.turbulence must be true or false")
        kw["turbulence"] = wind["turbulence"]
    if "altitude" in wind:
        kw["altitude"] = _num(wind, "altitude", source)
    succ = d.get("success", {})
    allowed_s = {"max_rms_error", "max_error", "max_saturation_time"}
    if not isinstance(succ, dict) or set(succ) - allowed_s:
        raise MonteCarloError(f"{source}: [success] takes {sorted(allowed_s)}")
    for k in succ:
        kw[k] = _num(succ, k, source, positive=k != "max_saturation_time")
    stop = d.get("stop", {})
    if not isinstance(stop, dict) or set(stop) - {"ci_width", "min_flights"}:
        raise MonteCarloError(f"{source}: [stop] takes 'ci_width' and 'min_flights'")
    if "ci_width" in stop:
        kw["ci_width"] = _num(stop, "ci_width", source, positive=False)
    if "min_flights" in stop:
        kw["min_flights"] = _num(stop, "min_flights", source, integer=True)
    if "wind_bins" in d:
        b = d["wind_bins"]
        if (
            not isinstance(b, list)
            or len(b) < 2
            or any(not isinstance(x, (int, float)) for x in b)
            or sorted(b) != b
        ):
            raise MonteCarloError(
                f"{source}: 'wind_bins' must be an increasing list of speeds [m/s]"
            )
        kw["wind_bins"] = tuple(float(x) for x in b)
    unc_raw = d.get("uncertainty", {})
    if not isinstance(unc_raw, dict):
        raise MonteCarloError(f"{source}: [uncertainty] must be a table")
    try:
        unc = {k: distribution_from_dict(k, v) for k, v in unc_raw.items()}
    except UncertaintyError as exc:
        raise MonteCarloError(f"{source}: {exc}") from None
    rate = unc.get("controller_rate")
    if rate is not None:
        if rate.relative or not rate.bounds[0] > 0:
            raise MonteCarloError(
                f"{source}: uncertainty 'controller_rate' is absolute [Hz] with a positive lower "
                "bound (uniform or truncnormal with low > 0)"
            )
        if kw.get("control_dt") not in (None, kw.get("dt", 1e-3)):
            raise MonteCarloError(
                f"{source}: a drawn 'controller_rate' needs the controller at the physics "
                "step: leave 'control_dt' out"
            )
    ctrls = d.get("controllers")
    if not isinstance(ctrls, list) or not ctrls:
        raise MonteCarloError(f"{source}: give at least one [[controllers]] entry (name = ...)")
    entries = []
    for c in ctrls:
        if not isinstance(c, dict) or "name" not in c or set(c) - {"name", "label", "gains_file"}:
            raise MonteCarloError(
                f"{source}: a [[controllers]] entry takes name, label, gains_file"
            )
        try:
            get_controller(c["name"])
        except QuadctlError as exc:
            raise MonteCarloError(f"{source}: {exc}") from None
        gf = c.get("gains_file")
        if gf is not None and not isinstance(gf, str):
            raise MonteCarloError(f"{source}: 'gains_file' must be a path")
        entries.append(MCController(name=c["name"], label=c.get("label", c["name"]), gains_file=gf))
    labels = [e.label for e in entries]
    if len(set(labels)) != len(labels):
        raise MonteCarloError(f"{source}: controller labels must be unique, got {labels}")
    for e in entries:
        if not e.label.replace("-", "").replace("_", "").isalnum():
            raise MonteCarloError(
                f"{source}: label {e.label!r} may hold letters, digits, - and _ only"
            )
    return MCSpec(
        controllers=tuple(entries), uncertainty=unc, source=source, **{"name": "custom", **kw}
    )


def list_mc_presets() -> list[str]:
    """Names of the shipped Monte Carlo specs."""
    files = resources.files("quadctl.campaigns").joinpath("montecarlo_presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


def load_mc_spec(name_or_path: str | Path) -> MCSpec:
    """Load a shipped spec by name (``robustness``) or a TOML file by path."""
    s = str(name_or_path)
    if s in list_mc_presets():
        text = (
            resources.files("quadctl.campaigns")
            .joinpath("montecarlo_presets", f"{s}.toml")
            .read_text()
        )
        src = f"Monte Carlo preset '{s}'"
    else:
        p = Path(s)
        if not p.is_file():
            raise MonteCarloError(
                f"Monte Carlo spec '{s}' is neither a preset ({', '.join(list_mc_presets())}) nor "
                f"a file"
            )
        text, src = p.read_text(), str(p)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MonteCarloError(f"{src}: not valid TOML ({exc})") from None
    return mc_spec_from_dict(d, src)


# ----- one batch of draws ---------------------------------------------------------------------
def _gains(entry: MCController) -> Any:
    from quadctl.controllers import get_controller
    from quadctl.controllers.gain_presets import resolve_gains_path
    from quadctl.controllers.gains import load_gains

    ctrl = get_controller(entry.name)
    if entry.gains_file is None:
        return ctrl.default_gains()
    return load_gains(entry.name, resolve_gains_path(entry.gains_file))


@functools.lru_cache(maxsize=8)
def _nominal_vehicle(name: str) -> Any:
    """Return the spec's vehicle, loaded and validated once per process."""
    from quadctl.vehicle import load_vehicle

    return load_vehicle(name)


@functools.lru_cache(maxsize=8)
def _scenario(name: str, vehicle: str, omega: float | None, duration: float) -> Any:
    """Return the spec's scenario, built once for the nominal vehicle (every flight's)."""
    from quadctl.sim.scenarios import build_scenario

    return build_scenario(name, _nominal_vehicle(vehicle), omega=omega, duration=duration)


@functools.lru_cache(maxsize=8)
def _sensors(name: str, dt: float) -> Any:
    """Return the spec's sensor model, loaded once per process."""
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


def _flight_inputs(spec: MCSpec, index: int) -> tuple[Any, Any, dict[str, Any], Any]:
    """(vehicle, perturbation, drawn values, scenario) of draw ``index``.

    The scenario (reference, disturbance) is the nominal vehicle's, the same for every
    draw; the initial state is each draw's own (``scenario.initial_state(vehicle)``).
    """
    from quadctl.dynamics.wind import make_wind
    from quadctl.sim.perturbation import Perturbation

    nominal = _nominal_vehicle(spec.vehicle)
    d = draw(spec.uncertainty, nominal, spec.seed, index)
    vehicle = apply_to_vehicle(nominal, d, spec.uncertainty)
    speed = d.values.get("wind_speed", 0.0)
    direction = math.radians(d.values.get("wind_direction", 0.0))
    steady = (speed * math.cos(direction), speed * math.sin(direction), 0.0)
    wind = make_wind(
        steady, turbulence_w20=speed if spec.turbulence else None, altitude=spec.altitude
    )
    if "wind_speed" not in spec.uncertainty and not spec.turbulence:
        wind = None  # no wind at all: the drag-free nominal plant
    delay = d.values.get("sensor_delay", spec.sensor_delay)
    steps = int(round(delay / spec.dt))
    sensors = _sensors(spec.sensors, spec.dt) if spec.sensors else None
    values = {**d.values, "sensor_delay": steps * spec.dt}
    every = None
    if "controller_rate" in d.values:
        every, values["controller_rate"] = control_every(d.values["controller_rate"], spec.dt)
    # a drawn mass, inertia or motor lag is a model error: the controller (and its mixer)
    # knows only the nominal vehicle, the plant flies the drawn one
    drawn_vehicle = any(name not in NON_VEHICLE for name in spec.uncertainty)
    pert = Perturbation(
        wind=wind,
        sensors=sensors,
        delay_steps=np.int32(steps),
        control_every=every,
        model=nominal if drawn_vehicle else None,
    )  # the Dryden filters: discretised on the host by simulate_batch (with_dryden)
    sc = _scenario(spec.scenario, spec.vehicle, spec.omega, spec.duration)
    return vehicle, pert, values, sc


def batch_size(spec: MCSpec) -> int:
    """Return the flights per batched call of ``spec``.

    ``spec.batch`` (at most ``spec.flights``), rounded up to a multiple of the host
    devices so that every call splits over all of them.

    Every call of a spec has this size (a shorter last or resumed batch is padded with
    copies of its last draw, dropped afterwards): one compiled function per controller,
    and the layout a stored flight needs to be replayed bit for bit.
    """
    devices = len(jax.local_devices())
    n = min(spec.batch, spec.flights)
    return -(-n // devices) * devices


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


def sim_config(spec: MCSpec) -> Any:
    """Return the ``SimConfig`` every flight of ``spec`` shares."""
    from quadctl.sim.config import SimConfig

    return SimConfig(
        duration=spec.duration,
        dt=spec.dt,
        control_dt=spec.control_dt,
        sensor_delay=spec.sensor_delay,
        max_sensor_delay=spec.max_sensor_delay,
        log_dt=spec.log_dt,
    )


def _metrics(r: Any, spec: MCSpec) -> list[dict[str, Any]]:
    """Per-flight metrics of a batched result."""
    err = np.linalg.norm(r.pos_E - r.ref_pos_E, axis=-1)  # (B, T)
    status = np.atleast_1d(r.status_name if isinstance(r.status_name, list) else [r.status_name])
    out = []
    for b in range(err.shape[0]):
        e = err[b]
        finite = np.all(np.isfinite(e))
        rms = float(np.sqrt(np.mean(e**2))) if finite else math.inf
        peak = float(np.max(e)) if finite else math.inf
        sat = float(np.atleast_1d(r.saturation_time)[b])
        ok = str(status[b]) == "ok"
        success = (
            ok
            and rms <= spec.max_rms_error
            and peak <= spec.max_error
            and sat <= spec.max_saturation_time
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
    spec: MCSpec, entry: MCController, indices: list[int], size: int | None = None
) -> tuple[Any, list[Any]]:
    """Fly draws ``indices`` in one batched call of ``size`` flights.

    ``size`` defaults to :func:`batch_size`; the extra slots fly copies of the last draw.
    Returns (the batched SimResult of all ``size`` slots, the inputs of ``indices``). The
    call goes through ``simulate_batch``: split over the host devices, each flying its
    share in chunks (``sim.api.DEFAULT_CHUNK``) once it exceeds a chunk.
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
    r = simulate_batch(
        entry.name,
        sc.reference,
        batched=("x0", "vehicle", "perturbation", "key"),
        vehicle=vehicles,
        gains=_gains(entry),
        x0=_initial_states(sc, vehicles),
        config=sim_config(spec),
        disturbance=sc.disturbance,
        perturbation=stack_trees([p for _, p, _, _ in padded]),
        seed=np.array(seeds, dtype=np.uint32),
        meta={"montecarlo": spec.name, "label": entry.label},
        criteria=sc.criteria,  # the scenario's envelope, as every other run of it is judged
    )
    return r, inputs


def flight_seed(spec: MCSpec, index: int) -> int:
    """PRNG seed of draw ``index`` (turbulence and sensor noise)."""
    return spec.seed * 1_000_003 + index


def fly_batch(spec: MCSpec, entry: MCController, indices: list[int]) -> list[dict[str, Any]]:
    """Fly draws ``indices`` of ``spec`` with controller ``entry`` in one batched call.

    Each record holds the draw's metrics, its parameters and where it flew in the batch
    (``batch_size``, ``batch_slot``), which :func:`replay_draw` needs to reproduce it bit
    for bit.
    """
    size = batch_size(spec)
    r, inputs = _fly(spec, entry, indices, size)
    recs = _metrics(r, spec)[: len(indices)]
    for slot, (rec, i, (_, _, values, _)) in enumerate(zip(recs, indices, inputs)):
        rec.update({"index": int(i), "params": values, "batch_size": size, "batch_slot": slot})
    return recs


# ----- the campaign -----------------------------------------------------------------------------
def read_flights(out: Path, label: str) -> list[dict[str, Any]]:
    """Return the flights stored for ``label`` (a truncated last line is ignored)."""
    p = out / label / FLIGHTS_FILE
    if not p.is_file():
        return []
    recs = []
    for line in p.read_text().splitlines():
        try:
            recs.append(json.loads(line))
        except ValueError:
            continue
    return recs


def _append(out: Path, label: str, recs: list[dict[str, Any]]) -> None:
    d = out / label
    d.mkdir(parents=True, exist_ok=True)
    with open(d / FLIGHTS_FILE, "a") as fh:
        for r in recs:
            fh.write(json.dumps(r, sort_keys=True, allow_nan=True) + "\n")
        fh.flush()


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


def _stop(spec: MCSpec, recs: list[dict[str, Any]]) -> bool:
    n = len(recs)
    if n >= spec.flights:
        return True
    if spec.ci_width <= 0 or n < spec.min_flights:
        return False
    lo, hi = intervals(sum(r["success"] for r in recs), n)["clopper_pearson"]
    return hi - lo < spec.ci_width


BatchRunner = Callable[[MCSpec, MCController, list[list[int]]], list[list[dict[str, Any]]]]


def local_runner(
    spec: MCSpec, entry: MCController, batches: list[list[int]]
) -> list[list[dict[str, Any]]]:
    """Fly batches one after the other in this process (sharded over its host devices)."""
    return [fly_batch(spec, entry, b) for b in batches]


def run_montecarlo(
    spec: MCSpec,
    out: str | Path,
    *,
    runner: BatchRunner = local_runner,
    parallel_batches: int = 1,
    progress: Callable[[str], None] | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Fly (or resume) every controller of ``spec``; returns ``{label: flights}``.

    ``runner`` flies a list of batches (:func:`local_runner`, or the Ray backend of
    :mod:`quadctl.campaigns.montecarlo_ray`), ``parallel_batches`` at a time; between
    rounds the early-stopping rule is checked and the flights are appended to the store.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.json").write_text(json.dumps(_spec_json(spec), indent=1, sort_keys=True))
    results: dict[str, list[dict[str, Any]]] = {}
    for entry in spec.controllers:
        recs = read_flights(out, entry.label)
        done = {r["index"] for r in recs}
        nxt = 0
        while not _stop(spec, recs):
            batches = []
            for _ in range(parallel_batches):
                idx = []
                while len(idx) < spec.batch and nxt < spec.flights:
                    if nxt not in done:
                        idx.append(nxt)
                    nxt += 1
                if idx:
                    batches.append(idx)
            if not batches:
                break
            for new in runner(spec, entry, batches):
                _append(out, entry.label, new)
                recs.extend(new)
                done.update(r["index"] for r in new)
            if progress:
                s = intervals(sum(r["success"] for r in recs), len(recs))
                progress(f"{entry.label}: {len(recs)} flights, success {s['rate']:.3f}")
        results[entry.label] = sorted(recs, key=lambda r: r["index"])
    return results


def _spec_json(spec: MCSpec) -> dict[str, Any]:
    d = dataclasses.asdict(spec)
    d["uncertainty"] = {k: dataclasses.asdict(v) for k, v in spec.uncertainty.items()}
    d["controllers"] = [dataclasses.asdict(c) for c in spec.controllers]
    return d


def summarise(spec: MCSpec, flights: list[dict[str, Any]], worst: int = 5) -> dict[str, Any]:
    """Success rate with 95 % intervals, error percentiles, success per wind bin, worst draws."""
    n = len(flights)
    k = sum(f["success"] for f in flights)
    rms = np.array([f["rms_error"] for f in flights], dtype=float)
    finite = rms[np.isfinite(rms)]
    pct = {p: float(np.percentile(finite, p)) if finite.size else math.nan for p in (5, 50, 95, 99)}
    bins = []
    speeds = np.array([f["params"].get("wind_speed", 0.0) for f in flights])
    edges = spec.wind_bins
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
        "failures": {
            s: sum(1 for f in flights if f["status"] == s)
            for s in sorted({f["status"] for f in flights})
        },
    }


def replay_draw(
    spec: MCSpec, label: str, index: int, stored: dict[str, Any] | None = None
) -> tuple[Any, dict[str, Any]]:
    """Fly draw ``index`` of controller ``label`` again; returns (SimResult, its metrics).

    With the ``stored`` record of the draw (from :func:`read_flights`, holding
    ``batch_size`` and ``batch_slot``), the draw flies in a batch of the same size at the
    same slot, the other slots holding copies of it: the same compiled function on the same
    numbers, so the flight equals the Monte Carlo's bit for bit (XLA's vectorised numerics
    depend on the batch layout, not on the other slots' values). Without it the draw flies
    alone (``simulate``), equal to rounding.
    """
    from quadctl.sim.api import simulate

    entry = next((c for c in spec.controllers if c.label == label), None)
    if entry is None:
        raise MonteCarloError(
            f"no controller labelled {label!r} in the spec; have "
            f"{[c.label for c in spec.controllers]}"
        )
    if not 0 <= index < spec.flights:
        raise MonteCarloError(f"draw index must be in [0, {spec.flights}), got {index}")
    meta = {"montecarlo": spec.name, "label": label, "index": index}
    size, slot = (stored or {}).get("batch_size"), (stored or {}).get("batch_slot")
    if isinstance(size, int) and isinstance(slot, int) and 0 <= slot < size:
        rb, inputs = _fly(spec, entry, [index], size)  # the other slots: copies of it
        m = _metrics(rb, spec)[slot]
        values = inputs[0][2]
        r = rb.run(slot)
        r.meta.update({**meta, "params": values, "batch_size": size, "batch_slot": slot})
        return r, {**m, "index": index, "params": values, "batch_size": size, "batch_slot": slot}
    vehicle, pert, values, sc = _flight_inputs(spec, index)
    r = simulate(
        entry.name,
        sc.reference,
        vehicle=vehicle,
        gains=_gains(entry),
        x0=sc.x0,
        config=sim_config(spec),
        disturbance=sc.disturbance,
        perturbation=pert,
        seed=flight_seed(spec, index),
        meta={**meta, "params": values},
        criteria=sc.criteria,
    )
    m = _metrics(_Batched1(r), spec)[0]
    return r, {**m, "index": index, "params": values}


class _Batched1:
    """A single result seen as a batch of one (for :func:`_metrics`)."""

    def __init__(self, r: Any) -> None:
        self.pos_E = r.pos_E[None]
        self.ref_pos_E = r.ref_pos_E[None]
        self.status_name = [r.status_name]
        self.saturation_time = np.atleast_1d(r.saturation_time)
