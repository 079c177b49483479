"""Campaigns as data: a TOML file naming a vehicle, controllers (with gain sets),
scenarios (with parameters), settings and the metrics to report.

Every key is checked before any run starts; a bad key, an unknown controller or scenario
fails with a message that names it. A scenario entry whose ``omega_rad_s`` or
``amplitude_deg`` is a list expands into one run per value (a sweep).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from quadctl.actuators.mixer import DEFAULT_PRIORITY, PRIORITIES
from quadctl.core.errors import QuadctlError
from quadctl.references.feedforward import MODES as FEEDFORWARD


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
    feedforward: str = "rate+acc"
    """Reference feed-forward of the run: the controller entry's, else the scenario's."""
    reference_file: str | None = None
    """Reference file flown instead of a named scenario (``scenario == "reference"``)."""
    reference_kind: str = "waypoints"
    """"waypoints" (minimum snap) or "samples" (smoothing spline)."""
    reference_tolerance_m: float = 0.001
    """Samples: RMS fit residual allowed per position axis [m]."""
    reference_tolerance_rad: float = 0.001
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


_TOP = {"name", "description", "notes", "vehicle", "settings", "controllers", "scenarios", "metrics"}
_SETTINGS = {"rate_hz", "sensor_delay_s", "log_rate_hz"}
_CTRL = {"name", "label", "gains_file", "gains", "mixer_priority", "feedforward"}
_SCEN = {"id", "scenario", "reference", "amplitude_deg", "omega_rad_s", "duration_s", "controllers",
         "feedforward"}
_REFERENCE = {"file", "kind", "tolerance_m", "tolerance_rad"}
REFERENCE_SCENARIO = "reference"
"""Scenario name of a run that flies a reference file."""
KNOWN_METRICS = {
    "rise_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_deg", "rms", "peak",
    "phase_lag_s", "phase_lag_deg", "amplitude_ratio", "saturation_time_s", "status", "recovered",
    "position_rms_m", "final_error_m", "time_to_level_s", "altitude_lost_m", "final_position_error_m",
}


def _check_keys(d: dict[str, Any], allowed: set[str], where: str) -> None:
    bad = sorted(set(d) - allowed)
    if bad:
        raise CampaignError(f"{where}: unknown key(s) {bad}; allowed: {sorted(allowed)}")


def _num(v: Any, where: str, positive: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        raise CampaignError(f"{where}: expected a {'positive ' if positive else ''}number, got {v!r}")
    return float(v)


def _campaign_folder(src: str) -> Path:
    """Folder a campaign's relative paths start from (the presets folder for shipped ones)."""
    p = Path(src)
    if p.is_file():
        return p.resolve().parent
    return Path(str(resources.files("quadctl.campaigns").joinpath("presets"))).resolve()


def _reference_entry(ref: Any, src: str, where: str) -> dict[str, Any]:
    """Validate ``reference = { file = ..., kind = ..., tolerance_m = ..., tolerance_rad = ... }``.

    The file is read relative to the campaign file's folder and must lie inside it (after
    resolving links), so that a campaign cannot read files elsewhere; it is loaded here,
    so that its defects stop the campaign before any run.
    """
    from quadctl.references.files import KINDS, load_reference

    if not isinstance(ref, dict):
        raise CampaignError(f"{where}: expected a table {{ file = \"...\" }}, got {ref!r}")
    _check_keys(ref, _REFERENCE, where)
    if not isinstance(ref.get("file"), str) or not ref["file"]:
        raise CampaignError(f"{where}.file: expected the path of a waypoints or samples file")
    kind = ref.get("kind", "waypoints")
    if kind not in KINDS:
        raise CampaignError(f"{where}.kind: expected one of {list(KINDS)}, got {kind!r}")
    tol_m = _num(ref.get("tolerance_m", 0.001), f"{where}.tolerance_m", positive=False)
    tol_rad = _num(ref.get("tolerance_rad", 0.001), f"{where}.tolerance_rad", positive=False)
    if tol_m < 0 or tol_rad < 0:
        raise CampaignError(f"{where}: tolerances must be >= 0")
    folder = _campaign_folder(src)
    path = (folder / ref["file"]).resolve()
    if not path.is_relative_to(folder):
        raise CampaignError(
            f"{where}.file: '{ref['file']}' is outside the campaign's folder {folder}; "
            "put reference files beside the campaign file (or below it)"
        )
    try:
        load_reference(path, kind, tolerance_m=tol_m, tolerance_rad=tol_rad)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except QuadctlError as exc:
        raise CampaignError(f"{where}: {exc}") from None
    except OSError as exc:
        raise CampaignError(f"{where}: cannot read {path}: {exc}") from None
    return {
        "reference_file": str(path), "reference_kind": kind, "reference_tolerance_m": tol_m,
        "reference_tolerance_rad": tol_rad, "reference_sha256": digest,
    }


def list_campaigns() -> list[str]:
    """Names of the shipped campaigns."""
    files = resources.files("quadctl.campaigns").joinpath("presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


def load_campaign(name_or_path: str | Path) -> CampaignSpec:
    """Load a shipped campaign by name (``thesis``, ``envelope``) or a TOML file, validated.

    Raises
    ------
    CampaignError
        On a malformed file, an unknown key, controller, scenario or metric, or a bad value.
    """
    s = str(name_or_path)
    if s in list_campaigns():
        text = resources.files("quadctl.campaigns").joinpath("presets", f"{s}.toml").read_text()
        src = f"campaign '{s}'"
    else:
        p = Path(s)
        if not p.is_file():
            raise CampaignError(f"campaign '{s}' is neither a shipped campaign ({', '.join(list_campaigns())}) nor a file")
        text, src = p.read_text(), str(p)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{src}: not valid TOML ({exc})") from None
    return campaign_from_dict(doc, src)


def campaign_from_dict(doc: dict[str, Any], src: str = "campaign") -> CampaignSpec:
    """Validate a parsed campaign document (see :func:`load_campaign`)."""
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import GAIN_TYPES, gains_from_dict, load_gains
    from quadctl.sim.scenarios import SCENARIOS
    from quadctl.vehicle import load_vehicle

    _check_keys(doc, _TOP, src)
    for k in ("name", "controllers", "scenarios"):
        if k not in doc:
            raise CampaignError(f"{src}: missing key '{k}'")
    vehicle = str(doc.get("vehicle", "flyart"))
    load_vehicle(vehicle)  # raises a clear VehicleError
    settings = doc.get("settings", {})
    _check_keys(settings, _SETTINGS, f"{src} [settings]")
    rate = _num(settings.get("rate_hz", 1000.0), f"{src} settings.rate_hz")
    delay = _num(settings.get("sensor_delay_s", 0.01), f"{src} settings.sensor_delay_s", positive=False)
    if delay < 0:
        raise CampaignError(f"{src} settings.sensor_delay_s: must be >= 0")
    log_rate = _num(settings.get("log_rate_hz", 200.0), f"{src} settings.log_rate_hz")

    ctrls = []
    for i, c in enumerate(doc["controllers"]):
        where = f"{src} controllers[{i}]"
        if not isinstance(c, dict):
            raise CampaignError(f"{where}: expected a table")
        _check_keys(c, _CTRL, where)
        if "name" not in c:
            raise CampaignError(f"{where}: missing key 'name'")
        name = str(c["name"])
        try:
            get_controller(name)
        except QuadctlError as exc:
            raise CampaignError(f"{where}: {exc}") from None
        gfile = c.get("gains_file")
        if gfile is not None:
            from quadctl.controllers.gain_presets import list_gain_presets, resolve_gains_path

            gpath = resolve_gains_path(gfile)
            if str(gfile) not in list_gain_presets() and not gpath.is_absolute() and Path(src).is_file():
                gpath = Path(src).parent / gpath  # relative to the campaign file
            try:
                load_gains(name, gpath)
            except QuadctlError as exc:  # one error type per file kind: the campaign's
                raise CampaignError(f"{where}.gains_file: {exc}") from None
            gfile = str(gpath)
        gains = c.get("gains", {})
        if gains and name in GAIN_TYPES:
            try:
                gains_from_dict(GAIN_TYPES[name], gains, f"{where}.gains")
            except QuadctlError as exc:
                raise CampaignError(str(exc)) from None
        prio = c.get("mixer_priority", DEFAULT_PRIORITY)
        if prio not in PRIORITIES:
            raise CampaignError(f"{where}.mixer_priority: must be one of {PRIORITIES}, got {prio!r}")
        ff = c.get("feedforward")
        if ff is not None and ff not in FEEDFORWARD:
            raise CampaignError(f"{where}.feedforward: must be one of {FEEDFORWARD}, got {ff!r}")
        ctrls.append(ControllerEntry(name=name, label=str(c.get("label", name)), gains_file=gfile, gains=dict(gains),
                                     mixer_priority=prio, feedforward=ff))
    names = [c.label for c in ctrls]
    if len(set(names)) != len(names):
        raise CampaignError(f"{src}: controller labels must be unique, got {names}")

    runs: list[RunSpec] = []
    ids = []
    for i, sdoc in enumerate(doc["scenarios"]):
        where = f"{src} scenarios[{i}]"
        if not isinstance(sdoc, dict):
            raise CampaignError(f"{where}: expected a table")
        _check_keys(sdoc, _SCEN, where)
        ref: dict[str, Any] = {}
        if "reference" in sdoc:
            if sdoc.get("scenario", REFERENCE_SCENARIO) != REFERENCE_SCENARIO:
                raise CampaignError(f"{where}: give 'scenario' or 'reference', not both")
            if isinstance(sdoc.get("amplitude_deg"), list) or isinstance(sdoc.get("omega_rad_s"), list):
                raise CampaignError(f"{where}: a reference file cannot be swept (amplitude_deg, omega_rad_s)")
            ref = _reference_entry(sdoc["reference"], src, f"{where}.reference")
            sdoc = {**sdoc, "scenario": REFERENCE_SCENARIO}
        if "scenario" not in sdoc:
            raise CampaignError(f"{where}: missing key 'scenario' (or 'reference = {{ file = ... }}')")
        sc = str(sdoc["scenario"])
        if sc not in SCENARIOS and not ref:
            raise CampaignError(f"{where}: unknown scenario '{sc}'; known: {', '.join(SCENARIOS)}")
        sid = str(sdoc.get("id", sc))
        if sid in ids:
            raise CampaignError(f"{where}: duplicate scenario id '{sid}'")
        ids.append(sid)
        which = sdoc.get("controllers", [c.label for c in ctrls])
        unknown = sorted(set(which) - set(names))
        if unknown:
            raise CampaignError(f"{where}: controllers {unknown} are not in the campaign's [[controllers]] ({names})")
        amps = sdoc.get("amplitude_deg")
        omegas = sdoc.get("omega_rad_s")
        amps = amps if isinstance(amps, list) else [amps]
        omegas = omegas if isinstance(omegas, list) else [omegas]
        ff = sdoc.get("feedforward", "rate+acc")
        if ff not in FEEDFORWARD:
            raise CampaignError(f"{where}.feedforward: must be one of {FEEDFORWARD}, got {ff!r}")
        entry_ff = {c.label: c.feedforward for c in ctrls}
        dur = sdoc.get("duration_s")
        if dur is not None:
            dur = _num(dur, f"{where}.duration_s")
        for a in amps:
            if a is not None:
                _num(a, f"{where}.amplitude_deg", positive=False)
            for w in omegas:
                if w is not None:
                    _num(w, f"{where}.omega_rad_s")
                suffix = ""
                if len(amps) > 1:
                    suffix += f"@{a:g}deg"
                if len(omegas) > 1:
                    suffix += f"@{w:g}rad_s"
                for label in which:
                    runs.append(RunSpec(
                        run_id=f"{sid}{suffix}__{label}", scenario_id=sid, scenario=sc, controller=label,
                        amplitude_deg=None if a is None else float(a),
                        omega_rad_s=None if w is None else float(w), duration_s=dur,
                        feedforward=entry_ff[label] or ff, **ref,
                    ))
    metrics = tuple(doc.get("metrics", sorted(KNOWN_METRICS)))
    bad = sorted(set(metrics) - KNOWN_METRICS)
    if bad:
        raise CampaignError(f"{src}: unknown metric(s) {bad}; known: {sorted(KNOWN_METRICS)}")
    return CampaignSpec(
        name=str(doc["name"]), description=str(doc.get("description", "")), vehicle=vehicle,
        rate_hz=rate, sensor_delay_s=delay, log_rate_hz=log_rate, controllers=tuple(ctrls),
        runs=tuple(runs), metrics=metrics, source=src, scenario_ids=tuple(ids), notes=str(doc.get("notes", "")),
    )
