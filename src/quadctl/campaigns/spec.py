"""Campaigns as data: a TOML file naming a vehicle, controllers (with gain sets),
scenarios (with parameters), settings and the metrics to report.

Every key is checked before any run starts; a bad key, an unknown controller or scenario
fails with a message that names it. A scenario entry whose ``omega_rad_s`` or
``amplitude_deg`` is a list expands into one run per value (a sweep).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, StringConstraints

from quadctl.core.errors import QuadctlError
from quadctl.core.schema import SLUG_PATTERN, FileModel, ShortText, Slug, finite, parse_toml, quote, read_text, validate
from quadctl.sim.config import MAX_DELAY, MAX_RATE_HZ, MIN_RATE_HZ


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


KNOWN_METRICS = {
    "rise_time_s", "overshoot_pct", "settling_time_s", "steady_state_error_deg", "rms", "peak",
    "phase_lag_s", "phase_lag_deg", "amplitude_ratio", "saturation_time_s", "status", "recovered",
    "position_rms_m", "final_error_m", "time_to_level_s", "altitude_lost_m", "final_position_error_m",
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
    mixer_priority: Literal["thrust", "attitude"] = "thrust"


class ScenarioTable(FileModel):
    """One ``[[scenarios]]`` entry; a list of amplitudes or frequencies is a sweep."""

    id: Slug | None = None
    scenario: _Name
    amplitude_deg: finite(-1e6, 1e6) | _Sweep | None = None
    omega_rad_s: finite(-1e6, 1e6) | _Sweep | None = None
    duration_s: finite(gt=0.0) | None = None
    controllers: Annotated[list[_Name], Field(min_length=1)] | None = None
    accel_feedforward: bool = True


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
        if not _exists(s):
            raise CampaignError(
                f"campaign {quote(s)} is neither a shipped campaign ({', '.join(list_campaigns())}) nor a file"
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
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import GAIN_TYPES, gains_from_dict, load_gains
    from quadctl.sim.config import SimConfig
    from quadctl.sim.scenarios import SCENARIOS, build_scenario
    from quadctl.vehicle import load_vehicle

    m = validate(CampaignFile, doc, src, CampaignError)
    try:
        vehicle = load_vehicle(m.vehicle)
    except QuadctlError as exc:
        raise CampaignError(f"{src}: key 'vehicle': {exc}") from None
    st = m.settings

    ctrls = []
    for i, c in enumerate(m.controllers):
        where = f"{src}: key 'controllers[{i}]"
        try:
            get_controller(c.name)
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
            if c.gains and c.name in GAIN_TYPES:
                gains_from_dict(GAIN_TYPES[c.name], c.gains, f"{where}.gains'")
        except QuadctlError as exc:
            raise CampaignError(str(exc) if str(exc).startswith(src) else f"{where}': {exc}") from None
        ctrls.append(ControllerEntry(name=c.name, label=c.label or _slug_or_fail(c.name, f"{where}.name'"),
                                     gains_file=gfile, gains=dict(c.gains), mixer_priority=c.mixer_priority))
    names = [c.label for c in ctrls]
    if len(set(names)) != len(names):
        raise CampaignError(f"{src}: key 'controllers': labels must be unique, got {_short(names)}")

    runs: list[RunSpec] = []
    ids: list[str] = []
    checked: set[tuple] = set()
    for i, sd in enumerate(m.scenarios):
        where = f"{src}: key 'scenarios[{i}]"
        if sd.scenario not in SCENARIOS:
            raise CampaignError(f"{where}.scenario': unknown scenario {quote(sd.scenario)}; "
                                f"known: {', '.join(SCENARIOS)}")
        sid = sd.id or sd.scenario
        if sid in ids:
            raise CampaignError(f"{where}.id': duplicate scenario id '{sid}'")
        ids.append(sid)
        which = sd.controllers if sd.controllers is not None else names
        unknown = sorted(set(which) - set(names))
        if unknown:
            raise CampaignError(f"{where}.controllers': controllers {_short(unknown)} are not in the "
                                f"campaign's [[controllers]] ({_short(names)})")
        amps = sd.amplitude_deg if isinstance(sd.amplitude_deg, list) else [sd.amplitude_deg]
        omegas = sd.omega_rad_s if isinstance(sd.omega_rad_s, list) else [sd.omega_rad_s]
        for a in amps:
            for w in omegas:
                key = (sd.scenario, a, w, sd.duration_s, sd.accel_feedforward)
                if key not in checked:
                    checked.add(key)
                    try:
                        sc = build_scenario(sd.scenario, vehicle, amplitude_deg=a, omega=w,
                                            duration=sd.duration_s, accel_feedforward=sd.accel_feedforward)
                        SimConfig(duration=sc.duration, dt=1.0 / st.rate_hz, sensor_delay=st.sensor_delay_s,
                                  log_dt=1.0 / st.log_rate_hz, attitude_only=sc.attitude_only)
                    except QuadctlError as exc:
                        raise CampaignError(f"{where}' with [settings]: {exc}") from None
                suffix = ""
                if len(amps) > 1:
                    suffix += f"@{a:g}deg"
                if len(omegas) > 1:
                    suffix += f"@{w:g}rad_s"
                for label in which:
                    run_id = f"{sid}{suffix}__{label}"
                    if not RUN_ID_PATTERN.match(run_id):  # slugs and numbers only: cannot happen
                        raise CampaignError(f"{where}': run id {quote(run_id)} is not a safe folder name")
                    runs.append(RunSpec(
                        run_id=run_id, scenario_id=sid, scenario=sd.scenario, controller=label,
                        amplitude_deg=a, omega_rad_s=w, duration_s=sd.duration_s,
                        accel_feedforward=sd.accel_feedforward,
                    ))
    if not runs:
        raise CampaignError(f"{src}: the campaign has no runs")
    if len(runs) > MAX_RUNS:
        raise CampaignError(f"{src}: {len(runs)} runs, more than the {MAX_RUNS} allowed")
    seen: set[str] = set()
    for r in runs:
        if r.run_id in seen:
            raise CampaignError(f"{src}: key 'scenarios': run '{r.run_id}' appears twice (a sweep repeats a value)")
        seen.add(r.run_id)
    metrics = tuple(m.metrics if m.metrics is not None else sorted(KNOWN_METRICS))
    bad = sorted(set(metrics) - KNOWN_METRICS)
    if bad:
        raise CampaignError(f"{src}: key 'metrics': unknown metric(s) {_short(bad)}; known: {sorted(KNOWN_METRICS)}")
    return CampaignSpec(
        name=m.name, description=m.description, vehicle=m.vehicle,
        rate_hz=st.rate_hz, sensor_delay_s=st.sensor_delay_s, log_rate_hz=st.log_rate_hz, controllers=tuple(ctrls),
        runs=tuple(runs), metrics=metrics, source=src, scenario_ids=tuple(ids), notes=m.notes,
    )


def _exists(path: str) -> bool:
    """False only when nothing is there; any other trouble is said by ``read_text``."""
    try:
        os.lstat(path)
    except FileNotFoundError:
        return False
    except (OSError, ValueError):
        return True
    return True


def _is_file(src: str) -> bool:
    try:
        return Path(src).is_file()
    except (OSError, ValueError):
        return False


def _short(items: list[str]) -> str:
    return quote(list(items), 200)


def _slug_or_fail(name: str, where: str) -> str:
    """A controller name used as its label must be a safe folder name too."""
    if not re.match(SLUG_PATTERN, name):
        raise CampaignError(f"{where}: {quote(name)} becomes a folder name: give a 'label' that is a safe name")
    return name
