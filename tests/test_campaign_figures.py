"""Campaign figures: axes scaled on the ok runs, failed runs faded and cut at their event."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadctl.campaigns import figures
from quadctl.core.status import Status
from quadctl.sim.result import SimResult

T = np.arange(0.0, 3.0, 0.01)  # log times [s]


def _run(label, euler=None, pos=None, ref_pos=None, status=Status.OK, t_event=np.inf):
    """Return a synthetic single run: the fields the figures read set, the others zero."""
    n = T.size
    shapes = {f.name: (n, 3) for f in dataclasses.fields(SimResult)}
    shapes.update({"t": (n,), "quat_wxyz": (n, 4), "meas_quat_wxyz": (n, 4)})
    shapes.update({"rotor_speed": (n, 4), "wrench": (n, 4), "throttle": (n, 4)})
    shapes.update({"saturation": (n,)})
    fields = {
        name: np.zeros(shape)
        for name, shape in shapes.items()
        if name not in ("status", "t_event", "saturation_time", "meta")
    }
    fields["t"] = T.copy()
    fields["quat_wxyz"][:, 0] = 1.0
    ref_pitch = np.radians(np.where(T >= 0.5, 20.0, 0.0))  # a 20 deg pitch step at 0.5 s
    fields["ref_euler"][:, 1] = ref_pitch
    if euler is not None:
        fields["euler"][:, 1] = euler
    fields["ref_pos_E"] = ref_pos if ref_pos is not None else np.zeros((n, 3))
    fields["pos_E"] = pos if pos is not None else fields["ref_pos_E"].copy()
    meta = {"controller_label": label, "scenario": "pitch-step", "run_id": f"s__{label}"}
    return SimResult(
        **fields,
        status=np.asarray(int(status)),
        t_event=np.asarray(t_event),
        saturation_time=np.asarray(0.0),
        meta=meta,
    )


def _overshooting():
    """Pitch overshooting to about 39 deg (a lightly damped answer to the 20 deg step)."""
    s = np.clip(T - 0.5, 0.0, None)
    return np.radians(20.0 * (1.0 - np.exp(-0.1 * s) * np.cos(6.0 * s)) * (T >= 0.5))


def _diverging():
    return np.radians(np.where(T < 1.0, 10.0 * T, 1000.0 * T))  # 1000 deg and more after 1 s


def test_response_axes_hold_every_ok_curve_and_ignore_the_failed_one():
    ok = _run("backstepping", euler=_overshooting())
    bad = _run("pid", euler=_diverging(), status=Status.LOST_CONTROL, t_event=1.0)
    fig = figures.response_figure("pitch-step", [ok, bad], ["backstepping", "pid"], "s")
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    peak = float(np.degrees(_overshooting()).max())
    assert peak > 35.0  # the old axes stopped at 20 + max(0.6 * 20, 10) = 32 deg
    assert lo <= 0.0 and peak < hi < 1.2 * peak  # every ok curve inside, scaled on it
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    cut = lines["pid [lost_control at 1 s]"]
    assert cut.get_xdata().max() <= 1.0 + 1e-12  # drawn up to its event only
    assert cut.get_alpha() == pytest.approx(figures.FADED)
    assert lines["backstepping"].get_alpha() in (None, 1.0)
    events = [ln for ln in ax.get_lines() if np.allclose(ln.get_xdata(), 1.0)]
    assert len(events) == 1  # the event marked (a vertical line at t_event)
    figures.file_figures().close(fig)


def test_plan_view_and_errors_are_scaled_on_the_ok_runs():
    ref = np.stack([np.sin(T), np.sin(2 * T) / 2, -2.0 + 0 * T], axis=1)  # 1 m lemniscate
    ok = _run("geometric", pos=ref + 0.01, ref_pos=ref)
    away = ref + np.where(T[:, None] < 2.0, 0.0, 50.0 * (T[:, None] - 2.0))  # 50 m away at 3 s
    bad = _run("pid", pos=away, ref_pos=ref, status=Status.UNSTABLE, t_event=2.5)
    order = ["geometric", "pid"]
    plan = figures.plan_figure([ok, bad], order, "f8")
    a1, a2 = plan.axes[:2]
    assert a1.get_xlim()[1] == pytest.approx(1.1 * np.abs(ref[:, :2] + 0.01).max())
    lo, hi = a2.get_ylim()
    assert lo < 1.99 and 2.0 < hi < 2.2  # about the 2 m altitude, not the failed climb to 27 m
    errs = figures.tracking_errors_figure([ok, bad], order, "f8")
    for ax in errs.axes[:3]:
        lo, hi = ax.get_ylim()
        assert -0.1 < lo and hi < 0.1  # about the ok run's 1 cm, not the failed run's 25 m
    figures.file_figures().close(plan)
    figures.file_figures().close(errs)


def test_sweep_marks_failed_runs_where_the_log_axis_shows_them():
    """A failed run's × sits at 3 % of the axes' height (a y of 0 on a log axis is never drawn)."""
    ms = [
        {"controller": "pid", "omega_rad_s": w, "status": s, "position_rms_m": e}
        for w, s, e in ((1.0, "ok", 0.01), (2.0, "ok", 0.05), (3.0, "unstable", None))
    ]
    fig = figures.sweep_plot(ms, ["pid"], "sw")
    ax = fig.axes[0]
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == 1 and list(crosses[0].get_xdata()) == [3.0]
    renderer = fig.canvas.get_renderer()
    box = ax.get_window_extent(renderer)
    drawn = (crosses[0].get_xdata()[0], crosses[0].get_ydata()[0])  # as plotted
    x, y = crosses[0].get_transform().transform(drawn)  # in pixels
    assert np.isfinite([x, y]).all() and box.x0 <= x <= box.x1 and box.y0 <= y <= box.y1
    lo, hi = ax.get_ylim()
    assert lo > 0 and lo < 0.01 and hi > 0.05  # the ok errors set the log axis
    figures.file_figures().close(fig)
