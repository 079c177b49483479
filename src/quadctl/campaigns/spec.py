"""Campaigns as data.

A TOML file naming a vehicle, controllers (with gain sets), scenarios (with parameters), settings
and the metrics to report.

Every key is checked before any run starts, by a pydantic schema (:class:`CampaignFile`)
and then against the registries and the simulator's own rules; a bad key, type or value,
an unknown controller or scenario, or settings a run would refuse fail with one message
naming the file, the key and the rule. Every name that becomes a path (the campaign's
``name``, a scenario ``id``, a controller ``label``) is a safe slug. A scenario entry whose
``omega_rad_s`` or ``amplitude_deg`` is a list expands into one run per value (a sweep).
A campaign may carry ``[montecarlo]`` and ``[faults]`` sections (the same schema,
:mod:`quadctl.campaigns.robustness_spec`): perturbed flights and the fault-survival table of
one of its scenarios, stages of the same pipeline (:mod:`quadctl.campaigns.robustness`).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, StringConstraints

from quadctl.actuators.mixer import DEFAULT_PRIORITY, PRIORITIES
from quadctl.campaigns.robustness_spec import (
    FaultsSpec,
    FaultsTable,
    MonteCarloSpec,
    MonteCarloTable,
    faults_spec,
    montecarlo_spec,
)
from quadctl.core.errors import QuadctlError
from quadctl.core.schema import (
    SLUG_PATTERN,
    FileModel,
    ShortText,
    Slug,
    finite,
    parse_toml,
    path_exists,
    quote,
    read_package_text,
    read_text,
    validate,
)
from quadctl.references.feedforward import DEFAULT_MODE as DEFAULT_FEEDFORWARD, MODES as FEEDFORWARD
from quadctl.references.piecewise import FIT_TOLERANCE_M, FIT_TOLERANCE_RAD
from quadctl.sim.config import MAX_DELAY, MAX_RATE_HZ, MIN_RATE_HZ
from quadctl.vehicle.params import VehicleParams


class CampaignError(QuadctlError):
    """A campaign file is invalid; the message names the offending key or value."""


@dataclass(frozen=True)
class ControllerEntry:
    """A controller of the campaign and its gain set."""

    name: str
    label: str
    gains_file: str | None = None
    gains: dict[str, float] = field(default_factory=dict)
    mixer_priority: str = DEFAULT_PRIORITY
    """Saturation priority of the mixer (``quadctl.actuators.mixer``)."""
    feedforward: str | None = None
    """Reference feed-forward of this entry (``quadctl.references.feedforward``); None: the
    scenario's (default ``rate+acc``)."""


@dataclass(frozen=True)
class RunSpec:
    """One run: a controller flying one scenario with its parameters."""

    run_id: str
    scenario_id: str
    scenario: str
    controller: str
    amplitude_deg: float | None
    omega_rad_s: float | None
    duration_s: float | None
    feedforward: str = DEFAULT_FEEDFORWARD
    """Reference feed-forward of the run: the controller entry's, else the scenario's."""
    reference_file: str | None = None
    """Reference file flown instead of a named scenario (``scenario == "reference"``)."""
    reference_kind: str = "waypoints"
    """"waypoints" (minimum snap) or "samples" (smoothing spline)."""
    reference_tolerance_m: float = FIT_TOLERANCE_M
    """Samples: RMS fit residual allowed per position axis [m]."""
    reference_tolerance_rad: float = FIT_TOLERANCE_RAD
    """Samples: RMS fit residual allowed for yaw [rad]."""
    reference_sha256: str | None = None
    """Digest of the reference file's contents (an edited file is flown again)."""

    def key(self) -> str:
        """Stable hash of the run's settings (a resumed campaign only reuses equal runs)."""
        return hashlib.sha256(json.dumps(self.__dict__, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign."""

    name: str
    description: str
    vehicle: str
    rate_hz: float
    sensor_delay_s: float
    log_rate_hz: float
    controllers: tuple[ControllerEntry, ...]
    runs: tuple[RunSpec, ...]
    metrics: tuple[str, ...]
    source: str
    scenario_ids: tuple[str, ...]
    notes: str = ""
    precision: str = "float64"
    """Floating-point precision of every run (``SimConfig.precision``); the CLI's
    ``--precision`` sets it."""
    montecarlo: MonteCarloSpec | None = None
    """The ``[montecarlo]`` stage (``quadctl.campaigns.robustness``), or None."""
    faults: FaultsSpec | None = None
    """The ``[faults]`` stage (``quadctl.campaigns.robustness``), or None."""
    stage_runs: dict[str, RunSpec] = field(default_factory=dict, compare=False)
    """The run each robustness stage perturbs, per controller label: its scenario entry
    flown by that entry (``[montecarlo]`` and ``[faults]`` fly one scenario each; the same
    scenario for both unless they name others)."""


REFERENCE_SCENARIO = "reference"
"""Scenario name of a run that flies a reference file."""

KNOWN_METRICS = {
    "rise_time_s",
    "overshoot_pct",
    "settling_time_s",
    "steady_state_error_deg",
    "rms",
    "peak",
    "phase_lag_s",
    "phase_lag_deg",
    "amplitude_ratio",
    "saturation_time_s",
    "status",
    "recovered",
    "position_rms_m",
    "final_error_m",
    "time_to_level_s",
    "altitude_lost_m",
    "final_position_error_m",
}
MAX_SWEEP = 64
"""Most values in one ``amplitude_deg`` or ``omega_rad_s`` sweep."""
MAX_RUNS = 10_000
"""Most runs in one campaign."""
RUN_ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+@-]{0,200}$")
"""What a run id (a folder name under ``runs/``) may look like: built from slugs and numbers."""

_Name = Annotated[str, StringConstraints(min_length=1, max_length=64)]
_Sweep = Annotated[list[finite(-1e6, 1e6)], Field(min_length=1, max_length=MAX_SWEEP)]


class SettingsTable(FileModel):
    """``[settings]``: rates and delay, with the bounds ``SimConfig`` enforces."""

    rate_hz: finite(MIN_RATE_HZ, MAX_RATE_HZ) = 1000.0
    sensor_delay_s: finite(0.0, MAX_DELAY) = 0.01
    log_rate_hz: finite(gt=0.0) = 200.0


class ControllerTable(FileModel):
    """One ``[[controllers]]`` entry."""

    name: _Name
    label: Slug | None = None
    gains_file: Annotated[str, StringConstraints(min_length=1, max_length=4096)] | None = None
    gains: dict[str, Any] = {}
    mixer_priority: Literal[PRIORITIES] = DEFAULT_PRIORITY  # type: ignore[valid-type]
    feedforward: Literal[FEEDFORWARD] | None = None  # type: ignore[valid-type]


class ReferenceTable(FileModel):
    """``reference = { file = ..., kind = ..., tolerance_m = ..., tolerance_rad = ... }``."""

    file: Annotated[str, StringConstraints(min_length=1, max_length=4096)]
    kind: _Name = "waypoints"
    tolerance_m: finite(0.0, 1e3) = FIT_TOLERANCE_M
    tolerance_rad: finite(0.0, 10.0) = FIT_TOLERANCE_RAD


class ScenarioTable(FileModel):
    """One ``[[scenarios]]`` entry; a list of amplitudes or frequencies is a sweep."""

    id: Slug | None = None
    scenario: _Name | None = None
    reference: ReferenceTable | None = None
    amplitude_deg: finite(-1e6, 1e6) | _Sweep | None = None
    omega_rad_s: finite(-1e6, 1e6) | _Sweep | None = None
    duration_s: finite(gt=0.0) | None = None
    controllers: Annotated[list[_Name], Field(min_length=1)] | None = None
    feedforward: Literal[FEEDFORWARD] = DEFAULT_FEEDFORWARD  # type: ignore[valid-type]


class CampaignFile(FileModel):
    """Schema of a campaign file (see the module docstring)."""

    name: Slug
    description: ShortText = ""
    notes: ShortText = ""
    vehicle: Annotated[str, StringConstraints(min_length=1, max_length=4096)] = "flyart"
    settings: SettingsTable = SettingsTable()
    controllers: Annotated[list[ControllerTable], Field(min_length=1)]
    scenarios: Annotated[list[ScenarioTable], Field(min_length=1)]
    metrics: list[_Name] | None = None
    montecarlo: MonteCarloTable | None = None
    faults: FaultsTable | None = None


def _campaign_folder(src: str) -> Path:
    """Folder a campaign's relative paths start from (the presets folder for shipped ones)."""
    p = Path(src)
    if p.is_file():
        return p.resolve().parent
    return Path(str(resources.files("quadctl.campaigns").joinpath("presets"))).resolve()


def _reference_entry(ref: ReferenceTable, src: str, where: str) -> dict[str, Any]:
    """Validate ``reference = { file = ..., kind = ..., tolerance_m = ..., tolerance_rad = ... }``.

    The file is read relative to the campaign file's folder and must lie inside it (after
    resolving links), so that a campaign cannot read files elsewhere; it is loaded here,
    so that its defects stop the campaign before any run.
    """
    from quadctl.references.files import KINDS, load_reference

    kind, tol_m, tol_rad = ref.kind, ref.tolerance_m, ref.tolerance_rad
    if kind not in KINDS:
        raise CampaignError(f"{where}.kind': expected one of {list(KINDS)}, got {quote(kind)}")
    folder = _campaign_folder(src)
    try:
        path = (folder / ref.file).resolve()
    except (OSError, ValueError):
        raise CampaignError(f"{where}.file': {quote(ref.file)} is not a usable path") from None
    if not path.is_relative_to(folder):
        raise CampaignError(
            f"{where}.file': {quote(ref.file)} is outside the campaign's folder {folder}; "
            "put reference files beside the campaign file (or below it)"
        )
    try:
        load_reference(path, kind, tolerance_m=tol_m, tolerance_rad=tol_rad)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except QuadctlError as exc:
        raise CampaignError(f"{where}': {exc}") from None
    except (OSError, ValueError) as exc:
        raise CampaignError(
            f"{where}': cannot read {quote(str(path))}: {type(exc).__name__}"
        ) from None
    return {
        "reference_file": str(path),
        "reference_kind": kind,
        "reference_tolerance_m": tol_m,
        "reference_tolerance_rad": tol_rad,
        "reference_sha256": digest,
    }


def list_campaigns() -> list[str]:
    """Names of the shipped campaigns."""
    files = resources.files("quadctl.campaigns").joinpath("presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


def load_campaign(name_or_path: str | Path) -> CampaignSpec:
    """Load a shipped campaign by name (``thesis``, ``envelope``) or a TOML file, validated.

    Parameters
    ----------
    name_or_path
        A shipped campaign's name or the path of a campaign TOML file.

    Returns
    -------
    CampaignSpec
        The validated campaign.

    Raises
    ------
    CampaignError
        On a malformed file, an unknown key, controller, scenario or metric, or a bad value.
    """
    s = str(name_or_path)
    if s in list_campaigns():
        text = read_package_text("quadctl.campaigns", "presets", f"{s}.toml")
        src = f"campaign '{s}'"
    else:
        if not path_exists(s):
            raise CampaignError(
                f"campaign {quote(s)} is neither a shipped campaign "
                f"({', '.join(list_campaigns())}) nor a file"
            )
        text, src = read_text(s, CampaignError, "campaign")
        src = str(s) if len(str(s)) <= 200 else src
    return campaign_from_dict(parse_toml(text, src, CampaignError), src)


def campaign_from_dict(doc: Any, src: str = "campaign") -> CampaignSpec:
    """Validate a parsed campaign document (see :func:`load_campaign`).

    Every rule a run would meet later is checked here: the schema (types, unknown keys,
    safe names for everything that becomes a path), the controllers, gains and gains
    files, the scenarios and the parameters they use, and the simulation settings of each
    run (rates, delay and log period as ``SimConfig`` checks them, bounded work).

    Raises
    ------
    CampaignError
        Naming the file, the key and the rule.
    """
    from quadctl.vehicle import load_vehicle

    _refuse_former_montecarlo_spec(doc, src)
    m = validate(CampaignFile, doc, src, CampaignError)
    try:
        vehicle = load_vehicle(m.vehicle)
    except QuadctlError as exc:
        raise CampaignError(f"{src}: key 'vehicle': {exc}") from None
    st = m.settings
    ctrls = _controller_entries(m, src)
    names = [c.label for c in ctrls]
    entry_of = {c.label: c for c in ctrls}
    runs, ids, scenario_of = _scenario_runs(m, src, vehicle, entry_of)
    _check_run_list(runs, src)
    metrics = tuple(m.metrics if m.metrics is not None else sorted(KNOWN_METRICS))
    bad = sorted(set(metrics) - KNOWN_METRICS)
    if bad:
        raise CampaignError(
            f"{src}: key 'metrics': unknown metric(s) {_short(bad)}; known: {sorted(KNOWN_METRICS)}"
        )
    stages = _robustness_stages(m, src, vehicle, ids, names, runs, entry_of, scenario_of)
    return CampaignSpec(
        name=m.name,
        description=m.description,
        vehicle=m.vehicle,
        rate_hz=st.rate_hz,
        sensor_delay_s=st.sensor_delay_s,
        log_rate_hz=st.log_rate_hz,
        controllers=tuple(ctrls),
        runs=tuple(runs),
        metrics=metrics,
        source=src,
        scenario_ids=tuple(ids),
        notes=m.notes,
        **stages,
    )


def _controller_entries(m: CampaignFile, src: str) -> list[ControllerEntry]:
    """Check the campaign's ``[[controllers]]``: each law known, its gains and gains file."""
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import gains_from_dict, load_gains

    ctrls = []
    for i, c in enumerate(m.controllers):
        where = f"{src}: key 'controllers[{i}]"
        try:
            record = get_controller(c.name)
        except QuadctlError as exc:
            raise CampaignError(f"{where}.name': {exc}") from None
        gfile = c.gains_file
        try:
            if gfile is not None:
                from quadctl.controllers.gain_presets import list_gain_presets, resolve_gains_path

                gpath = resolve_gains_path(gfile)
                if gfile not in list_gain_presets() and not gpath.is_absolute() and _is_file(src):
                    gpath = Path(src).parent / gpath  # relative to the campaign file
                load_gains(c.name, gpath)
                gfile = str(gpath)
            if c.gains:  # the record's gains type: plugins' gains are checked as well
                gains_from_dict(record.gains_type, c.gains, f"{where}.gains'")
        except QuadctlError as exc:
            raise CampaignError(
                str(exc) if str(exc).startswith(src) else f"{where}': {exc}"
            ) from None
        ctrls.append(
            ControllerEntry(
                name=c.name,
                label=c.label or _slug_or_fail(c.name, f"{where}.name'"),
                gains_file=gfile,
                gains=dict(c.gains),
                mixer_priority=c.mixer_priority,
                feedforward=c.feedforward,
            )
        )
    names = [c.label for c in ctrls]
    if len(set(names)) != len(names):
        raise CampaignError(f"{src}: key 'controllers': labels must be unique, got {_short(names)}")
    return ctrls


def _scenario_of_entry(sd: ScenarioTable, src: str, where: str) -> tuple[str, dict[str, Any]]:
    """Return the scenario an entry flies and its reference-file fields (empty if named)."""
    from quadctl.sim.scenarios import scenario_names

    scenario = sd.scenario
    if sd.reference is not None:
        if scenario not in (None, REFERENCE_SCENARIO):
            raise CampaignError(f"{where}': give 'scenario' or 'reference', not both")
        if isinstance(sd.amplitude_deg, list) or isinstance(sd.omega_rad_s, list):
            raise CampaignError(
                f"{where}': a reference file cannot be swept (amplitude_deg, omega_rad_s)"
            )
        return REFERENCE_SCENARIO, _reference_entry(sd.reference, src, f"{where}.reference")
    if scenario is None:
        raise CampaignError(
            f"{where}.scenario': required key is missing (or give 'reference = {{ file = ... }}')"
        )
    if scenario not in scenario_names():
        raise CampaignError(
            f"{where}.scenario': unknown scenario {quote(scenario)}; "
            f"known: {', '.join(scenario_names())}"
        )
    return scenario, {}


def _scenario_runs(
    m: CampaignFile, src: str, vehicle: VehicleParams, entry_of: dict[str, ControllerEntry]
) -> tuple[list[RunSpec], list[str], dict[str, tuple[ScenarioTable, dict[str, Any]]]]:
    """Expand every ``[[scenarios]]`` entry (sweeps times controllers) into runs, each checked."""
    names = list(entry_of)
    runs: list[RunSpec] = []
    ids: list[str] = []
    checked: set[tuple] = set()
    scenario_of: dict[str, tuple[ScenarioTable, dict[str, Any]]] = {}
    for i, sd in enumerate(m.scenarios):
        where = f"{src}: key 'scenarios[{i}]"
        scenario, ref = _scenario_of_entry(sd, src, where)
        sid = sd.id or scenario
        if sid in ids:
            raise CampaignError(f"{where}.id': duplicate scenario id '{sid}'")
        ids.append(sid)
        scenario_of[sid] = (sd, ref)
        which = sd.controllers if sd.controllers is not None else names
        unknown = sorted(set(which) - set(names))
        if unknown:
            raise CampaignError(
                f"{where}.controllers': controllers {_short(unknown)} are not in the "
                f"campaign's [[controllers]] ({_short(names)})"
            )
        amps = sd.amplitude_deg if isinstance(sd.amplitude_deg, list) else [sd.amplitude_deg]
        omegas = sd.omega_rad_s if isinstance(sd.omega_rad_s, list) else [sd.omega_rad_s]
        for a in amps:
            for w in omegas:
                suffix = ""
                if len(amps) > 1:
                    suffix += f"@{a:g}deg"
                if len(omegas) > 1:
                    suffix += f"@{w:g}rad_s"
                for label in which:
                    run_id = f"{sid}{suffix}__{label}"
                    if not RUN_ID_PATTERN.match(run_id):  # slugs and numbers only: cannot happen
                        raise CampaignError(
                            f"{where}': run id {quote(run_id)} is not a safe folder name"
                        )
                    run = RunSpec(
                        run_id=run_id,
                        scenario_id=sid,
                        scenario=scenario,
                        controller=label,
                        amplitude_deg=a,
                        omega_rad_s=w,
                        duration_s=sd.duration_s,
                        feedforward=entry_of[label].feedforward or sd.feedforward,
                        **ref,
                    )
                    key = (scenario, a, w, sd.duration_s, run.feedforward)
                    key += (entry_of[label].mixer_priority,)
                    if key not in checked:  # the rules the run would meet, now
                        checked.add(key)
                        _check_run_settings(run, m.settings, vehicle, entry_of[label], where)
                    runs.append(run)
    return runs, ids, scenario_of


def _check_run_settings(
    run: RunSpec, st: SettingsTable, vehicle: VehicleParams, entry: ControllerEntry, where: str
) -> None:
    """Check now the simulation settings a run would meet (``SimConfig``'s rules)."""
    from quadctl.sim.config import SimConfig

    try:
        sc = scenario_for(run, vehicle)
        SimConfig(
            duration=sc.duration,
            dt=1.0 / st.rate_hz,
            sensor_delay=st.sensor_delay_s,
            log_dt=1.0 / st.log_rate_hz,
            attitude_only=sc.attitude_only,
            feedforward=run.feedforward,
            mixer_priority=entry.mixer_priority,
        )
    except QuadctlError as exc:
        raise CampaignError(f"{where}' with [settings]: {exc}") from None


def _check_run_list(runs: list[RunSpec], src: str) -> None:
    """Check the run list: at least one run, at most ``MAX_RUNS``, each id once."""
    if not runs:
        raise CampaignError(f"{src}: the campaign has no runs")
    if len(runs) > MAX_RUNS:
        raise CampaignError(f"{src}: {len(runs)} runs, more than the {MAX_RUNS} allowed")
    seen: set[str] = set()
    for r in runs:
        if r.run_id in seen:
            raise CampaignError(
                f"{src}: key 'scenarios': run '{r.run_id}' appears twice (a sweep repeats a value)"
            )
        seen.add(r.run_id)


_FORMER_MONTECARLO_KEYS = {"flights", "uncertainty", "success", "stop", "wind_bins", "batch"}
"""Top-level keys of the former stand-alone Monte Carlo spec files."""


def _refuse_former_montecarlo_spec(doc: Any, src: str) -> None:
    """Say how to move a former stand-alone Monte Carlo spec into a campaign file."""
    if isinstance(doc, dict) and "montecarlo" not in doc:
        former = sorted(_FORMER_MONTECARLO_KEYS & set(doc))
        if former:
            raise CampaignError(
                f"{src}: keys {former} belong in a [montecarlo] section: a Monte Carlo spec is a "
                "campaign file with [[controllers]], [[scenarios]] and [montecarlo] "
                "(see docs/robustness.md)"
            )


def _robustness_stages(
    m: CampaignFile,
    src: str,
    vehicle: VehicleParams,
    ids: list[str],
    labels: list[str],
    runs: list[RunSpec],
    entry_of: dict[str, ControllerEntry],
    scenario_of: dict[str, tuple[ScenarioTable, dict[str, Any]]],
) -> dict[str, Any]:
    """Check ``[montecarlo]`` and ``[faults]`` and the runs they perturb (their settings too)."""
    from quadctl.sim.config import SimConfig

    st = m.settings
    mc = fa = None
    if m.montecarlo is not None:
        mc = montecarlo_spec(
            m.montecarlo, src, ids, labels, 1.0 / st.rate_hz, st.sensor_delay_s, CampaignError
        )
    if m.faults is not None:
        fa = faults_spec(m.faults, src, ids, labels, mc, CampaignError)
    stage_runs: dict[str, RunSpec] = {}
    for stage, key in ((mc, "montecarlo"), (fa, "faults")):
        if stage is None:
            continue
        sid = stage.scenario_id
        flown = {(r.amplitude_deg, r.omega_rad_s) for r in runs if r.scenario_id == sid}
        if len(flown) > 1:
            raise CampaignError(
                f"{src}: key '{key}.scenario': scenario {sid!r} is a sweep; [{key}] flies one "
                "scenario (give it an entry of its own)"
            )
        sd, ref = scenario_of[sid]
        for label in stage.controllers:
            run = stage_runs.get(f"{sid}__{label}")
            if run is None:
                run = _stage_run(sd, sid, ref, entry_of[label], next(iter(flown)))
                stage_runs[run.run_id] = run
            try:
                sc = scenario_for(run, vehicle)
                SimConfig(
                    duration=sc.duration,
                    dt=1.0 / st.rate_hz,
                    control_dt=getattr(stage, "control_dt", None),
                    sensor_delay=st.sensor_delay_s,
                    max_sensor_delay=stage.max_sensor_delay,
                    log_dt=stage.log_dt,
                    attitude_only=sc.attitude_only,
                    feedforward=run.feedforward,
                    mixer_priority=entry_of[label].mixer_priority,
                )
            except QuadctlError as exc:
                raise CampaignError(f"{src}: key '{key}' with [settings]: {exc}") from None
    return {"montecarlo": mc, "faults": fa, "stage_runs": stage_runs}


def _stage_run(
    sd: ScenarioTable,
    sid: str,
    ref: dict[str, Any],
    entry: ControllerEntry,
    params: tuple[float | None, float | None],
) -> RunSpec:
    """Return the run of scenario entry ``sd`` flown by ``entry`` (what a stage perturbs)."""
    return RunSpec(
        run_id=f"{sid}__{entry.label}",
        scenario_id=sid,
        scenario=REFERENCE_SCENARIO if ref else str(sd.scenario),
        controller=entry.label,
        amplitude_deg=params[0],
        omega_rad_s=params[1],
        duration_s=sd.duration_s,
        feedforward=entry.feedforward or sd.feedforward,
        **ref,
    )


def stage_run(spec: CampaignSpec, scenario_id: str, label: str) -> RunSpec:
    """Return the run a robustness stage of ``spec`` perturbs for controller ``label``."""
    return spec.stage_runs[f"{scenario_id}__{label}"]


def scenario_run(spec: CampaignSpec, scenario_id: str) -> RunSpec:
    """Return a run of a robustness stage's scenario (its scenario, parameters, duration)."""
    return next(r for r in spec.stage_runs.values() if r.scenario_id == scenario_id)


def scenario_for(run: RunSpec, vehicle: VehicleParams) -> Any:
    """Return the :class:`~quadctl.sim.scenarios.Scenario` a run flies (named, or from its file)."""
    from quadctl.sim.scenarios import scenario_for_source

    return scenario_for_source(
        vehicle,
        name=run.scenario,
        reference_file=run.reference_file,
        kind=run.reference_kind,
        duration=run.duration_s,
        amplitude_deg=run.amplitude_deg,
        omega=run.omega_rad_s,
        tolerance_m=run.reference_tolerance_m,
        tolerance_rad=run.reference_tolerance_rad,
    )


def _is_file(src: str) -> bool:
    try:
        return Path(src).is_file()
    except (OSError, ValueError):
        return False


def _short(items: list[str]) -> str:
    return quote(list(items), 200)


def _slug_or_fail(name: str, where: str) -> str:
    """Check that a controller name used as its label is a safe folder name too."""
    if not re.match(SLUG_PATTERN, name):
        raise CampaignError(
            f"{where}: {quote(name)} becomes a folder name: give a 'label' that is a safe name"
        )
    return name
