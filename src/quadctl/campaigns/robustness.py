"""The robustness part of a campaign: a Monte Carlo spec flown beside the campaign's runs.

A campaign file with ``montecarlo = "robustness"`` (a shipped Monte Carlo spec, or a spec
file relative to the campaign file) takes its controllers and its nominal run from that
spec when it lists none itself (:func:`expand_montecarlo`: each controller and gain set
flies the spec's scenario once without perturbations, the reference flight of the
report). ``quadctl campaign`` then flies the Monte Carlo into ``OUT/montecarlo/`` (the
resumable store of :mod:`quadctl.campaigns.montecarlo`) and the fault-survival table
(:mod:`quadctl.campaigns.faults_table`) beside it (:func:`run_robustness`), and the
report gets the robustness section (:func:`robustness_html`): success rates with their
intervals, CDFs of the tracking error, success against the wind speed, the worst draws
with the command that replays each, the fault-survival table.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

from markupsafe import Markup

MC_DIR = "montecarlo"
"""Folder of the Monte Carlo store inside a campaign's output folder."""


def resolve_mc_spec(name: str, campaign_src: str) -> str:
    """Return the spec a campaign's ``montecarlo`` key names.

    A shipped spec's name, or a file relative to the campaign file's folder.
    """
    from quadctl.campaigns.montecarlo import list_mc_presets

    if name in list_mc_presets():
        return name
    p = Path(name)
    if not p.is_absolute():
        try:
            if Path(campaign_src).is_file():
                p = Path(campaign_src).resolve().parent / p
        except (OSError, ValueError):  # not a readable path: the name stays relative to the cwd
            p = Path(name)
    return str(p)


def expand_montecarlo(doc: dict[str, Any], src: str) -> dict[str, Any]:
    """Fill a campaign document's missing parts from its ``montecarlo`` spec.

    Controllers, scenarios and settings come from the spec (see the module docstring)
    where the document lists none; the key is resolved to a spec source.

    Raises
    ------
    CampaignError
        If the spec cannot be loaded.
    """
    from quadctl.campaigns.montecarlo import MonteCarloError, load_mc_spec
    from quadctl.campaigns.spec import CampaignError

    name = doc.get("montecarlo")
    if not isinstance(name, str) or not name:
        raise CampaignError(f"{src}: key 'montecarlo': give a Monte Carlo spec name or file")
    source = resolve_mc_spec(name, src)
    try:
        mc = load_mc_spec(source)
    except MonteCarloError as exc:
        raise CampaignError(f"{src}: key 'montecarlo': {exc}") from None
    out = {**doc, "montecarlo": source}
    out.setdefault("vehicle", mc.vehicle)
    if "controllers" not in doc:
        out["controllers"] = [
            {"name": c.name, "label": c.label}
            | ({"gains_file": c.gains_file} if c.gains_file else {})
            for c in mc.controllers
        ]
    if "scenarios" not in doc:
        sc: dict[str, Any] = {"id": f"{mc.scenario}-nominal", "scenario": mc.scenario}
        if mc.omega is not None:
            sc["omega_rad_s"] = mc.omega
        sc["duration_s"] = mc.duration
        out["scenarios"] = [sc]
    if "settings" not in doc:
        out["settings"] = {"rate_hz": 1.0 / mc.dt, "sensor_delay_s": mc.sensor_delay}
    return out


def mc_spec_of(spec: Any, flights: int | None = None) -> Any:
    """Return the Monte Carlo spec of a campaign (None if it has none), ``flights`` capped."""
    from quadctl.campaigns.montecarlo import load_mc_spec

    if not getattr(spec, "montecarlo", None):
        return None
    mc = load_mc_spec(spec.montecarlo)
    return dataclasses.replace(mc, flights=flights) if flights else mc


def run_robustness(
    spec: Any,
    out: str | Path,
    *,
    flights: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> bool:
    """Fly (or resume) a campaign's Monte Carlo and fault-survival table into ``out/montecarlo``.

    Returns False when the campaign has no ``montecarlo`` spec (nothing flown).
    """
    from quadctl.campaigns.faults_table import fault_survival
    from quadctl.campaigns.montecarlo import run_montecarlo

    mc = mc_spec_of(spec, flights)
    if mc is None:
        return False
    store = Path(out) / MC_DIR
    run_montecarlo(mc, store, progress=progress)
    fault_survival(mc, store, progress=progress)
    return True


def robustness_html(spec: Any, out: str | Path) -> Markup | None:
    """Render the robustness section of a campaign's report from its stored flights.

    None when the campaign has no ``montecarlo`` spec or nothing is flown yet.
    """
    from quadctl.campaigns.faults_table import read_fault_survival
    from quadctl.campaigns.montecarlo import read_flights
    from quadctl.campaigns.montecarlo_report import section_context
    from quadctl.campaigns.report import _environment

    mc = mc_spec_of(spec)
    if mc is None:
        return None
    store = Path(out) / MC_DIR
    fl = {c.label: read_flights(store, c.label) for c in mc.controllers}
    fl = {k: sorted(v, key=lambda r: r["index"]) for k, v in fl.items() if v}
    if not fl:
        return None
    rb = section_context(
        mc,
        fl,
        Path(out) / "figures",
        f"quadctl campaign {spec.source if spec.source.endswith('.toml') else spec.name}",
        f"quadctl montecarlo {spec.montecarlo} --out {store}",
        read_fault_survival(mc, store),
        level=2,
    )
    return Markup(_environment().get_template("robustness_section.html.j2").render(rb=rb))
