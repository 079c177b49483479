"""PNG plots of a run: response against reference, tracking errors, plan view, rotors.

Angles are plotted in degrees, every axis is labelled with its unit, and the reference is
dashed black. The files are drawn on figures of their own (:func:`file_figures`, rendered
by Agg), so writing them neither changes nor opens the user's interactive matplotlib
backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadctl.core.status import Status
from quadctl.runtime.outdir import save_figure

_AXIS_COLOURS = ("tab:blue", "tab:orange", "tab:green")


class FileFigures:
    """The two calls of ``pyplot`` that figure writers use, on figures pyplot does not manage.

    ``subplots`` makes a :class:`matplotlib.figure.Figure` (``savefig`` renders it with Agg)
    that no window or pyplot state ever sees; ``close`` is there for symmetry (the figure
    is freed with its last reference).
    """

    @staticmethod
    def subplots(nrows: int = 1, ncols: int = 1, *, figsize: Any = None, **kwargs: Any) -> Any:
        """Return ``(figure, axes)`` as ``matplotlib.pyplot.subplots`` does."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        return fig, fig.subplots(nrows, ncols, **kwargs)

    @staticmethod
    def close(fig: Any) -> None:
        """Drop the figure's artists (nothing else holds it)."""
        fig.clear()


def file_figures() -> FileFigures:
    """Return the factory of figures written to files (Agg, the user's backend untouched)."""
    return FileFigures()


def pyplot() -> Any:
    """Return ``matplotlib.pyplot`` for interactive use, with the user's backend.

    quadctl never chooses a backend: the user's choice (``MPLBACKEND``, matplotlibrc, an
    earlier ``matplotlib.use``) stands, and when there is none matplotlib's own resolution
    picks an interactive backend where a display is there and Agg where none is (a headless
    process never tries to open a window). Files are written with :func:`file_figures`.
    """
    import matplotlib.pyplot as plt

    return plt


def _title(result: Any, what: str) -> str:
    meta = result.meta
    status = Status(int(result.status)).name.lower()
    who = meta.get("controller_label") or meta.get("controller", "")  # a campaign's label
    s = f"{who} — {meta.get('scenario', '')}: {what}"
    if status != "ok":
        s += f"  [status: {status} at t = {float(result.t_event):.2f} s]"
    return s


def _mark_event(ax: Any, result: Any) -> None:
    if np.isfinite(result.t_event):
        ax.axvline(float(result.t_event), color="red", lw=0.8, ls=":")


def _shade_saturation(ax: Any, result: Any) -> None:
    sat = np.asarray(result.saturation) > 0
    if sat.any():
        ax.fill_between(
            result.t,
            0,
            1,
            where=sat,
            transform=ax.get_xaxis_transform(),
            color="red",
            alpha=0.08,
            lw=0,
        )


def _finish(plt: Any, fig: Any, path: Path) -> Path:
    """Lay out ``fig``, write it to ``path`` (atomically, 110 dpi), close it; return ``path``."""
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_attitude(result: Any, path: Path) -> Path:
    """Roll, pitch, yaw [deg] against their references (attitude set-point or inner set-point)."""
    plt = file_figures()
    att_only = bool(result.meta.get("config", {}).get("attitude_only", False))
    ref = result.ref_euler if att_only else result.euler_des
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("roll φ", "pitch θ", "yaw ψ"))):
        ax.plot(
            result.t,
            np.degrees(ref[:, i]),
            "k--",
            lw=1.2,
            label="reference" if att_only else "inner set-point",
        )
        ax.plot(
            result.t,
            np.degrees(result.euler[:, i]),
            color=_AXIS_COLOURS[i],
            lw=1.5,
            label="response",
        )
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
        _mark_event(ax, result)
        _shade_saturation(ax, result)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(_title(result, "attitude"), fontsize=10)
    return _finish(plt, fig, path)


_EULER_NAMES = ("roll", "pitch", "yaw")


def _plot_errors(ax: Any, t: Any, err: Any, names: tuple[str, ...], ylabel: str) -> None:
    """Draw the three columns of ``err`` against ``t`` as ``e_<name>``, labelled and gridded."""
    for i, name in enumerate(names):
        ax.plot(t, err[:, i], color=_AXIS_COLOURS[i], label=f"e_{name}")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def plot_errors(result: Any, path: Path) -> Path:
    """Tracking errors: attitude [deg] (attitude-only runs) or position [m] and attitude [deg]."""
    plt = file_figures()
    att_only = bool(result.meta.get("config", {}).get("attitude_only", False))
    if att_only:
        err = np.degrees(
            result.ref_euler - result.euler
        )  # unwrapped: a spin reads as a growing error
        fig, ax = plt.subplots(1, 1, figsize=(8, 3.6))
        _plot_errors(ax, result.t, err, _EULER_NAMES, "attitude error (ref − response) [deg]")
        ax.set_xlabel("time [s]")
        _mark_event(ax, result)
        ax.set_title(_title(result, "tracking errors"), fontsize=10)
    else:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        err = result.pos_E - result.ref_pos_E
        _plot_errors(
            a1,
            result.t,
            err,
            ("x (North)", "y (East)", "z (Down)"),
            "position error (response − ref) [m]",
        )
        att = np.degrees(result.euler_des - result.euler)
        _plot_errors(a2, result.t, att, _EULER_NAMES, "attitude error (set-point − response) [deg]")
        a2.set_xlabel("time [s]")
        for ax in (a1, a2):
            _mark_event(ax, result)
        a1.set_title(_title(result, "tracking errors"), fontsize=10)
    return _finish(plt, fig, path)


def plot_trajectory(result: Any, path: Path) -> Path:
    """Plan view (East right, North up) [m] and altitude (−z) [m] against time."""
    plt = file_figures()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1.1, 1.4]})
    a1.plot(result.ref_pos_E[:, 1], result.ref_pos_E[:, 0], "k--", lw=1.2, label="reference")
    a1.plot(result.pos_E[:, 1], result.pos_E[:, 0], color="tab:blue", lw=1.4, label="response")
    a1.plot(result.pos_E[0, 1], result.pos_E[0, 0], "o", color="tab:blue", ms=4, label="start")
    a1.set_xlabel("y, East [m]")
    a1.set_ylabel("x, North [m]")
    a1.set_aspect("equal", adjustable="datalim")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a1.set_title("plan view", fontsize=10)
    a2.plot(result.t, -result.ref_pos_E[:, 2], "k--", lw=1.2, label="reference")
    a2.plot(result.t, -result.pos_E[:, 2], color="tab:green", lw=1.4, label="response")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("altitude −z [m]")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    _mark_event(a2, result)
    a2.set_title(_title(result, "altitude"), fontsize=10)
    return _finish(plt, fig, path)


def plot_position(result: Any, path: Path) -> Path:
    """x, y, z [m] against their references over time."""
    plt = file_figures()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("x, North [m]", "y, East [m]", "z, Down [m]"))):
        ax.plot(result.t, result.ref_pos_E[:, i], "k--", lw=1.2, label="reference")
        ax.plot(result.t, result.pos_E[:, i], color=_AXIS_COLOURS[i], lw=1.5, label="response")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        _mark_event(ax, result)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(_title(result, "position"), fontsize=10)
    return _finish(plt, fig, path)


def plot_rotors(result: Any, path: Path, max_rotor_speed: float | None = None) -> Path:
    """Rotor speeds [rad/s], with the limit and the saturated intervals shaded."""
    plt = file_figures()
    fig, ax = plt.subplots(1, 1, figsize=(8, 3.6))
    for i in range(4):
        ax.plot(result.t, result.rotor_speed[:, i], lw=1.2, label=f"rotor {i + 1}")
    if max_rotor_speed is not None:
        ax.axhline(max_rotor_speed, color="red", ls="--", lw=1, label="Ω max")
    _shade_saturation(ax, result)
    _mark_event(ax, result)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("rotor speed Ω [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=5, loc="lower right")
    ax.set_title(_title(result, "rotor speeds (red shade: mixer saturated)"), fontsize=10)
    return _finish(plt, fig, path)


class _RunPageFigure:
    """The run-page figure of one layout, drawn once and then given each run's data.

    Building the axes, their ticks and legends is most of the cost of a small figure; a
    worker drawing many run pages keeps one figure per layout (attitude-only or position)
    and replaces the curves, limits, event line, saturation shading and title of the last
    run. The layout is fixed (no ``tight_layout``): the margins are sized for the labels.
    """

    ERROR_PANELS = {
        True: (("attitude error\n(ref − response) [deg]", ("roll", "pitch", "yaw")),),
        False: (
            ("position error\n(response − ref) [m]", ("x (North)", "y (East)", "z (Down)")),
            ("attitude error\n(set-point − response) [deg]", ("roll", "pitch", "yaw")),
        ),
    }

    def __init__(self, attitude_only: bool) -> None:
        panels = self.ERROR_PANELS[attitude_only]
        height = 2.6 * (len(panels) + 1) + 0.5  # [in]
        fig, axes = file_figures().subplots(len(panels) + 1, 1, figsize=(8, height), sharex=True)
        fig.subplots_adjust(left=0.13, right=0.98, top=1 - 0.42 / height,
                            bottom=0.45 / height, hspace=0.28)  # fmt: skip
        self.fig, self.axes, self.curves, self.events, self.shade = fig, axes, [], [], None
        nan = np.full(2, np.nan)
        for ax, (ylabel, names) in zip(axes, panels):
            self.curves.append([ax.plot(nan, nan, color=_AXIS_COLOURS[i], label=f"e_{name}")[0]
                                for i, name in enumerate(names)])  # fmt: skip
            ax.set_ylabel(ylabel)
            ax.legend(fontsize=8, loc="upper right")
        rotors = axes[-1]
        self.curves.append([rotors.plot(nan, nan, lw=1.2, label=f"rotor {i + 1}")[0]
                            for i in range(4)])  # fmt: skip
        self.limit = rotors.axhline(np.nan, color="red", ls="--", lw=1, label="Ω max")
        rotors.set_ylabel("rotor speed Ω [rad/s]")
        rotors.set_xlabel("time [s]")
        rotors.legend(fontsize=8, ncol=5, loc="lower right")
        rotors.set_title("rotor speeds (red shade: mixer saturated)", fontsize=10)
        for ax in axes:
            ax.grid(alpha=0.3)
            self.events.append(ax.axvline(0.0, color="red", lw=0.8, ls=":", visible=False))
        self.title = axes[0].set_title("", fontsize=10)

    def draw(self, result: Any, path: Path, max_rotor_speed: float | None, dpi: float) -> Path:
        """Write ``path`` with this run's curves (every per-run artist replaced)."""
        if len(self.curves) == 2:  # attitude only
            data = [np.degrees(result.ref_euler - result.euler)]  # unwrapped: a spin grows
        else:
            data = [result.pos_E - result.ref_pos_E, np.degrees(result.euler_des - result.euler)]
        data.append(np.asarray(result.rotor_speed))
        for lines, values in zip(self.curves, data):
            for i, line in enumerate(lines):
                line.set_data(result.t, values[:, i])
        limit = np.nan if max_rotor_speed is None else float(max_rotor_speed)
        self.limit.set_ydata([limit, limit])
        self.limit.set_visible(max_rotor_speed is not None)
        event = bool(np.isfinite(result.t_event))
        for line in self.events:
            line.set_visible(event)
            if event:
                line.set_xdata([float(result.t_event)] * 2)
        if self.shade is not None:
            self.shade.remove()
            self.shade = None
        sat = np.asarray(result.saturation) > 0
        if sat.any():
            self.shade = self.axes[-1].fill_between(
                result.t, 0, 1, where=sat, transform=self.axes[-1].get_xaxis_transform(),
                color="red", alpha=0.08, lw=0,
            )  # fmt: skip
        for ax in self.axes:
            ax.relim(visible_only=True)
            ax.autoscale_view()
        self.title.set_text(_title(result, "tracking errors"))
        save_figure(self.fig, path, dpi=dpi)
        return path


_RUN_PAGE_FIGURES: dict[bool, _RunPageFigure] = {}


def plot_run_page(
    result: Any, path: Path, max_rotor_speed: float | None = None, dpi: float = 100
) -> Path:
    """One figure of a run for its campaign page: tracking errors above rotor speeds.

    Attitude-only runs: attitude error [deg]; position runs: position error [m] and the
    attitude error to the position loop's set-point [deg]; then the rotor speeds [rad/s]
    with the limit and the saturated intervals shaded. The event time (status not ok) is
    marked on every panel. The figure of each layout is kept and reused in the process
    (:class:`_RunPageFigure`); the file is the same as one drawn on a fresh figure.
    """
    att_only = bool(result.meta.get("config", {}).get("attitude_only", False))
    if att_only not in _RUN_PAGE_FIGURES:
        _RUN_PAGE_FIGURES[att_only] = _RunPageFigure(att_only)
    return _RUN_PAGE_FIGURES[att_only].draw(result, path, max_rotor_speed, dpi)


def plot_run(result: Any, out_dir: Path, max_rotor_speed: float | None = None) -> list[Path]:
    """All plots of a run into ``out_dir``; returns the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    att_only = bool(result.meta.get("config", {}).get("attitude_only", False))
    paths = [
        plot_attitude(result, out_dir / "attitude.png"),
        plot_errors(result, out_dir / "errors.png"),
    ]
    if not att_only:
        paths.append(plot_trajectory(result, out_dir / "trajectory.png"))
        paths.append(plot_position(result, out_dir / "position.png"))
    paths.append(plot_rotors(result, out_dir / "rotors.png", max_rotor_speed))
    return paths
