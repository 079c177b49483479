"""The robustness section: tables and plots of a campaign's robustness stages (HTML + Markdown).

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

from quadctl.campaigns.montecarlo import summarise
from quadctl.campaigns.render import image, render, table
from quadctl.campaigns.spec import CampaignSpec, scenario_run
from quadctl.campaigns.tables import to_markdown
from quadctl.runtime.outdir import save_figure


def _fmt_ci(ci: tuple[float, float]) -> str:
    return "n/a" if any(math.isnan(x) for x in ci) else f"[{ci[0]:.3f}, {ci[1]:.3f}]"


def _styles(spec: CampaignSpec, labels: list[str]) -> dict[str, dict[str, Any]]:
    """Line style of each label: one colour per control law, one dash per gain set of it.

    Twelve labels (six laws, two gain sets each) would repeat matplotlib's ten default
    colours; a law keeps its colour across its gain sets, told apart by the line style.
    """
    names = {c.label: c.name for c in spec.controllers}  # label -> law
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


def _save(plt: Any, fig: Any, path: Path) -> Path:
    """Lay out ``fig``, write it to ``path`` (110 dpi, never through a link) and close it."""
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def write_figures(
    spec: CampaignSpec, flights: dict[str, list[dict[str, Any]]], out: Path
) -> list[Path]:
    """CDF of the RMS error and success rate against the wind speed, as PNGs in ``out``."""
    from quadctl.sim.plots import file_figures

    mc = spec.montecarlo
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
    ax.axvline(mc.max_rms_error, color="k", ls=":", lw=1, label="success bound")
    ax.set_xscale("log")
    ax.set_xlabel("RMS position error [m]")
    ax.set_ylabel("fraction of flights")
    ax.set_title(f"{spec.name}: CDF of the tracking error")
    ax.grid(True, which="both", alpha=0.3)
    _legend_outside(ax)
    paths.append(_save(plt, fig, out / "mc_error_cdf.png"))

    fig, ax = plt.subplots(figsize=(9.5, 4.2))
    width = min(b - a for a, b in zip(mc.wind_bins[:-1], mc.wind_bins[1:]))
    for k, (label, fl) in enumerate(flights.items()):
        s = summarise(mc, fl)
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
    paths.append(_save(plt, fig, out / "mc_success_vs_wind.png"))
    return paths


def _criteria(spec: CampaignSpec) -> str:
    mc = spec.montecarlo
    run = scenario_run(spec, mc.scenario_id)
    duration = "" if run.duration_s is None else f"{run.duration_s:g} s flights, "
    return (
        f"Success: status ok, RMS position error <= {mc.max_rms_error} m, peak <= "
        f"{mc.max_error} m, rotor saturation <= {mc.max_saturation_time} s. "
        f"{duration}scenario {run.scenario} ({mc.scenario_id})."
    )


def _rows(
    spec: CampaignSpec, flights: dict[str, list[dict[str, Any]]], replay: str
) -> tuple[list[list[Any]], list[list[Any]], list[list[Any]]]:
    """Summary, wind-bin and worst-draw rows, one summary row per entry."""
    summary, bins, worst = [], [], []
    for label, fl in flights.items():
        s = summarise(spec.montecarlo, fl)
        fails = "; ".join(f"{k}: {v}" for k, v in s["failures"].items()) or "-"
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
    return summary, bins, worst


SUMMARY_HEADER = [
    "controller",
    "flights",
    "success",
    "Wilson 95 %",
    "Clopper-Pearson 95 %",
    "RMS p50 [m]",
    "RMS p95 [m]",
    "wind tolerated [m/s]",
    "failures",
]
WORST_HEADER = ["controller", "draw", "status", "RMS [m]", "parameters", "replay"]


def tables_markdown(
    spec: CampaignSpec, flights: dict[str, list[dict[str, Any]]], replay: str
) -> str:
    """Return the robustness tables as Markdown (``replay``: the command that replays a draw)."""
    summary, _, worst = _rows(spec, flights, replay)
    for row in worst:
        row[-1] = f"`{row[-1]}`"
    return (
        f"# Robustness: {spec.name}\n\n{spec.description}\n\n{_criteria(spec)}\n\n"
        + to_markdown(SUMMARY_HEADER, summary)
        + "\n\n## Worst draws\n\n"
        + to_markdown(WORST_HEADER, worst)
        + "\n"
    )


def _uncertainty_rows(spec: CampaignSpec) -> list[list[str]]:
    return [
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
        for k, d in sorted(spec.montecarlo.uncertainty.items())
    ]


def section_context(
    spec: CampaignSpec,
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
        The campaign and its Monte Carlo flights per label
        (:func:`~quadctl.campaigns.montecarlo.read_flights`; empty: no Monte Carlo part).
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
    from quadctl.campaigns.fault_cases import FAULT_ONSET
    from quadctl.campaigns.faults_table import survival_rows

    rb: dict[str, Any] = {
        "level": level,
        "name": spec.name,
        "description": spec.description,
        "criteria": "",
        "summary": None,
        "command": command,
        "faults": None,
        "faults_legend": None,
        "faults_note": "",
    }
    if flights:
        mc = spec.montecarlo
        summary, bins, worst = _rows(spec, flights, replay)
        edges = mc.wind_bins
        bins_header = [f"{lo:g}-{hi:g} m/s" for lo, hi in zip(edges[:-1], edges[1:])]
        rb |= {
            "criteria": _criteria(spec),
            "summary": table(SUMMARY_HEADER, summary),
            "bins": table(["controller", *bins_header], bins),
            "worst": table(WORST_HEADER, worst, "text"),
            "uncertainty": table(
                ["parameter", "distribution", "kind", "values"], _uncertainty_rows(spec), "text"
            ),
            "images": [image(p) for p in write_figures(spec, flights, fig_dir)],
        }
    if faults:
        fa = spec.faults
        run = scenario_run(spec, fa.scenario_id)
        header, rows, legend = survival_rows(spec, faults)
        rb["faults"] = table(header, rows, "text")
        rb["faults_legend"] = table(["fault", "what happens"], legend, "text")
        onset = "" if run.duration_s is None else f" at t = {FAULT_ONSET * run.duration_s:g} s"
        rb["faults_note"] = (
            f"Each controller flies {fa.scenario_id} ({run.scenario}) on the nominal vehicle "
            f"without wind, the fault switching on{onset} ({FAULT_ONSET:.0%} of the flight). "
            f"Survived: status ok and the position error within the bounds (RMS <= "
            f"{fa.max_rms_error} m, peak <= {fa.max_error} m); the RMS error in brackets, "
            "else the status or the peak error."
        )
    return rb


def faults_markdown(spec: CampaignSpec, faults: list[dict[str, Any]]) -> str:
    """Return the fault-survival table as Markdown."""
    from quadctl.campaigns.faults_table import survival_rows

    header, rows, legend = survival_rows(spec, faults)
    return (
        "## Fault survival\n\n"
        + to_markdown(header, rows)
        + "\n\n"
        + to_markdown(["fault", "what happens"], legend)
        + "\n"
    )


def write_report(
    spec: CampaignSpec,
    flights: dict[str, list[dict[str, Any]]],
    out: str | Path,
    spec_arg: str,
    faults: list[dict[str, Any]] | None = None,
) -> Path:
    """Write ``robustness.md``, ``robustness.html`` and figures into ``out``; return the HTML."""
    import datetime as _dt
    import platform

    from quadctl.runtime.outdir import atomic_write

    out = Path(out)
    replay = f"quadctl montecarlo {spec_arg} --out {out}"
    md = tables_markdown(spec, flights, replay)
    if faults:
        md += "\n" + faults_markdown(spec, faults)
    atomic_write(out / "robustness.md", lambda fh: fh.write(md.encode()))
    rb = section_context(
        spec, flights, out / "figures", f"quadctl montecarlo {spec_arg}", replay, faults
    )
    page = render(
        "robustness.html.j2",
        rb=rb,
        command=f"quadctl montecarlo {spec_arg}",
        host=platform.node() or "unknown host",
        generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    )
    p = out / "robustness.html"
    atomic_write(p, lambda fh: fh.write(page.encode()))
    return p
