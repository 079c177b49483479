"""Comparison tables across controllers, per scenario (CSV and Markdown)."""

from __future__ import annotations

import csv
import io
from typing import Any

from quadctl.campaigns.claims import claim_view, claims_for, verdict
from quadctl.campaigns.render import fmt
from quadctl.campaigns.spec import CampaignSpec
from quadctl.sim.scenarios import scenario_type


def _want(name: str, spec: CampaignSpec) -> bool:
    base = (
        name.replace("_deg", "").replace("_m", "")
        if name in ("rms_deg", "peak_deg", "rms_m", "peak_m")
        else name
    )
    return base in spec.metrics or name in spec.metrics


def columns(scenario: str, spec: CampaignSpec) -> list[tuple[str, str | None, str]]:
    """(header, axis or None, metric) columns of a scenario's table, from its record."""
    rec = scenario_type(scenario)
    cols: list[tuple[str, str | None, str]] = []
    for ax in rec.axes:
        for m in rec.axis_metrics:
            if _want(m, spec):
                cols.append((f"{ax} {m}", ax, m))
    for ax in rec.setpoint_axes:  # the inner loop's set-point tracking (thesis Fig. 4.33)
        if _want("rms_deg", spec):
            cols.append((f"{ax} rms_deg", ax, "rms_deg"))
    for m in rec.run_metrics:
        if m in spec.metrics:
            cols.append((m, None, m))
    if "saturation_time_s" in spec.metrics:
        cols.append(("saturation_time_s", None, "saturation_time_s"))
    cols += [("mixer", None, "mixer_priority"), ("feed-forward", None, "feedforward")]
    if "status" in spec.metrics:
        cols += [("status", None, "status"), ("t_event_s", None, "t_event_s")]
    return cols


def _label(m: dict) -> str:
    s = m["controller"]
    if m.get("omega_rad_s") is not None:
        s += f" @ {m['omega_rad_s']:g} rad/s"
    if m.get("amplitude_deg") is not None:
        s += f" @ {m['amplitude_deg']:g}°"
    return s


def _cell(m: dict, axis: str | None, name: str) -> Any:
    v = m.get(name) if axis is None else m.get("axes", {}).get(axis, {}).get(name)
    if m.get("status") == "error" and name == "status":
        return "error: " + m.get("error", "")[:80]
    return v


def scenario_table(
    scenario_id: str, metrics: list[dict], spec: CampaignSpec
) -> tuple[list[str], list[list[Any]]]:
    """Header and rows (one per run) of one scenario id."""
    rows_m = [m for m in metrics if m["scenario_id"] == scenario_id]
    if not rows_m:
        return [], []
    cols = columns(rows_m[0]["scenario"], spec)
    header = ["run"] + [c[0] for c in cols]
    rows = [[_label(m)] + [_cell(m, a, n) for _, a, n in cols] for m in rows_m]
    return header, rows


def to_markdown(header: list[str], rows: list[list[Any]]) -> str:
    """Return a GitHub-flavoured Markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    return "\n".join(out)


def to_csv(header: list[str], rows: list[list[Any]]) -> str:
    """CSV text of a table."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    for r in rows:
        w.writerow(["" if v is None else v for v in r])
    return buf.getvalue()


def claims_rows(scenario_id: str, metrics: list[dict]) -> list[list[str]]:
    """(run, thesis statement, where, measured, verdict) for a scenario id.

    Comparative claims show the measured values of both sides.
    """
    rows = []
    metrics = claim_view(metrics)  # a law's tuned set, where the campaign flies one
    for m in metrics:
        if m["scenario_id"] != scenario_id:
            continue
        for c in claims_for(m):
            what, verdict_text = verdict(c, m, metrics)
            rows.append([_label(m), c.text, c.where, what, verdict_text])
    return rows
