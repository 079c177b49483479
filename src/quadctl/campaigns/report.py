"""The campaign report: one self-contained HTML page (images embedded), plus the tables
as Markdown and CSV beside it, and the figures as PNG files."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
from pathlib import Path

from quadctl.campaigns import figures as figs
from quadctl.campaigns.run import LAST_CALL, RUNS_DIR, load_run_metrics
from quadctl.campaigns.spec import CampaignSpec
from quadctl.campaigns.tables import _fmt, claims_rows, scenario_table, to_csv, to_markdown
from quadctl.core.outdir import locked
from quadctl.sim.result import SimResult, _atomic_write

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1150px;color:#222;line-height:1.4}
h1{font-size:1.6em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em} th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}
th{background:#f3f3f3} td:first-child,th:first-child{text-align:left} table.text td,table.text th{text-align:left}
img{max-width:100%;border:1px solid #eee;margin:.4em 0}
.ok{color:#1a7f37} .bad{color:#b42318} .note{color:#555;font-size:.9em}
.agrees{color:#1a7f37;font-weight:600} .differs{color:#b42318;font-weight:600}
"""


def _img(p: Path) -> str:
    data = base64.b64encode(p.read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(p.stem)}" title="{html.escape(p.name)}">'


def _table_html(header: list[str], rows: list[list], cls: str = "") -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = []
    for r in rows:
        cells = []
        for c in r:
            txt = _fmt(c)
            cls = ""
            if txt in ("ok", "agrees") or (isinstance(c, bool) and c):
                cls = ' class="ok"' if txt != "agrees" else ' class="agrees"'
            elif txt in ("diverged", "singular", "hit_ground", "differs") or txt.startswith("error") or (isinstance(c, bool) and not c):
                cls = ' class="bad"' if txt != "differs" else ' class="differs"'
            cells.append(f"<td{cls}>{html.escape(txt)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    attr = f' class="{cls}"' if cls else ""
    return f"<table{attr}><thead><tr>{h}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def build_report(spec: CampaignSpec, out: str | Path) -> Path:
    """Write ``out/index.html``, ``out/comparison.md``, ``out/tables/*`` and ``out/figures/*``.

    Only runs flown with this campaign's current inputs and whose results pass their
    checksum are shown (:func:`quadctl.campaigns.run.load_run_metrics`); the page says
    which runs are missing and why, and which the last call reused. The output folder is
    locked while the report is written.
    """
    out = Path(out)
    with locked(out):
        return _build_report(spec, out)


def _reuse_rows(spec: CampaignSpec, out: Path, missing: dict[str, str]) -> list[list[str]]:
    rows = []
    try:
        call = json.loads((out / LAST_CALL).read_text())
    except (OSError, ValueError):
        call = None
    if isinstance(call, dict) and call.get("campaign") == spec.name:
        reused = [r for r in call.get("reused", []) if r not in missing]
        rows.append(["reused from an earlier call", f"{len(reused)}: " + (", ".join(reused) or "none")])
        flown = call.get("flown", {})
        if flown:
            rows.append(["flown by the last call", ", ".join(f"{k} ({v})" for k, v in flown.items())])
    if missing:
        rows.append(["not shown", ", ".join(f"{k} ({v})" for k, v in missing.items())])
    return rows


def _build_report(spec: CampaignSpec, out: Path) -> Path:
    missing: dict[str, str] = {}
    metrics = load_run_metrics(out, spec, missing)
    fig_dir, tab_dir = out / "figures", out / "tables"
    fig_dir.mkdir(parents=True, exist_ok=True)
    tab_dir.mkdir(parents=True, exist_ok=True)
    order = [c.label for c in spec.controllers]
    sections, md = [], [f"# {spec.name}: comparison\n\n{spec.description}\n"]
    for sid in spec.scenario_ids:
        ms = [m for m in metrics if m["scenario_id"] == sid]
        if not ms:
            continue
        scenario = ms[0]["scenario"]
        runs = []
        for m in ms:
            p = out / RUNS_DIR / m["run_id"] / "result.npz"
            if m["status"] != "error" and p.is_file():
                runs.append(SimResult.load_npz(p))
        images = []
        if runs:
            if scenario.endswith(("-step", "-sine")):
                images = figs.attitude_figures(scenario, runs, order, fig_dir, sid)
            elif scenario == "figure8":
                sweep = len({m.get("omega_rad_s") for m in ms}) > 1
                if sweep:
                    images = [figs.sweep_figure(ms, order, fig_dir, sid)]
                    best = {}
                    for r in runs:  # plan view at the slowest frequency each controller flew
                        lab = r.meta["controller_label"]
                        w = r.meta["scenario_params"]["omega"]
                        if lab not in best or w < best[lab].meta["scenario_params"]["omega"]:
                            best[lab] = r
                    images += figs.trajectory_figures(list(best.values()), order, fig_dir, sid)
                else:
                    images = figs.trajectory_figures(runs, order, fig_dir, sid)
            else:
                images = figs.regulation_figures(scenario, runs, order, fig_dir, sid)
        header, rows = scenario_table(sid, metrics, spec)
        (tab_dir / f"{sid}.csv").write_text(to_csv(header, rows))
        (tab_dir / f"{sid}.md").write_text(to_markdown(header, rows) + "\n")
        claim_rows = claims_rows(sid, metrics)
        md.append(f"## {sid} ({scenario})\n\n" + to_markdown(header, rows) + "\n")
        parts = [f'<h2 id="{html.escape(sid)}">{html.escape(sid)} <span class="note">({html.escape(scenario)})</span></h2>']
        parts += [_img(p) for p in images]
        parts.append(_table_html(header, rows))
        if claim_rows:
            ch = ["run", "thesis says", "where", "measured", "verdict"]
            parts.append("<p><b>The thesis's statements next to the measured numbers</b></p>" + _table_html(ch, claim_rows, "text"))
            md.append("Thesis statements:\n\n" + to_markdown(ch, claim_rows) + "\n")
        errors = [m for m in ms if m["status"] == "error"]
        for m in errors:
            parts.append(f'<p class="bad">{html.escape(m["run_id"])}: {html.escape(m.get("error", ""))}</p>')
        sections.append("\n".join(parts))
    settings = [
        ["campaign", spec.name], ["source", spec.source], ["vehicle", spec.vehicle],
        ["physics", f"RK4 at {spec.rate_hz:g} Hz, controller at the physics rate"],
        ["sensor delay", f"{spec.sensor_delay_s:g} s"], ["log rate", f"{spec.log_rate_hz:g} Hz"],
        ["controllers", ", ".join(f"{c.label} ({c.name}{', ' + Path(c.gains_file).name if c.gains_file else ''}{', ' + json.dumps(c.gains) if c.gains else ', preset gains'}, mixer priority {c.mixer_priority})" for c in spec.controllers)],
        ["runs", f"{len(metrics)} of {len(spec.runs)} finished"],
        *_reuse_rows(spec, out, missing),
        ["generated", _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")],
    ]
    counts: dict[str, int] = {}
    for m in metrics:
        counts[m["status"]] = counts.get(m["status"], 0) + 1
    toc = " · ".join(f'<a href="#{html.escape(s)}">{html.escape(s)}</a>' for s in spec.scenario_ids)
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>quadctl campaign: {html.escape(spec.name)}</title>
<style>{_CSS}</style></head><body>
<h1>quadctl campaign: {html.escape(spec.name)}</h1>
<p>{html.escape(spec.description)}</p>
{f'<p class="note"><b>Read this first.</b> {html.escape(spec.notes)}</p>' if spec.notes else ""}
<p class="note">Run status: {html.escape(", ".join(f"{k} {v}" for k, v in sorted(counts.items())))}. Angles in degrees, positions in metres,
times in seconds. Rise time is 0–90 % of the step, settling time to within 2 %, phase lag from a least-squares sine fit
after the first period. Colours: one per controller throughout.</p>
<h2>Settings</h2>{_table_html(["setting", "value"], settings, "text")}
<p>{toc}</p>
{"".join(sections)}
</body></html>
"""
    index = out / "index.html"
    _atomic_write(index, lambda fh: fh.write(page.encode()))
    _atomic_write(out / "comparison.md", lambda fh: fh.write("\n".join(md).encode()))
    return index
