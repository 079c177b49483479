"""Figures of a replay (measured against predicted) and of a fit (per channel, residuals).

Figures are built on :class:`matplotlib.figure.Figure` (rendered by Agg), never through
pyplot, so writing them neither changes nor opens the user's interactive backend.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

import numpy as np

from quadctl.runtime.outdir import atomic_write, inside


def _figure(rows: int, cols: int, size: tuple[float, float]) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.07, hspace=0.25, wspace=0.2)
    return fig, fig.subplots(rows, cols, squeeze=False)


def _save(fig: Any, out: Path, name: str) -> Path:
    path = inside(out, name)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
    return path


def replay_figure(
    flight: Any, xs: Any, starts: np.ndarray, horizon_s: float, out: Path, name: str
) -> Path:
    """Measured position and attitude against the predicted windows (every horizon)."""
    from quadctl.core.lie import quats_to_euler_zyx

    steps = int(round(horizon_s / flight.dt))
    t = flight.t
    keep = [0]
    for i, s in enumerate(starts):
        if s >= starts[keep[-1]] + steps:
            keep.append(i)
    fig, ax = _figure(3, 2, (12, 8))
    eul = np.degrees(quats_to_euler_zyx(flight.quat_wxyz))
    labels_p = ("north [m]", "east [m]", "down [m]")
    labels_a = ("roll [deg]", "pitch [deg]", "yaw [deg]")
    for k in range(3):
        ax[k, 0].plot(t, flight.pos_E[:, k], "k", lw=1, label="measured (Vicon)")
        ax[k, 1].plot(t, eul[:, k], "k", lw=1, label="measured (Vicon)")
        ax[k, 0].set_ylabel(labels_p[k])
        ax[k, 1].set_ylabel(labels_a[k])
    pos = np.asarray(xs.pos_E)[keep]
    quat = np.asarray(xs.quat_wxyz)[keep]
    # one line per axis: the windows joined with NaN breaks (fast to draw)
    tt = np.concatenate([np.append(t[s : s + steps + 1], np.nan) for s in starts[keep]])
    p_all = np.concatenate([np.vstack([p, np.full((1, 3), np.nan)]) for p in pos])
    e_all = np.concatenate(
        [np.vstack([np.degrees(quats_to_euler_zyx(q)), np.full((1, 3), np.nan)]) for q in quat]
    )
    for k in range(3):
        ax[k, 0].plot(tt, p_all[:, k], "C3", lw=1.2, label="predicted (open loop)")
        ax[k, 1].plot(tt, e_all[:, k], "C3", lw=1.2, label="predicted (open loop)")
    for a in ax[-1]:
        a.set_xlabel("time [s]")
    ax[0, 0].legend(loc="best", fontsize=8)
    ax[0, 1].legend(loc="best", fontsize=8)
    fig.suptitle(
        f"{flight.record.source}: replay, restarted from the measured state every {horizon_s:g} s"
    )
    return _save(fig, out, name)


def fit_figures(preds: list[dict[str, np.ndarray]], sources: list[str], out: Path) -> list[Path]:
    """Per log: measured against predicted accelerations (3 s), and residual histograms."""
    paths = []
    for n, (p, src) in enumerate(zip(preds, sources)):
        has_lin = p["accel_pred"] is not None
        fig, ax = _figure(3, 3, (14, 8))
        t = p["t"]
        span = (t >= t[0] + 10.0) & (t <= t[0] + 13.0) if t[-1] - t[0] > 13 else slice(None)
        names_a = ("dp/dt [rad/s^2]", "dq/dt [rad/s^2]", "dr/dt [rad/s^2]")
        for k in range(3):
            ax[k, 0].plot(t[span], p["alpha_meas"][span, k], "k.", ms=2, label="measured (gyro)")
            ax[k, 0].plot(t[span], p["alpha_pred"][span, k], "C3", lw=1, label="model")
            ax[k, 0].set_ylabel(names_a[k])
            ax[k, 2].hist(p["alpha_pred"][:, k] - p["alpha_meas"][:, k], bins=60, color="C0")
            ax[k, 2].set_xlabel(f"residual {names_a[k]}")
            if has_lin:
                ax[k, 1].plot(
                    t[span], p["accel_meas"][span, k], "k.", ms=2, label="measured (Vicon)"
                )
                ax[k, 1].plot(t[span], p["accel_pred"][span, k], "C3", lw=1, label="model")
                ax[k, 1].set_ylabel(f"a_{'NED'[k]} [m/s^2]")
        if not has_lin:
            ax[0, 1].plot(t[span], p["fz_meas"][span], "k.", ms=2, label="measured (accelerometer)")
            ax[0, 1].plot(t[span], p["fz_pred"][span], "C3", lw=1, label="model")
            ax[0, 1].set_ylabel("specific force z_B [m/s^2]")
        ax[0, 0].legend(fontsize=8)
        ax[0, 1].legend(fontsize=8)
        fig.suptitle(f"{src}: fit per channel (3 s shown) and residuals (all usable samples)")
        paths.append(_save(fig, out, f"fit_{n + 1}.png"))
    return paths


def allan_figure(noise: Any, out: Path) -> Path:
    """Allan deviation of gyro and accelerometer at rest, with the fitted white-noise lines."""
    fig, ax = _figure(1, 2, (12, 4.5))
    for a, fit, unit, title in (
        (ax[0, 0], noise.gyro, "rad/s", "gyro"),
        (ax[0, 1], noise.accel, "m/s^2", "accelerometer"),
    ):
        for k, axis in enumerate("xyz"):
            a.loglog(fit.taus, fit.sigma[:, k], f"C{k}", label=f"{axis}")
            a.loglog(fit.taus, fit.density[k] / np.sqrt(fit.taus), f"C{k}--", lw=0.8)
        a.set_xlabel("tau [s]")
        a.set_ylabel(f"Allan deviation [{unit}]")
        a.set_title(f"{title}: dashed N / sqrt(tau)")
        a.legend(fontsize=8)
    fig.suptitle(f"IMU at rest, {noise.seconds:.1f} s at {noise.rate_hz:.0f} Hz")
    return _save(fig, out, "allan.png")


def fit_page(out: Path, title: str, sections: list[tuple[str, str]], images: list[Path]) -> Path:
    """Write a self-contained HTML page: preformatted sections and the images inline."""
    body = [f"<h1>{html.escape(title)}</h1>"]
    for head, text in sections:
        body.append(f"<h2>{html.escape(head)}</h2><pre>{html.escape(text)}</pre>")
    for img in images:
        data = base64.b64encode(img.read_bytes()).decode()
        body.append(
            f'<p><img alt="{html.escape(img.name)}" src="data:image/png;base64,{data}"></p>'
        )
    doc = (
        "<!doctype html><meta charset='utf-8'><title>"
        + html.escape(title)
        + "</title>"
        + "\n".join(body)
    )
    path = inside(out, "fit.html")
    atomic_write(path, lambda fh: fh.write(doc.encode()))
    return path
