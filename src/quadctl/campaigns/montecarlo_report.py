"""The robustness section: tables and plots of a Monte Carlo campaign (HTML + Markdown).

Per controller: success rate with Wilson and Clopper-Pearson 95 % intervals, RMS-error
percentiles, the wind speed tolerated (the largest wind bin edge up to which every bin has
a success rate of at least 90 %), the failure statuses, and the worst draws with their
parameters and a replay command; plots: CDF of the RMS position error per controller, and
the success rate against the wind speed with Wilson intervals.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from quadctl.campaigns.montecarlo import MCSpec, summarise


def _fmt_ci(ci: tuple[float, float]) -> str:
    return "n/a" if any(math.isnan(x) for x in ci) else f"[{ci[0]:.3f}, {ci[1]:.3f}]"


def _styles(spec: MCSpec, labels: list[str]) -> dict[str, dict[str, Any]]:
    """Line style of each label: one colour per control law, one dash per gain set of it.

    Twelve labels (six laws, two gain sets each) would repeat matplotlib's ten default
    colours; a law keeps its colour across its gain sets, told apart by the line style.
    """
    names = {c.label: c.name for c in spec.controllers}
    laws = list(dict.fromkeys(names.get(label, label) for label in labels))
    colours = [f"C{i % 10}" for i in range(len(laws))]
    dashes = ["-", "--", ":", "-."]
    markers = ["o", "s", "^", "D"]
    seen: dict[str, int] = {}
    out = {}
    for label in labels:
        law = names.get(label, label)
        k = seen.get(law, 0)
        seen[law] = k + 1
        out[label] = {
            "color": colours[laws.index(law)],
            "ls": dashes[k % len(dashes)],
            "marker": markers[k % len(markers)],
        }
    return out


def _legend_outside(ax: Any) -> None:
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)


def write_figures(spec: MCSpec, flights: dict[str, list[dict[str, Any]]], out: Path) -> list[Path]:
    """CDF of the RMS error and success rate against the wind speed, as PNGs in ``out``."""
    from quadctl.sim.plots import file_figures

    plt = file_figures()
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    style = _styles(spec, list(flights))
    fig, ax = plt.subplots(figsize=(9.5, 4.2))
    for label, fl in flights.items():
        e = np.sort([f["rms_error"] for f in fl if math.isfinite(f["rms_error"])])
        if e.size:
            st = {k: v for k, v in style[label].items() if k != "marker"}
            ax.step(e, np.arange(1, e.size + 1) / len(fl), where="post", label=label, **st)
    ax.axvline(spec.max_rms_error, color="k", ls=":", lw=1, label="success bound")
    ax.set_xscale("log")
    ax.set_xlabel("RMS position error [m]")
    ax.set_ylabel("fraction of flights")
    ax.set_title(f"{spec.name}: CDF of the tracking error")
    ax.grid(True, which="both", alpha=0.3)
    _legend_outside(ax)
    fig.tight_layout()
    p = out / "mc_error_cdf.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)

    fig, ax = plt.subplots(figsize=(9.5, 4.2))
    width = min(b - a for a, b in zip(spec.wind_bins[:-1], spec.wind_bins[1:]))
    for k, (label, fl) in enumerate(flights.items()):
        s = summarise(spec, fl)
        # each series shifted a little within the bin, so that the bars do not hide each other
        shift = (k - (len(flights) - 1) / 2) * 0.5 * width / max(len(flights), 1)
        mid = [(b["low"] + b["high"]) / 2 + shift for b in s["wind_bins"] if b["n"]]
        rate = [b["rate"] for b in s["wind_bins"] if b["n"]]
        lo = [b["rate"] - b["wilson"][0] for b in s["wind_bins"] if b["n"]]
        hi = [b["wilson"][1] - b["rate"] for b in s["wind_bins"] if b["n"]]
        ax.errorbar(mid, rate, yerr=[lo, hi], capsize=2, ms=4, label=label, **style[label])
    ax.set_xlabel("steady wind speed [m/s] (bin centre; the series side by side within it)")
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"{spec.name}: success against the wind speed")
    ax.grid(True, alpha=0.3)
    _legend_outside(ax)
    fig.tight_layout()
    p = out / "mc_success_vs_wind.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths


def tables_markdown(spec: MCSpec, flights: dict[str, list[dict[str, Any]]], replay: str) -> str:
    """Return the robustness tables as Markdown (``replay``: the command that replays a draw)."""
    lines = [
        f"# Robustness: {spec.name}",
        "",
        spec.description,
        "",
        f"Success: status ok, RMS position error <= {spec.max_rms_error} m, peak <= "
        f"{spec.max_error} m, "
        f"rotor saturation <= {spec.max_saturation_time} s.",
        "",
        "| controller | flights | success | Wilson 95 % | Clopper-Pearson 95 % | RMS p50 [m] | "
        "RMS p95 [m] | wind tolerated [m/s] | failures |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    worst_lines = [
        "",
        "## Worst draws",
        "",
        "| controller | draw | status | RMS [m] | parameters | replay |",
        "|---|---|---|---|---|---|",
    ]
    for label, fl in flights.items():
        s = summarise(spec, fl)
        fails = ", ".join(f"{k} {v}" for k, v in s["failures"].items() if k != "ok") or "-"
        lines.append(
            f"| {label} | {s['n']} | {s['rate']:.3f} | {_fmt_ci(s['wilson'])} | "
            f"{_fmt_ci(s['clopper_pearson'])} | "
            f"{s['rms_percentiles'][50]:.3f} | {s['rms_percentiles'][95]:.3f} | "
            f"{s['wind_tolerated']:.0f} | {fails} |"
        )
        for f in s["worst"][:3]:
            params = ", ".join(f"{k}={v:.4g}" for k, v in sorted(f["params"].items()))
            worst_lines.append(
                f"| {label} | {f['index']} | {f['status']} | {f['rms_error']:.3g} | {params} | "
                f"`{replay} --replay {label}:{f['index']}` |"
            )
    return "\n".join(lines + worst_lines) + "\n"


def section_context(
    spec: MCSpec,
    flights: dict[str, list[dict[str, Any]]],
    fig_dir: Path,
    command: str,
    replay: str,
    faults: list[dict[str, Any]] | None = None,
    level: int = 1,
) -> dict[str, Any]:
    """Build what ``templates/robustness_section.html.j2`` shows (``rb``).

    The figures are written to ``fig_dir``.

    Parameters
    ----------
    spec, flights
        The Monte Carlo spec and its flights per label (:func:`run_montecarlo`).
    fig_dir
        Folder of the PNG figures.
    command
        The command that flew the flights (shown).
    replay
        The command prefix that replays a draw (``... --replay LABEL:INDEX`` is appended).
    faults
        Fault-survival flights (:mod:`quadctl.campaigns.faults_table`), or None.
    level
        Heading level of the section's title.
    """
    from quadctl.campaigns.faults_table import FAULT_ONSET, survival_rows
    from quadctl.campaigns.report import _image, _table

    figs = write_figures(spec, flights, fig_dir)
    summary, bins, worst = [], [], []
    for label, fl in flights.items():
        s = summarise(spec, fl)
        fails = ", ".join(f"{k} {v}" for k, v in s["failures"].items() if k != "ok") or "-"
        summary.append(
            [
                label,
                s["n"],
                f"{s['k']}/{s['n']} = {s['rate']:.3f}" if s["n"] else "-",
                _fmt_ci(s["wilson"]),
                _fmt_ci(s["clopper_pearson"]),
                f"{s['rms_percentiles'][50]:.3f}",
                f"{s['rms_percentiles'][95]:.3f}",
                f"{s['wind_tolerated']:.0f}",
                fails,
            ]
        )
        bins.append(
            [label]
            + [f"{b['rate']:.2f} ({b['k']}/{b['n']})" if b["n"] else "-" for b in s["wind_bins"]]
        )
        for f in s["worst"][:3]:
            params = ", ".join(f"{k}={v:.4g}" for k, v in sorted(f["params"].items()))
            worst.append(
                [
                    label,
                    f["index"],
                    f["status"],
                    f"{f['rms_error']:.3g}",
                    params,
                    f"{replay} --replay {label}:{f['index']}",
                ]
            )
    edges = spec.wind_bins
    unc = [
        [
            k,
            d.kind,
            "relative" if d.relative else "absolute",
            ", ".join(
                f"{n}={getattr(d, n):g}"
                for n in ("low", "high", "mean", "std")
                if math.isfinite(getattr(d, n))
                and not (n in ("mean", "std") and d.kind == "uniform")
            ),
        ]
        for k, d in sorted(spec.uncertainty.items())
    ]
    rb: dict[str, Any] = {
        "level": level,
        "name": spec.name,
        "description": spec.description,
        "criteria": (
            f"Success: status ok, RMS position error <= {spec.max_rms_error} m, "
            f"peak <= {spec.max_error} m, rotor saturation <= {spec.max_saturation_time} s. "
            f"{spec.duration:g} s flights, scenario {spec.scenario}."
        ),
        "summary": _table(
            [
                "controller",
                "flights",
                "success",
                "Wilson 95 %",
                "Clopper-Pearson 95 %",
                "RMS p50 [m]",
                "RMS p95 [m]",
                "wind tolerated [m/s]",
                "failures",
            ],
            summary,
        ),
        "bins": _table(
            ["controller"] + [f"{lo:g}-{hi:g} m/s" for lo, hi in zip(edges[:-1], edges[1:])], bins
        ),
        "worst": _table(
            ["controller", "draw", "status", "RMS [m]", "parameters", "replay"], worst, "text"
        ),
        "uncertainty": _table(["parameter", "distribution", "kind", "values"], unc, "text"),
        "images": [_image(p) for p in figs],
        "command": command,
        "faults": None,
        "faults_legend": None,
        "faults_note": "",
    }
    if faults:
        header, rows, legend = survival_rows(spec, faults)
        rb["faults"] = _table(header, rows, "text")
        rb["faults_legend"] = _table(["fault", "what happens"], legend, "text")
        rb["faults_note"] = (
            f"Each controller flies the {spec.scenario} ({spec.duration:g} s) on the nominal "
            f"vehicle without wind, the fault switching on at t = "
            f"{FAULT_ONSET * spec.duration:g} s. Survived: status ok and the position error "
            f"within the success bounds (RMS <= {spec.max_rms_error} m, peak <= "
            f"{spec.max_error} m); the RMS error in brackets, else the status or the peak error."
        )
    return rb


def faults_markdown(spec: MCSpec, faults: list[dict[str, Any]]) -> str:
    """Return the fault-survival table as Markdown."""
    from quadctl.campaigns.faults_table import survival_rows
    from quadctl.campaigns.tables import to_markdown

    header, rows, legend = survival_rows(spec, faults)
    return (
        "## Fault survival\n\n"
        + to_markdown(header, rows)
        + "\n\n"
        + to_markdown(["fault", "what happens"], legend)
        + "\n"
    )


def write_report(
    spec: MCSpec,
    flights: dict[str, list[dict[str, Any]]],
    out: str | Path,
    spec_arg: str,
    faults: list[dict[str, Any]] | None = None,
) -> Path:
    """Write ``robustness.md``, ``robustness.html`` and figures into ``out``; return the HTML."""
    import datetime as _dt
    import platform

    from quadctl.campaigns.report import _CSS, _environment

    out = Path(out)
    replay = f"quadctl montecarlo {spec_arg} --out {out}"
    md = tables_markdown(spec, flights, replay)
    if faults:
        md += "\n" + faults_markdown(spec, faults)
    (out / "robustness.md").write_text(md)
    rb = section_context(
        spec, flights, out / "figures", f"quadctl montecarlo {spec_arg}", replay, faults
    )
    page = (
        _environment()
        .get_template("robustness.html.j2")
        .render(
            css=_CSS,
            rb=rb,
            command=f"quadctl montecarlo {spec_arg}",
            host=platform.node() or "unknown host",
            generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        )
    )
    p = out / "robustness.html"
    p.write_text(page)
    return p
