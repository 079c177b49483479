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

from quadctl.core.errors import QuadctlError


class CampaignError(QuadctlError):
    """A campaign file is invalid; the message names the offending key or value."""


@dataclass(frozen=True)
class ControllerEntry:
    """A controller of the campaign and its gain set."""

    name: str
    label: str
    gains_file: str | None = None
    gains: dict[str, float] = field(default_factory=dict)
    mixer_priority: str = "thrust"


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
    accel_feedforward: bool = True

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
_CTRL = {"name", "label", "gains_file", "gains", "mixer_priority"}
_SCEN = {"id", "scenario", "amplitude_deg", "omega_rad_s", "duration_s", "controllers", "accel_feedforward"}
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
            load_gains(name, gpath)
            gfile = str(gpath)
        gains = c.get("gains", {})
        if gains and name in GAIN_TYPES:
            gains_from_dict(GAIN_TYPES[name], gains, f"{where}.gains")
        prio = c.get("mixer_priority", "thrust")
        if prio not in ("thrust", "attitude"):
            raise CampaignError(f"{where}.mixer_priority: must be 'thrust' or 'attitude', got {prio!r}")
        ctrls.append(ControllerEntry(name=name, label=str(c.get("label", name)), gains_file=gfile, gains=dict(gains),
                                     mixer_priority=prio))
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
        if "scenario" not in sdoc:
            raise CampaignError(f"{where}: missing key 'scenario'")
        sc = str(sdoc["scenario"])
        if sc not in SCENARIOS:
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
        ff = sdoc.get("accel_feedforward", True)
        if not isinstance(ff, bool):
            raise CampaignError(f"{where}.accel_feedforward: expected true or false, got {ff!r}")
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
                        omega_rad_s=None if w is None else float(w), duration_s=dur, accel_feedforward=ff,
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
