"""One small page per campaign run, with the command that reproduces it alone.

``runs/<run_id>/index.html`` holds the run's status and metrics, the settings that made it
(controller and every gain as flown, vehicle, scenario parameters, simulator settings),
one figure of its tracking errors and rotor speeds (``plots.png``,
:func:`quadctl.sim.plots.plot_run_page`), links to ``result.npz``, ``log.csv``,
``view3d.html`` and, when written, ``log.mcap``, and the exact ``quadctl simulate`` command
that flies the same run on its own. The gains are written to ``gains.toml`` beside the page
(every value as flown), so the command does not depend on the campaign file.
"""

from __future__ import annotations

import html
import json
import shlex
from pathlib import Path
from typing import Any

from quadctl.campaigns.spec import REFERENCE_SCENARIO, CampaignSpec, RunSpec
from quadctl.campaigns.store import RUNS_DIR
from quadctl.runtime.outdir import atomic_write
from quadctl.sim.result import SimResult

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:1.5em auto;
max-width:1100px;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em;display:block;max-width:100%;
overflow-x:auto}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:right}
th{background:#f3f3f3} td:first-child,th:first-child{text-align:left}
table.text td{text-align:left;overflow-wrap:break-word}
img{max-width:100%;border:1px solid #eee;margin:.4em 0}
pre{background:#f6f6f6;padding:.6em;overflow-x:auto;white-space:pre-wrap}
.ok{color:#1a7f37} .bad{color:#b42318} .note{color:#555;font-size:.9em}
"""


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v))
    return json.dumps(str(v))


def write_gains_file(path: Path, controller: str, gains: dict[str, Any]) -> Path:
    """Write a gains TOML file holding every gain as flown (floats written exactly)."""
    lines = [f"controller = {json.dumps(controller)}", "", "[gains]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in gains.items()]
    text = "\n".join(lines) + "\n"
    atomic_write(path, lambda fh: fh.write(text.encode()))
    return path


def flown_gains(spec: CampaignSpec, run: RunSpec) -> dict[str, Any]:
    """Every gain of the run's controller as the campaign flew it."""
    from quadctl.campaigns.run import resolve_gains
    from quadctl.campaigns.store import entry_of
    from quadctl.controllers.gains import gains_to_dict

    return gains_to_dict(resolve_gains(entry_of(spec, run)))


def simulate_argv(
    spec: CampaignSpec, run: RunSpec, res: SimResult, gains_file: Path | None, out: str
) -> list[str]:
    """Return the ``quadctl simulate`` arguments that fly ``run`` alone, as the campaign flew it."""
    entry = next(c for c in spec.controllers if c.label == run.controller)
    cfg = res.meta.get("config", {})
    argv = ["quadctl", "simulate", "--controller", entry.name, "--vehicle", spec.vehicle]
    if gains_file is not None:
        argv += ["--gains", str(gains_file)]
    if run.scenario == REFERENCE_SCENARIO:
        argv += ["--reference", str(run.reference_file), "--reference-kind", run.reference_kind]
        if run.reference_kind == "samples":
            argv += [
                "--reference-tolerance",
                repr(run.reference_tolerance_m),
                "--reference-yaw-tolerance",
                repr(run.reference_tolerance_rad),
            ]
    else:
        argv += ["--scenario", run.scenario]
        if run.amplitude_deg is not None:
            argv += ["--amplitude", repr(run.amplitude_deg)]
        if run.omega_rad_s is not None:
            argv += ["--omega", repr(run.omega_rad_s)]
    argv += [
        "--duration",
        repr(float(cfg["duration"])),
        "--rate",
        repr(spec.rate_hz),
        "--delay",
        repr(spec.sensor_delay_s),
        "--log-rate",
        repr(spec.log_rate_hz),
        "--mixer-priority",
        entry.mixer_priority,
        "--feedforward",
        run.feedforward,
        "--out",
        out,
    ]
    return argv


def _rows(d: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    rows = []
    for k, v in d.items():
        if isinstance(v, dict):
            rows += _rows(v, f"{prefix}{k}.")
        elif isinstance(v, list) and len(v) > 8:
            rows.append((prefix + k, f"{len(v)} values"))
        else:
            rows.append((prefix + k, v if isinstance(v, str) else json.dumps(v)))
    return rows


def _table(header: tuple[str, ...], rows: list[tuple[Any, ...]], cls: str = "") -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    b = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows
    )
    return f'<table class="{cls}"><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>'


def _metrics_table(m: dict[str, Any]) -> str:
    axes = m.get("axes", {})
    cols: list[str] = []
    for a in axes.values():
        cols += [k for k in a if k not in cols]
    rows = [
        (
            ax,
            *(
                "" if a.get(c) is None else f"{a[c]:.4g}" if isinstance(a[c], float) else a[c]
                for c in cols
            ),
        )
        for ax, a in axes.items()
    ]
    return _table(("axis", *cols), rows)


def _show(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


def _stale(path: Path, source: Path) -> bool:
    return not path.is_file() or path.stat().st_mtime < source.stat().st_mtime


def write_run_files(
    out: Path, vehicle: str, run_id: str, label: str, mcap: bool = False
) -> SimResult | None:
    """Write the files a run's page links that are older than its ``result.npz``.

    ``log.csv``, ``plots.png``, ``view3d.html`` (and ``log.mcap`` if
    ``mcap``) in ``out/runs/<run_id>/``; ``vehicle`` is the campaign's vehicle, ``label``
    the run's controller label. Returns the loaded result (``None`` without one). A file
    already newer than the result is kept, so files drawn while the campaign flew are not
    drawn again by the report.
    """
    from quadctl.sim.plots import plot_run_page
    from quadctl.sim.view3d import write_view
    from quadctl.vehicle import load_vehicle

    d = out / RUNS_DIR / run_id
    npz = d / "result.npz"
    if not npz.is_file():
        return None
    res = SimResult.load_npz(npz)
    veh = None
    if _stale(d / "log.csv", npz):
        res.save_csv(d / "log.csv")
    if mcap and _stale(d / "log.mcap", npz):
        from quadctl.sim.mcap_log import write_mcap

        write_mcap(res, d / "log.mcap")
    if _stale(d / "plots.png", npz):
        veh = load_vehicle(vehicle)
        plot_run_page(res, d / "plots.png", float(veh.max_rotor_speed))
    if _stale(d / "view3d.html", npz):
        veh = veh or load_vehicle(vehicle)
        write_view(
            [(label, res)],
            d / "view3d.html",
            title=run_id,
            arm_length=float(veh.arm_length),
            waypoints=res.meta.get("scenario_params", {}).get("waypoints"),
        )
    return res


def write_run_page(
    out: Path, spec: CampaignSpec, run: RunSpec, metrics: dict[str, Any], mcap: bool = False
) -> Path:
    """Write ``out/runs/<run_id>/index.html`` and the files it links (see the module)."""
    d = out / RUNS_DIR / run.run_id
    status = str(metrics.get("status"))
    parts = [
        f'<p><a href="../../index.html">&larr; campaign {html.escape(spec.name)}</a></p>',
        f"<h1>{html.escape(run.run_id)}</h1>",
    ]
    cls = "ok" if status == "ok" else "bad"
    parts.append(
        f'<p>Status: <b class="{cls}">{html.escape(status)}</b>'
        + (f" &mdash; {html.escape(str(metrics.get('error', '')))}" if status == "error" else "")
        + "</p>"
    )
    res = None if status == "error" else write_run_files(out, spec.vehicle, run.run_id,
                                                          run.controller, mcap)  # fmt: skip
    if res is not None:
        flown = flown_gains(spec, run)
        gains = None
        if flown is not None:
            gains = write_gains_file(d / "gains.toml", res.meta["controller"], flown).resolve()
        argv = simulate_argv(spec, run, res, gains, f"out/rerun/{run.run_id}")
        files = [
            ("result.npz", "every array of the run (numpy)"),
            ("log.csv", "time histories, units in the header"),
            ("view3d.html", "interactive 3D view"),
        ]
        if gains is not None:
            files.append(("gains.toml", "the gains as flown"))
        if (d / "log.mcap").is_file():
            files.insert(2, ("log.mcap", "for Foxglove and PlotJuggler"))
        parts.append(
            "<h2>Files</h2><ul>"
            + "".join(
                f'<li><a href="{f}">{f}</a> <span class="note">{html.escape(w)}</span></li>'
                for f, w in files
            )
            + "</ul>"
        )
        parts.append("<h2>Metrics</h2>" + _metrics_table(metrics))
        other = {
            k: v
            for k, v in metrics.items()
            if k not in ("axes", "settings_key") and not isinstance(v, dict)
        }
        parts.append(_table(("metric", "value"), [(k, _show(v)) for k, v in other.items()], "text"))
        parts.append('<h2>Plots</h2><img src="plots.png" alt="tracking errors and rotor speeds">')
        parts.append(
            "<h2>Reproduce this run alone</h2><pre>" + html.escape(shlex.join(argv)) + "</pre>"
            '<p class="note">Run from the folder the campaign was run from (the vehicle and '
            "reference paths are as the campaign gave them); it writes the same log as this "
            "run.</p>"
        )
        settings = {
            "controller": {"name": res.meta.get("controller"), "label": run.controller},
            "gains": flown if flown is not None else "the controller's own (no gains type)",
            "vehicle": spec.vehicle,
            "scenario": {"name": run.scenario, **res.meta.get("scenario_params", {})},
            "simulator": res.meta.get("config", {}),
        }
        parts.append("<h2>Settings</h2>" + _table(("setting", "value"), _rows(settings), "text"))
    page = (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(run.run_id)}</title>"
        f"<style>{_CSS}</style></head><body>{''.join(parts)}</body></html>"
    )
    atomic_write(d / "index.html", lambda fh: fh.write(page.encode()))
    return d / "index.html"
