"""The verdict on top of the report: per scenario, which law wins, by how much, who failed and why.

Each scenario's entries are ranked on one score read from the stored metrics (the
scenario record says which, :func:`score_of`): the attitude error of the excited axes for
an attitude scenario, the position error for a position one, lower is better. The thesis's
gain tables (entries flying the law's preset) and the other gain sets (tuned sets, gains of
the campaign file) are ranked apart: a tuned set against a table says something about the
tuning, not the law. Entries whose gain sets are equal (the same value of every gain both
have, the same mixer priority and feed-forward) and that flew the same numbers are one
entry listing both labels. An entry
that did not end ok in every one of its runs is not ranked; it gets one line with its
status and event time. In a sweep (several runs of an entry in one scenario) an entry's
score is its worst run's.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from quadctl.campaigns.spec import CampaignSpec
from quadctl.sim.scenarios import scenario_type

FAMILIES = ("thesis gains", "tuned and other gain sets")
"""The two rankings of a scenario: the laws' preset tables, then every other gain set."""

EVEN_PCT = 1.0
"""A winner less than this share [%] below the second is called "about even" beside its margin."""

SAME_SCORE_RTOL = 1e-9
"""Relative difference under which two entries with equal gain sets flew "the same"."""


@dataclasses.dataclass(frozen=True)
class Entry:
    """One ranked entry of a scenario: its labels (one, or several with equal gains), its score."""

    labels: tuple[str, ...]
    score: float | None
    """Worst score over its runs; None when it failed or the metric is not defined."""
    failure: str = ""
    """Why it is not ranked (status and event time, or the undefined metric); empty if ranked."""

    @property
    def name(self) -> str:
        """Return the entry's labels joined by " = " (equal gain sets)."""
        return " = ".join(self.labels)


@dataclasses.dataclass(frozen=True)
class Ranking:
    """The ranking of one family of gain sets on one scenario."""

    scenario_id: str
    family: str
    metric: str
    """What the score is, with its unit."""
    ranked: tuple[Entry, ...]
    """Best first."""
    failed: tuple[Entry, ...]

    @property
    def winner(self) -> Entry | None:
        """Return the best ranked entry, if any."""
        return self.ranked[0] if self.ranked else None

    def margin(self) -> str:
        """Return the winner's margin to the second: the difference and its share of the second."""
        if len(self.ranked) < 2:
            return "only entry ranked" if self.ranked else "—"
        best, second = self.ranked[0].score, self.ranked[1].score
        diff = second - best
        pct = 100.0 * diff / second if second > 0 else 0.0
        even = f"; under {EVEN_PCT:g} %: about even" if pct < EVEN_PCT else ""
        return f"{diff:.3g} ({pct:.2g} % below {self.ranked[1].name}{even})"


def score_of(m: dict[str, Any]) -> tuple[float | None, str]:
    """Return a run's score (lower is better) and what it is, from its stored metrics.

    Attitude scenarios: the RMS over the scenario's axes of each axis's RMS error [deg];
    position scenarios: ``position_rms_m`` where the record reports it, else the root sum
    of squares of the x, y, z RMS errors [m] (the 3-D RMS error).
    """
    rec = scenario_type(m["scenario"])
    axes = m.get("axes", {})
    if rec.attitude_only:
        what = f"RMS attitude error of {', '.join(rec.axes)} [deg]"
        vals = [axes.get(ax, {}).get("rms_deg") for ax in rec.axes]
        if any(not _finite(v) for v in vals):
            return None, what
        return math.sqrt(sum(v * v for v in vals) / len(vals)), what
    if "position_rms_m" in rec.run_metrics:
        v = m.get("position_rms_m")
        return (float(v) if _finite(v) else None), "position RMS error [m]"
    what = "3-D position RMS error [m]"
    vals = [axes.get(ax, {}).get("rms_m") for ax in rec.axes]
    if any(not _finite(v) for v in vals):
        return None, what
    return math.sqrt(sum(v * v for v in vals)), what


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _run_label(m: dict[str, Any]) -> str:
    parts = []
    if m.get("omega_rad_s") is not None:
        parts.append(f"{m['omega_rad_s']:g} rad/s")
    if m.get("amplitude_deg") is not None:
        parts.append(f"{m['amplitude_deg']:g}°")
    return " @ ".join(parts)


def failure_of(m: dict[str, Any]) -> str:
    """Return why a run is not ranked: its status and event time (and reason), or ``""``."""
    status = m.get("status")
    if status == "error":
        return f"error: {str(m.get('error', ''))[:120]}"
    if status != "ok":
        t = m.get("t_event_s")
        at = f" at t = {t:.3g} s" if _finite(t) else ""
        reason = m.get("status_reason") or ""
        return f"{status}{at}" + (f" ({reason})" if reason else "")
    return ""


GainSet = tuple[dict[str, float], str, str | None]
"""An entry's gains by name, mixer priority and feed-forward."""


def gain_sets(spec: CampaignSpec) -> dict[str, GainSet | None]:
    """Return each entry's gain set (gains, mixer priority, feed-forward); None: does not load."""
    from quadctl.campaigns.run import resolve_gains
    from quadctl.controllers.gains import gains_to_dict

    out: dict[str, GainSet | None] = {}
    for c in spec.controllers:
        try:
            gains = {k: float(v) for k, v in gains_to_dict(resolve_gains(c)).items()}
        except Exception:  # noqa: BLE001 - a gain set that does not load is never merged
            out[c.label] = None
            continue
        out[c.label] = (gains, c.mixer_priority, c.feedforward)
    return out


def equal_gains(a: GainSet | None, b: GainSet | None) -> bool:
    """Return True if two gain sets are equal on every gain both have, mixer and feed-forward.

    A gain only one law has (a limit of a coupled variant) does not tell them apart: two
    entries are then merged only if they also flew the same numbers.
    """
    if a is None or b is None or a[1:] != b[1:]:
        return False
    shared = a[0].keys() & b[0].keys()
    return bool(shared) and all(a[0][k] == b[0][k] for k in shared)


def _entries(runs: dict[str, list[dict[str, Any]]]) -> list[Entry]:
    entries = []
    for label, ms in runs.items():
        failures = [
            (f"{_run_label(m)}: " if len(ms) > 1 else "") + failure_of(m)
            for m in ms
            if failure_of(m)
        ]
        scores = [score_of(m)[0] for m in ms]
        if failures:
            entries.append(Entry((label,), None, "; ".join(failures)))
        elif any(s is None for s in scores):
            entries.append(Entry((label,), None, "score not defined (see its table)"))
        else:
            entries.append(Entry((label,), max(scores)))
    return entries


def _merge_equal(entries: list[Entry], gains: dict[str, GainSet | None]) -> list[Entry]:
    """Merge entries with equal gain sets that flew the same score (or failed alike)."""
    merged: list[Entry] = []
    for e in entries:
        g = gains.get(e.labels[0])
        for i, other in enumerate(merged):
            if not equal_gains(g, gains.get(other.labels[0])):
                continue
            same = (
                e.score is not None
                and other.score is not None
                and abs(e.score - other.score) <= SAME_SCORE_RTOL * max(abs(other.score), 1e-300)
            ) or (e.score is None and other.score is None and e.failure == other.failure)
            if same:
                merged[i] = dataclasses.replace(other, labels=other.labels + e.labels)
                break
        else:
            merged.append(e)
    return merged


def rankings(
    spec: CampaignSpec,
    metrics: list[dict[str, Any]],
    gains: dict[str, GainSet | None] | None = None,
) -> list[Ranking]:
    """Return each scenario's rankings (thesis gains, then the other gain sets), campaign order.

    ``gains``: each entry's gain set (:func:`gain_sets`, read from the spec by default).
    """
    gains = gain_sets(spec) if gains is None else gains
    order = {c.label: i for i, c in enumerate(spec.controllers)}
    out = []
    for sid in spec.scenario_ids:
        ms = [m for m in metrics if m["scenario_id"] == sid]
        if not ms:
            continue
        metric = score_of(ms[0])[1]
        for family in FAMILIES:
            thesis = family == FAMILIES[0]
            runs: dict[str, list[dict[str, Any]]] = {}
            for m in sorted(ms, key=lambda m: order.get(m["controller"], len(order))):
                if bool(m.get("preset_gains")) == thesis:
                    runs.setdefault(m["controller"], []).append(m)
            if not runs:
                continue
            entries = _merge_equal(_entries(runs), gains)
            ranked = sorted((e for e in entries if e.score is not None), key=lambda e: e.score)
            failed = tuple(e for e in entries if e.score is None)
            out.append(Ranking(sid, family, metric, tuple(ranked), failed))
    return out


def verdict_rows(rs: list[Ranking]) -> tuple[list[str], list[list[str]], list[str]]:
    """Return the verdict table (header, rows) and its failure lines (one per failed entry).

    A row per scenario and family: winner, margin to the second, and the ranking with each
    entry's score (the failed entries counted at its end).
    """
    header = ["scenario", "gains", "winner", "margin to second", "ranking (score)"]
    rows, lines = [], []
    for r in rs:
        ranking = " < ".join(f"{e.name} {e.score:.4g}" for e in r.ranked)
        if r.failed:
            ranking += (" · " if ranking else "") + f"{len(r.failed)} failed"
        winner = r.winner.name if r.winner else "none (all failed)"
        rows.append([f"{r.scenario_id}: {r.metric}", r.family, winner, r.margin(), ranking])
        lines += [f"{r.scenario_id}, {e.name}: {e.failure}" for e in r.failed]
    return header, rows, lines
