"""Chapter-4 figures of a campaign: one controller colour throughout, units on every axis."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadctl.sim.assess import attitude_error_angle, tilt_angle
from quadctl.sim.plots import file_figures
from quadctl.sim.result import SimResult
from quadctl.sim.scenarios import scenario_type

_EXTRA = (  # variants' colours, none of them a shipped law's (controllers' ``colour``)
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
    "#393b79",
    "#637939",
    "#8c6d31",
    "#843c39",
    "#7b4173",
)
_AX = {"roll": 0, "pitch": 1, "yaw": 2}


def colour(label: str, order: list[str]) -> str:
    """Return the colour of a campaign's controller label.

    A label that is a registered controller's name takes the colour of its record; any
    other label (a variant: other gains, other options) one of a palette of other colours,
    by its place among the variants of ``order`` (distinct for up to nine variants).
    """
    from quadctl.controllers import CONTROLLERS, controller_names

    names = controller_names()
    if label in names and CONTROLLERS[label].colour:
        return CONTROLLERS[label].colour
    variants = [lb for lb in order if lb not in names]  # by place among the variants only
    return _EXTRA[variants.index(label) % len(_EXTRA)] if label in variants else "#333333"


def _legend_beside(ax: object, fontsize: float = 8, **kwargs: object) -> object:
    """Put the legend of ``ax`` to the right of it, outside the plotting area; return it.

    A legend inside the axes hides the curves it names (with ten controllers or more it
    covers half a step response); :func:`_fixed_layout` then leaves room for it.
    """
    return ax.legend(  # type: ignore[attr-defined]
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0.0,
        fontsize=fontsize,
        frameon=False,
        **kwargs,
    )


MARGINS_IN = {"left": 0.8, "right": 0.2, "top": 0.4, "bottom": 0.55}
"""Fixed figure margins [in]: tick labels and axis labels (left, bottom), the title (top)."""


def _fixed_layout(
    fig: object, legend: object = None, hspace: float = 0.12, wspace: float = 0.2
) -> None:
    """Place the axes with fixed margins [in] and room on the right for ``legend``.

    Instead of ``tight_layout``, which lays out and measures every tick label of every axes
    (about as long as drawing the figure), only the legend beside the axes is measured:
    its width [in] is added to the right margin.
    """
    width, height = fig.get_size_inches()  # type: ignore[attr-defined]
    right = MARGINS_IN["right"]
    if legend is not None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        renderer = FigureCanvasAgg(fig).get_renderer()  # type: ignore[arg-type]
        right += legend.get_window_extent(renderer).width / fig.dpi + 0.1  # type: ignore[attr-defined]
    fig.subplots_adjust(  # type: ignore[attr-defined]
        left=MARGINS_IN["left"] / width,
        right=1.0 - right / width,
        top=1.0 - MARGINS_IN["top"] / height,
        bottom=MARGINS_IN["bottom"] / height,
        hspace=hspace,
        wspace=wspace,
    )


def _lbl(meta: dict, res: SimResult) -> str:
    s = meta.get("controller_label", meta.get("controller", "?"))
    p = meta.get("scenario_params", {})
    sweep = "@" in meta.get("run_id", "").split("__")[0]
    if "omega" in p and (scenario_type(meta.get("scenario", "")).kind == "trajectory" or sweep):
        s += f" ({p['omega']:g} rad/s)"
    elif "amplitude_deg" in p and sweep:
        s += f" ({p['amplitude_deg']:g}°)"
    st = str(res.status_name)
    if st == "ok":
        return s
    t = float(res.t_event)
    return f"{s} [{st} at {t:.3g} s]" if np.isfinite(t) else f"{s} [{st}]"


FADED = 0.35
"""Opacity of a failed run's curves (the ok runs, which set the axes, stay opaque)."""


def _ok(r: SimResult) -> bool:
    return int(r.status) == 0


def _cut(r: SimResult) -> SimResult:
    """Return a failed run up to its event (the samples its table is computed on); ok runs whole."""
    t_event = float(r.t_event)
    if _ok(r) or not np.isfinite(t_event) or r.t.size < 2:
        return r
    half = 0.5 * float(r.t[1] - r.t[0])
    return r.until(t_event + half + 1e-9)  # keeps the samples at t <= t_event


def _style(r: SimResult, order: list[str], lw: float) -> dict:
    """Return a run's line style: its colour, opaque if ok, faded and thinner if it failed."""
    c = colour(r.meta["controller_label"], order)
    return {"color": c, "lw": lw} if _ok(r) else {"color": c, "lw": 0.8 * lw, "alpha": FADED}


def _mark_event(ax: object, r: SimResult, order: list[str]) -> None:
    """Mark a failed run's event on a time axis (a dotted line in its colour)."""
    if not _ok(r) and np.isfinite(float(r.t_event)):
        c = colour(r.meta["controller_label"], order)
        ax.axvline(float(r.t_event), color=c, ls=":", lw=1.0, alpha=0.7)  # type: ignore[attr-defined]


def _scale_on(ax: object, arrays: list[np.ndarray], pad: float = 0.08, floor: float = 0.0) -> None:
    """Scale the y axis on ``arrays`` (the ok runs, the reference), padded by ``pad`` of the range.

    A failed run drawn beyond them leaves the axes (its label and event line say so); with
    nothing ok to scale on, the axes keep matplotlib's own limits.
    """
    vals = [np.asarray(a, dtype=float).ravel() for a in arrays if np.size(a)]
    vals = [v[np.isfinite(v)] for v in vals]
    vals = [v for v in vals if v.size]
    if not vals:
        return
    lo = min(float(v.min()) for v in vals)
    hi = max(float(v.max()) for v in vals)
    half = max(0.5 * (hi - lo) * (1.0 + 2.0 * pad), floor, 1e-9)
    mid = 0.5 * (lo + hi)
    ax.set_ylim(mid - half, mid + half)  # type: ignore[attr-defined]


def _axes_stack(
    scenario: str, runs: list[SimResult], height: float
) -> tuple[list[SimResult], tuple[str, ...], Any, Any]:
    """Return the cut runs, the scenario's excited axes and a figure of one row per axis.

    ``height`` is the height of a row [in].
    """
    plt = file_figures()
    runs = [_cut(r) for r in runs]
    axes_names = scenario_type(scenario).axes
    fig, axs = plt.subplots(
        len(axes_names), 1, figsize=(11, height * len(axes_names)), sharex=True, squeeze=False
    )
    return runs, axes_names, fig, axs


def _finish_axes_stack(fig: Any, axs: Any, title: str) -> None:
    """Put the legend beside the top row, the time label under the bottom one, and the title."""
    leg = _legend_beside(axs[0, 0])
    axs[-1, 0].set_xlabel("time [s]")
    axs[0, 0].set_title(title, fontsize=10)
    _fixed_layout(fig, leg)


def response_figure(scenario: str, runs: list[SimResult], order: list[str], stem: str) -> object:
    """Return the figure of the excited axes' response against the reference [deg].

    Failed runs are drawn faded up to their event (marked); the axes are scaled on the
    references and the ok runs.
    """
    runs, axes_names, fig, axs = _axes_stack(scenario, runs, 3.2)
    for k, an in enumerate(axes_names):
        ax = axs[k, 0]
        i = _AX[an]
        refs: list[np.ndarray] = []
        styles = ("-", "--", ":", "-.")
        for r in runs:  # one reference per distinct set-point (sweeps), each dashed
            if not any(np.array_equal(r.ref_euler[:, i], q) for q in refs):
                refs.append(r.ref_euler[:, i])
                ax.plot(
                    r.t,
                    np.degrees(r.ref_euler[:, i]),
                    "k--",
                    lw=1.1,
                    alpha=0.8,
                    label="reference" if len(refs) == 1 else None,
                )
        for r in runs:
            k_ref = next(j for j, q in enumerate(refs) if np.array_equal(r.ref_euler[:, i], q))
            ax.plot(
                r.t,
                np.degrees(r.euler[:, i]),  # unwrapped along time (SimResult.euler)
                ls=styles[k_ref % 4],
                label=_lbl(r.meta, r),
                **_style(r, order, 1.4),
            )
            _mark_event(ax, r, order)
        ok = [np.degrees(r.euler[:, i]) for r in runs if _ok(r)]
        _scale_on(ax, [np.degrees(q) for q in refs] + ok, floor=5.0)
        ax.set_ylabel(f"{an} [deg]")
        ax.grid(alpha=0.3)
    _finish_axes_stack(fig, axs, f"{stem}: response against reference")
    return fig


def error_figure(scenario: str, runs: list[SimResult], order: list[str], stem: str) -> object:
    """Return the figure of the excited axes' tracking error [deg] (scaled on the ok runs)."""
    runs, axes_names, fig, axs = _axes_stack(scenario, runs, 2.8)
    for k, an in enumerate(axes_names):
        ax = axs[k, 0]
        i = _AX[an]
        for r in runs:
            ax.plot(
                r.t,
                np.degrees(r.ref_euler[:, i] - r.euler[:, i]),
                label=_lbl(r.meta, r),
                **_style(r, order, 1.2),
            )
            _mark_event(ax, r, order)
        _scale_on(
            ax, [np.degrees(r.ref_euler[:, i] - r.euler[:, i]) for r in runs if _ok(r)], floor=1.0
        )
        ax.set_ylabel(f"{an} error [deg]")
        ax.grid(alpha=0.3)
    _finish_axes_stack(fig, axs, f"{stem}: tracking error (reference − response)")
    return fig


def _save(fig: object, path: Path) -> Path:
    fig.savefig(path, dpi=100)  # type: ignore[attr-defined]
    file_figures().close(fig)
    return path


def attitude_figures(
    scenario: str, runs: list[SimResult], order: list[str], out: Path, stem: str
) -> list[Path]:
    """Response against reference and tracking error of the excited axes [deg]."""
    return [
        _save(response_figure(scenario, runs, order, stem), out / f"{stem}_response.png"),
        _save(error_figure(scenario, runs, order, stem), out / f"{stem}_error.png"),
    ]


def plan_figure(runs: list[SimResult], order: list[str], stem: str) -> object:
    """Return the plan view (x-y) and altitude (z) figure, scaled on the reference and ok runs."""
    plt = file_figures()
    runs = [_cut(r) for r in runs]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(14, 4.8), gridspec_kw={"width_ratios": [1, 1.4]})
    r0 = runs[0]
    a1.plot(r0.ref_pos_E[:, 1], r0.ref_pos_E[:, 0], "k--", lw=1.3, label="reference")
    for r in runs:
        st = _style(r, order, 1.3)
        a1.plot(r.pos_E[:, 1], r.pos_E[:, 0], label=_lbl(r.meta, r), **st)
        a2.plot(r.t, -r.pos_E[:, 2], **st)
        _mark_event(a2, r, order)
        if not _ok(r) and r.t.size:  # where it failed, on the plan
            a1.plot(r.pos_E[-1, 1], r.pos_E[-1, 0], "x", color=st["color"], ms=7, mew=1.5)
    a2.plot(r0.t, -r0.ref_pos_E[:, 2], "k--", lw=1.3)
    ok = [r for r in runs if _ok(r)]
    plan = [r0.ref_pos_E[:, :2]] + [r.pos_E[:, :2] for r in ok]
    lim = 1.1 * max(float(np.abs(np.concatenate(plan)).max()), 0.5)  # square, about 0
    a1.set_xlim(-lim, lim)
    a1.set_ylim(-lim, lim)
    a1.set_aspect("equal")
    _scale_on(a2, [-r0.ref_pos_E[:, 2]] + [-r.pos_E[:, 2] for r in ok], floor=0.05)
    a1.set_xlabel("y, East [m]")
    a1.set_ylabel("x, North [m]")
    a1.grid(alpha=0.3)
    a1.set_title(f"{stem}: plan view", fontsize=10)
    handles, labels = a1.get_legend_handles_labels()
    leg = _legend_beside(
        a2, fontsize=8, handles=handles, labels=labels
    )  # the plan view stays clear
    a2.set_xlabel("time [s]")
    a2.set_ylabel("altitude −z [m]")
    a2.grid(alpha=0.3)
    a2.set_title("altitude", fontsize=10)
    _fixed_layout(fig, leg, wspace=0.3)
    return fig


def tracking_errors_figure(runs: list[SimResult], order: list[str], stem: str) -> object:
    """Return the x, y, z position errors [m] and the roll/pitch error [deg] against time.

    Scaled on the ok runs; failed runs faded, cut at their event (marked).
    """
    plt = file_figures()
    runs = [_cut(r) for r in runs]
    fig, axs = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    for r in runs:
        st = _style(r, order, 1.1)
        e = r.pos_E - r.ref_pos_E
        for i in range(3):
            axs[i].plot(r.t, e[:, i], label=_lbl(r.meta, r), **st)
        axs[3].plot(r.t, _tilt_error_deg(r), **st)
        for ax in axs:
            _mark_event(ax, r, order)
    ok = [r for r in runs if _ok(r)]
    for i, name in enumerate(("x, North", "y, East", "z, Down")):
        axs[i].set_ylabel(f"e {name} [m]")
        axs[i].grid(alpha=0.3)
        _scale_on(axs[i], [r.pos_E[:, i] - r.ref_pos_E[:, i] for r in ok], floor=0.05)
    _scale_on(axs[3], [_tilt_error_deg(r) for r in ok], floor=1.0)
    axs[3].set_ylabel("roll/pitch error [deg]")
    axs[3].grid(alpha=0.3)
    axs[3].set_xlabel("time [s]")
    leg = _legend_beside(axs[0], fontsize=8)
    axs[0].set_title(f"{stem}: tracking errors (response − reference)", fontsize=10)
    _fixed_layout(fig, leg)
    return fig


def _tilt_error_deg(r: SimResult) -> np.ndarray:
    return np.degrees(np.linalg.norm((r.euler_des - r.euler)[:, :2], axis=1))


def trajectory_figures(runs: list[SimResult], order: list[str], out: Path, stem: str) -> list[Path]:
    """Plan view (x-y) and altitude (z) of the figure-8, position and attitude errors."""
    return [
        _save(plan_figure(runs, order, stem), out / f"{stem}_xy_z.png"),
        _save(tracking_errors_figure(runs, order, stem), out / f"{stem}_errors.png"),
    ]


def setpoint_figure(runs: list[SimResult], order: list[str], out: Path, stem: str) -> Path:
    """Plot inner-loop attitude set-points against the response, and the attitude error.

    Position runs only, the set-points from the position loop: thesis Figs. 4.30-4.33
    (geometric on the figure-8).
    """
    plt = file_figures()
    runs = [_cut(r) for r in runs]
    fig, axs = plt.subplots(4, 1, figsize=(11, 10), sharex=True)
    for r in runs:
        st = _style(r, order, 1.3)
        for i in range(3):
            axs[i].plot(r.t, np.degrees(r.euler_des[:, i]), ls="--", **{**st, "lw": 1.0})
            axs[i].plot(r.t, np.degrees(r.euler[:, i]), label=_lbl(r.meta, r), **st)
        err = attitude_error_angle(r.quat_wxyz, r.euler_des)
        axs[3].plot(r.t, np.degrees(err), **st)
        for ax in axs:
            _mark_event(ax, r, order)
    ok = [r for r in runs if _ok(r)]
    for i, name in enumerate(("roll φ", "pitch θ", "yaw ψ")):
        axs[i].set_ylabel(f"{name} [deg]")
        axs[i].grid(alpha=0.3)
        _scale_on(
            axs[i],
            [np.degrees(r.euler[:, i]) for r in ok] + [np.degrees(r.euler_des[:, i]) for r in ok],
            floor=1.0,
        )
    _scale_on(
        axs[3], [np.degrees(attitude_error_angle(r.quat_wxyz, r.euler_des)) for r in ok], floor=1.0
    )
    axs[3].set_ylabel("attitude error [deg]")
    axs[3].grid(alpha=0.3)
    axs[3].set_xlabel("time [s]")
    leg = _legend_beside(axs[0], fontsize=7)
    axs[0].set_title(
        f"{stem}: attitude set-point (dashed) from the position loop and response (solid)",
        fontsize=10,
    )
    _fixed_layout(fig, leg)
    p = out / f"{stem}_setpoints.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def sweep_plot(metrics: list[dict], order: list[str], stem: str) -> object:
    """Return the figure of the position RMS error against figure-8 frequency; failures marked.

    A failed run has no error to plot: it is an × at the bottom of the axes (in axes
    coordinates, so the log scale shows it) at its frequency.
    """
    plt = file_figures()
    fig, ax = plt.subplots(1, 1, figsize=(10.5, 4))
    for label in order:
        ms = sorted(
            (m for m in metrics if m["controller"] == label and m.get("omega_rad_s") is not None),
            key=lambda m: m["omega_rad_s"],
        )
        if not ms:
            continue
        w = [m["omega_rad_s"] for m in ms]
        rms = [
            m.get("position_rms_m", np.nan) if m["status"] == "ok" else np.nan for m in ms
        ]  # failed: not plotted
        ax.plot(w, rms, "o-", color=colour(label, order), label=label)
        bad = [m["omega_rad_s"] for m in ms if m["status"] != "ok"]
        if bad:
            ax.plot(
                bad,
                [0.03] * len(bad),
                "x",
                color=colour(label, order),
                ms=9,
                mew=2,
                transform=ax.get_xaxis_transform(),  # x in data, y in axes fractions
                clip_on=False,
            )
    ax.set_yscale("log")
    ax.set_xlabel("figure-8 frequency ω [rad/s]")
    ax.set_ylabel("position RMS error [m]")
    ax.grid(alpha=0.3, which="both")
    leg = _legend_beside(ax)
    ax.set_title(
        f"{stem}: tracking error against frequency (× at the bottom: run failed)", fontsize=10
    )
    _fixed_layout(fig, leg)
    return fig


def sweep_figure(metrics: list[dict], order: list[str], out: Path, stem: str) -> Path:
    """Position RMS error against figure-8 frequency, per controller; failures marked."""
    return _save(sweep_plot(metrics, order, stem), out / f"{stem}_sweep.png")


def regulation_figures(
    scenario: str, runs: list[SimResult], order: list[str], out: Path, stem: str
) -> list[Path]:
    """Tilt [deg], altitude [m] and position error [m] against time (upset, disturbance)."""
    plt = file_figures()
    runs = [_cut(r) for r in runs]
    fig, axs = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    for r in runs:
        st = _style(r, order, 1.3)
        axs[0].plot(r.t, np.degrees(tilt_angle(r.quat_wxyz)), label=_lbl(r.meta, r), **st)
        axs[1].plot(r.t, -r.pos_E[:, 2], **st)
        axs[2].plot(r.t, np.linalg.norm(r.pos_E - r.ref_pos_E, axis=1), **st)
        for ax in axs:
            _mark_event(ax, r, order)
    axs[1].plot(runs[0].t, -runs[0].ref_pos_E[:, 2], "k--", lw=1.2, label="reference")
    ok = [r for r in runs if _ok(r)]
    _scale_on(axs[0], [np.degrees(tilt_angle(r.quat_wxyz)) for r in ok], floor=1.0)
    _scale_on(axs[1], [-runs[0].ref_pos_E[:, 2]] + [-r.pos_E[:, 2] for r in ok], floor=0.05)
    _scale_on(axs[2], [np.linalg.norm(r.pos_E - r.ref_pos_E, axis=1) for r in ok], floor=0.05)
    axs[0].set_ylabel("tilt from level [deg]")
    axs[1].set_ylabel("altitude −z [m]")
    axs[2].set_ylabel("|position error| [m]")
    axs[2].set_xlabel("time [s]")
    for a in axs:
        a.grid(alpha=0.3)
    leg = _legend_beside(axs[0])
    axs[0].set_title(f"{stem}: recovery", fontsize=10)
    _fixed_layout(fig, leg)
    p = out / f"{stem}_recovery.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return [p]
