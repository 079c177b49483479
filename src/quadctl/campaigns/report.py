"""The campaign report.

One self-contained HTML page (images embedded), plus the tables as Markdown and CSV beside it, and
the figures as PNG files.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
import threading
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from markupsafe import Markup

from quadctl.campaigns import figures as figs
from quadctl.campaigns.drawing import DrawingPool
from quadctl.campaigns.linear_reasons import LinearReasons
from quadctl.campaigns.progress import Progress
from quadctl.campaigns.render import cell_class as cell_class, image, render, table
from quadctl.campaigns.robustness import robustness_context
from quadctl.campaigns.runpages import write_run_page
from quadctl.campaigns.spec import CampaignSpec
from quadctl.campaigns.store import LAST_CALL, RUNS_DIR, load_run_metrics
from quadctl.campaigns.tables import claims_rows, scenario_table, to_csv, to_markdown
from quadctl.campaigns.verdict import EVEN_PCT, rankings, verdict_rows
from quadctl.campaigns.views import trajectory_view
from quadctl.core.status import LOOP_STATUSES, Status
from quadctl.runtime.outdir import atomic_write, locked
from quadctl.sim.assess import DEFAULT_CRITERIA
from quadctl.sim.result import SimResult
from quadctl.sim.scenarios import criteria_overrides, scenario_type


def render_page(context: dict[str, Any]) -> str:
    """Return the report page from ``templates/report.html.j2`` (autoescaped)."""
    return render("report.html.j2", **context)


def build_report(
    spec: CampaignSpec,
    out: str | Path,
    mcap: bool = False,
    pool: DrawingPool | None = None,
    progress: Progress | None = None,
) -> Path:
    """Write the campaign report into ``out``.

    ``out/index.html``, ``out/comparison.md``, ``out/tables/*``, ``out/figures/*`` and a page
    per run (``out/runs/<run_id>/index.html``, with ``log.mcap`` if ``mcap``).

    Only runs flown with this campaign's current inputs and whose results pass their
    checksum are shown (:func:`quadctl.campaigns.store.load_run_metrics`); the settings say
    which runs are missing and why, and which the last call reused. The output folder is
    locked while the report is written.

    Parameters
    ----------
    spec
        The campaign whose runs are in ``out``.
    out
        The campaign's output folder (as given to :func:`quadctl.campaigns.run_campaign`).
    mcap
        Also export each run as MCAP.
    pool
        Where the figures and run pages are drawn (:class:`~quadctl.campaigns.drawing.
        DrawingPool`, as ``quadctl campaign`` passes it); default this process.
    progress
        Where the drawing is counted (figures and run pages drawn of total), if anywhere.

    Returns
    -------
    Path
        The HTML report.
    """
    out = Path(out)
    with locked(out):
        return _build_report(spec, out, mcap, pool, progress)


def _reuse_rows(spec: CampaignSpec, out: Path, missing: dict[str, str]) -> list[list[str]]:
    rows = []
    try:
        call = json.loads((out / LAST_CALL).read_text())
    except (OSError, ValueError):
        call = None
    if isinstance(call, dict) and call.get("campaign") == spec.name:
        reused = [r for r in call.get("reused", []) if r not in missing]
        rows.append(
            ["reused from an earlier call", f"{len(reused)}: " + (", ".join(reused) or "none")]
        )
        flown = call.get("flown", {})
        if flown:
            rows.append(["flown by the last call (why)", _grouped_by_reason(flown)])
    if missing:
        rows.append(["not shown", ", ".join(f"{k} ({v})" for k, v in missing.items())])
    return rows


def _grouped_by_reason(runs: dict[str, str]) -> str:
    """Return "N runs: reason" per reason, naming the runs of a reason only a few have."""
    by_reason: dict[str, list[str]] = {}
    for run, why in runs.items():
        by_reason.setdefault(str(why), []).append(run)
    parts = []
    for why, names in by_reason.items():
        if len(names) == len(runs) and len(names) > 1:
            parts.append(f"all {len(names)} ({why})")
        elif len(names) > 8:
            parts.append(f"{len(names)} runs ({why})")
        else:
            parts.append(f"{', '.join(names)} ({why})")
    return "; ".join(parts)


def _linear_reason(reasons: LinearReasons, m: dict[str, Any]) -> str:
    """Return the linearisation's reason for a failed flight (none for a run that errored)."""
    if m["status"] == "error":
        return ""
    return reasons.reason(m["controller"], scenario_type(m["scenario"]).attitude_only)


def draw_scenario(
    scenario: str, sid: str, ms: list[dict[str, Any]], order: list[str], out: Path
) -> tuple[list[Path], list[Path]]:
    """Draw a scenario's figures from its stored runs (a drawing task, any process).

    Returns the figure files and the results (``result.npz``) its 3-D view shows (none for
    scenarios without one).
    """
    fig_dir = out / "figures"
    paths = []
    for m in ms:
        p = out / RUNS_DIR / m["run_id"] / "result.npz"
        if m["status"] != "error" and p.is_file():
            paths.append(p)
    runs = [SimResult.load_npz(p) for p in paths]
    if not runs:
        return [], []
    shown_as = scenario_type(scenario).figures
    if shown_as == "attitude":
        return figs.attitude_figures(scenario, runs, order, fig_dir, sid), []
    if shown_as != "trajectory":
        return figs.regulation_figures(scenario, runs, order, fig_dir, sid), []
    if len({m.get("omega_rad_s") for m in ms}) > 1:  # a sweep
        images = [figs.sweep_figure(ms, order, fig_dir, sid)]
        best: dict[str, int] = {}
        for i, r in enumerate(runs):  # plan view at the slowest frequency each controller flew
            lab = r.meta["controller_label"]
            w = r.meta["scenario_params"]["omega"]
            if lab not in best or w < runs[best[lab]].meta["scenario_params"]["omega"]:
                best[lab] = i
        shown = [runs[i] for i in best.values()]
        images += figs.trajectory_figures(shown, order, fig_dir, sid)
        return images, [paths[i] for i in best.values()]
    images = figs.trajectory_figures(runs, order, fig_dir, sid)
    images.append(figs.setpoint_figure(runs, order, fig_dir, sid))
    return images, paths


class _DrawCount:
    """Counts the drawing tasks as they finish (from any thread) onto a :class:`Progress`."""

    def __init__(self, progress: Progress | None, total: int) -> None:
        self.progress, self.total, self.done = progress, total, 0
        self.lock = threading.Lock()
        if progress is not None:
            progress.drawing(0, total)

    def watch(self, future: Future) -> Future:
        """Count ``future`` when it finishes (at once if it has); return it."""
        if self.progress is not None:
            future.add_done_callback(self._tick)
        return future

    def _tick(self, _: Future) -> None:
        with self.lock:
            self.done += 1
            self.progress.drawing(min(self.done, self.total), self.total)


def _build_report(
    spec: CampaignSpec,
    out: Path,
    mcap: bool,
    pool: DrawingPool | None,
    progress: Progress | None = None,
) -> Path:
    missing: dict[str, str] = {}
    metrics = load_run_metrics(out, spec, missing)
    if pool is None:  # drawn here: worker processes need the caller's `__main__` guard
        with DrawingPool(0) as own:
            return _build_report(spec, out, mcap, own, progress)
    reasons = LinearReasons(spec)  # failure reasons from the linearised loop, once each
    fig_dir, tab_dir = out / "figures", out / "tables"
    fig_dir.mkdir(parents=True, exist_ok=True)
    tab_dir.mkdir(parents=True, exist_ok=True)
    order = [c.label for c in spec.controllers]
    by_sid = {sid: [m for m in metrics if m["scenario_id"] == sid] for sid in spec.scenario_ids}
    by_sid = {sid: ms for sid, ms in by_sid.items() if ms}
    run_of = {r.run_id: r for r in spec.runs}
    # the drawing first (worker processes), the tables and linearisations here meanwhile;
    # files of runs still being drawn (handed over while the campaign flew) are waited for
    waiting = pool.pending()
    count = _DrawCount(progress, len(waiting) + len(by_sid) + sum(map(len, by_sid.values())))
    for f in waiting:
        count.watch(f)
    pool.drain()
    drawn = {
        sid: count.watch(pool.submit(draw_scenario, ms[0]["scenario"], sid, ms, order, out))
        for sid, ms in by_sid.items()
    }
    pages = {
        m["run_id"]: count.watch(
            pool.submit(write_run_page, out, spec, run_of[m["run_id"]], m, mcap)
        )
        for ms in by_sid.values()
        for m in ms
    }
    v_header, v_rows, v_failed = verdict_rows(rankings(spec, metrics))
    sections, md = [], [f"# {spec.name}: comparison\n\n{spec.description}\n"]
    if v_rows:
        md.append("## Verdict\n\n" + to_markdown(v_header, v_rows) + "\n")
        if v_failed:
            md.append("Not ranked:\n\n" + "".join(f"- {line}\n" for line in v_failed))
    for sid, ms in by_sid.items():
        scenario = ms[0]["scenario"]
        header, rows = scenario_table(sid, metrics, spec)
        (tab_dir / f"{sid}.csv").write_text(to_csv(header, rows))
        (tab_dir / f"{sid}.md").write_text(to_markdown(header, rows) + "\n")
        claim_rows = claims_rows(sid, metrics)
        md.append(f"## {sid} ({scenario})\n\n" + to_markdown(header, rows) + "\n")
        ch = ["run", "thesis says", "where", "measured", "verdict"]
        if claim_rows:
            md.append("Thesis statements:\n\n" + to_markdown(ch, claim_rows) + "\n")
        failed = [
            {
                "run": m["run_id"],
                "status": m["status"],
                "reason": m.get("status_reason") or m.get("error", ""),
                "linear": _linear_reason(reasons, m),
            }
            for m in ms
            if m["status"] != "ok"
        ]
        if failed:
            md.append("Failed runs:\n\n" + "".join(
                f"- {f['run']}: {f['status']} ({f['reason']}). {f['linear']}\n" for f in failed
            ))  # fmt: skip
        sections.append(
            {
                "id": sid,
                "scenario": scenario,
                "caption": scenario_type(scenario).caption,
                "table": table(header, rows),
                "claims": table(ch, claim_rows, "text") if claim_rows else None,
                "failed": failed,
            }
        )
    for section in sections:
        sid = section["id"]
        images, viewed = drawn[sid].result()
        view = trajectory_view([SimResult.load_npz(p) for p in viewed], sid, spec) if viewed else ""
        section["images"] = [image(p) for p in images]
        section["view"] = Markup(view) if view else ""
        section["links"] = [
            {"href": pages[m["run_id"]].result().relative_to(out).as_posix(), "text": m["run_id"]}
            for m in by_sid[sid]
        ]
    settings = [
        ["campaign", spec.name],
        ["source", spec.source],
        ["vehicle", spec.vehicle],
        ["physics", f"RK4 at {spec.rate_hz:g} Hz, controller at the physics rate"],
        ["sensor delay", f"{spec.sensor_delay_s:g} s"],
        ["log rate", f"{spec.log_rate_hz:g} Hz"],
        ["runs", f"{len(metrics)} of {len(spec.runs)} finished"],
        *_reuse_rows(spec, out, missing),
    ]
    ctrl_rows = [
        [
            c.label,
            c.name,
            (Path(c.gains_file).name if c.gains_file else "")
            + (json.dumps(c.gains) if c.gains else "")
            or "preset",
            c.mixer_priority,
            c.feedforward or "per scenario",
        ]
        for c in spec.controllers
    ]
    counts: dict[str, int] = {}
    for m in metrics:
        counts[m["status"]] = counts.get(m["status"], 0) + 1
    crit = [[name, text] for name, text in DEFAULT_CRITERIA.describe()]
    crit = [[s.name.lower(), s.message] for s in LOOP_STATUSES if s is not Status.OK] + crit
    page = render_page(
        {
            "spec": spec,
            "verdict": table(v_header, v_rows, "text verdict") if v_rows else None,
            "verdict_failed": v_failed,
            "even_pct": f"{EVEN_PCT:g}",
            "counts": sorted(counts.items(), key=lambda kv: (kv[0] != "ok", kv[0])),
            "criteria": table(["status", "criterion"], crit, "text criteria"),
            "overrides": criteria_overrides(),
            "settings": table(["setting", "value"], settings, "text"),
            "controllers": table(
                ["controller", "law", "gains", "mixer priority", "feed-forward"], ctrl_rows, "text"
            ),
            "sections": sections,
            "rb": robustness_context(spec, out),
            "command": f"quadctl campaign "
            f"{spec.source if spec.source not in ('thesis', 'envelope') else spec.name}",
            "host": platform.node() or "unknown host",
            "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        }
    )
    index = out / "index.html"
    atomic_write(index, lambda fh: fh.write(page.encode()))
    atomic_write(out / "comparison.md", lambda fh: fh.write("\n".join(md).encode()))
    return index
