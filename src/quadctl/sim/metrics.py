"""Scalar metrics of a run: step, sine and tracking figures a reader compares (chapter 4).

All functions take numpy arrays; angles in radians in, reported in degrees where named
``*_deg``. Times in seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadctl.core.lie import wrap_angle
from quadctl.core.status import Status

AXES_ATT = ("roll", "pitch", "yaw")
AXES_POS = ("x", "y", "z")


NOT_DEFINED = {
    "rise_time_s": "the response never reached 90 % of the step (or the step has zero amplitude, "
    "or comes after the end)",
    "settling_time_s": "the response never stayed within the 2 % band (or the step has zero "
    "amplitude)",
    "overshoot_pct": "the step has zero amplitude",
    "steady_state_error_deg": "the step has zero amplitude",
    "amplitude_ratio": "the run is shorter than one whole period after the first, or the sine has "
    "zero amplitude",
    "phase_lag_s": "the run is shorter than one whole period after the first, or the sine has "
    "zero amplitude",
    "phase_lag_deg": "the run is shorter than one whole period after the first, or the sine has "
    "zero amplitude",
}
"""Why a metric reads "not defined" (NaN in memory, ``null`` in ``metrics.json``)."""


def step_metrics(
    t: np.ndarray, y: np.ndarray, step_time: float, initial: float, final: float, band: float = 0.02
) -> dict[str, float]:
    """Rise time, overshoot [%], settling time and steady-state error of a step response.

    The one step-metric definition of quadctl (campaigns, ``simulate`` and the tuner's
    linear step responses use it), as the thesis reads its figures (4.2): the **rise time
    is the time from the step to the first 90 % crossing** (0-90 %), linearly
    interpolated between samples; the settling time is the last exit from the ``band``
    (2 %) around the final value; overshoot is the peak beyond the final value in % of
    the step; the steady-state error is ``final`` minus the mean of the last 5 % of the
    samples. Times are measured from ``step_time``. A response that never reaches 90 % has
    rise time NaN ("not reached"); one that never settles has settling time NaN.
    """
    amp = final - initial
    # nothing to rise to, or the run ends before the step: every step figure is "not defined"
    # (NOT_DEFINED)
    if amp == 0 or not np.any(t >= step_time):
        return {
            "rise_time_s": math.nan,
            "overshoot_pct": math.nan,
            "settling_time_s": math.nan,
            "steady_state_error": math.nan,
        }
    after = t >= step_time
    ta, ya = t[after] - step_time, (y[after] - initial) / amp  # normalised: 0 -> 1
    reached = np.nonzero(ya >= 0.9)[0]
    if not reached.size:
        rise = math.nan
    elif reached[0] == 0:
        rise = float(ta[0])
    else:
        j = int(reached[0])
        rise = float(ta[j - 1] + (0.9 - ya[j - 1]) * (ta[j] - ta[j - 1]) / (ya[j] - ya[j - 1]))
    overshoot = max(0.0, float(np.max(ya)) - 1.0) * 100.0
    outside = np.nonzero(np.abs(ya - 1.0) > band)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == ya.size - 1:
        settle = math.nan
    else:
        settle = float(ta[outside[-1] + 1])
    tail = max(1, ya.size // 20)
    sse = float(final - (initial + amp * np.mean(ya[-tail:])))
    return {
        "rise_time_s": rise,
        "overshoot_pct": overshoot,
        "settling_time_s": settle,
        "steady_state_error": sse,
    }


def sine_metrics(
    t: np.ndarray, y: np.ndarray, ref: np.ndarray, omega: float, skip_periods: float = 1.0
) -> dict[str, float]:
    """Amplitude ratio and phase lag of ``y`` against the sine ``ref`` at ``omega`` [rad/s].

    Both signals are least-squares fitted with ``a sin(w t) + b cos(w t) + c`` over the
    whole periods after the first ``skip_periods`` (transient). The lag is returned in
    seconds and degrees (positive: ``y`` lags ``ref``).
    """
    period = 2 * math.pi / omega
    t0 = skip_periods * period
    n_per = math.floor((t[-1] - t0) / period)
    if n_per < 1:
        return {"amplitude_ratio": math.nan, "phase_lag_s": math.nan, "phase_lag_deg": math.nan}
    sel = (t >= t0) & (t < t0 + n_per * period)
    basis = np.stack([np.sin(omega * t[sel]), np.cos(omega * t[sel]), np.ones(sel.sum())], axis=1)
    (ay, by, _), *_ = np.linalg.lstsq(basis, y[sel], rcond=None)
    (ar, br, _), *_ = np.linalg.lstsq(basis, ref[sel], rcond=None)
    if math.hypot(ar, br) == 0.0:  # a sine of zero amplitude has no ratio or phase
        return {"amplitude_ratio": math.nan, "phase_lag_s": math.nan, "phase_lag_deg": math.nan}
    ph_y, ph_r = math.atan2(by, ay), math.atan2(br, ar)
    lag = wrap_angle(ph_r - ph_y)
    ratio = math.hypot(ay, by) / max(math.hypot(ar, br), 1e-300)
    return {
        "amplitude_ratio": ratio,
        "phase_lag_s": lag / omega,
        "phase_lag_deg": math.degrees(lag),
    }


def error_metrics(err: np.ndarray) -> dict[str, float]:
    """RMS and peak of an error signal (same unit as ``err``)."""
    return {"rms": float(np.sqrt(np.mean(err**2))), "peak": float(np.max(np.abs(err)))}


def saturation_time(result: Any, t_end: float) -> float:
    """Time [s] the mixer saturated before ``t_end``, from the logged per-interval fractions."""
    t = np.asarray(result.t)
    period = (
        float(t[1] - t[0]) if t.size > 1 else float(result.meta.get("config", {}).get("dt", 0.0))
    )
    return float(np.sum(np.asarray(result.saturation)[t < t_end - 1e-12]) * period)


def scenario_metrics(result: Any, scenario: Any, criteria: Any = None) -> dict[str, Any]:
    """Per-axis metrics of a single run of ``scenario`` (see :mod:`quadctl.sim.scenarios`).

    The run is first judged (:func:`quadctl.sim.assess.assess`); every metric is then
    computed on the run's own samples up to its event (a crash, a loss of control),
    whose time is reported apart as ``t_event_s``. Angles are unwrapped along time
    (``SimResult.euler``), so a yaw spin reads as a growing error, not a bounded one.
    """
    from quadctl.sim.assess import DEFAULT_CRITERIA, assess, tilt_angle

    crit = criteria or getattr(scenario, "criteria", None) or DEFAULT_CRITERIA
    judged = assess(result, scenario.attitude_only, crit)
    t_all = np.asarray(result.t)
    t_end = judged.t_event if math.isfinite(judged.t_event) else float(t_all[-1]) + 1e-9
    n = max(2, int(np.searchsorted(t_all, t_end - 1e-12, side="left")))  # samples before the event
    # keep exactly those n samples: until() drops what lies within half a log period of its end
    r = result.until(float(t_all[n - 1] + (t_all[1] - t_all[0]))) if n < t_all.size else result
    t = r.t
    out: dict[str, Any] = {
        "status": judged.status.name.lower(),
        "status_reason": judged.reason,
        "t_event_s": judged.t_event if math.isfinite(judged.t_event) else None,
        "duration_s": float(t_all[-1] + (t_all[1] - t_all[0] if t_all.size > 1 else 0.0)),
        "metrics_until_s": float(t[-1]),
        "saturation_time_s": saturation_time(result, t_end),
    }
    axes: dict[str, dict[str, float]] = {}
    if scenario.attitude_only:
        err = r.ref_euler - r.euler  # both continuous in time: no wrap
        for i, name in enumerate(AXES_ATT):
            m = {f"{k}_deg": math.degrees(v) for k, v in error_metrics(err[:, i]).items()}
            if i in scenario.axes and scenario.kind == "step":
                amp = float(result.ref_euler[-1, i])
                s = step_metrics(t, r.euler[:, i], scenario.step_time, 0.0, amp)
                m.update({k: v for k, v in s.items() if k != "steady_state_error"})
                m["steady_state_error_deg"] = math.degrees(s["steady_state_error"])
            if i in scenario.axes and scenario.kind == "sine":
                m.update(
                    sine_metrics(t, r.euler[:, i], r.ref_euler[:, i], scenario.params["omega"])
                )
            axes[name] = m
    else:
        err = r.pos_E - r.ref_pos_E
        for i, name in enumerate(AXES_POS):
            m = {f"{k}_m": v for k, v in error_metrics(err[:, i]).items()}
            tail = max(1, t.size // 10)
            m["final_error_m"] = float(np.mean(np.abs(err[-tail:, i])))
            axes[name] = m
        att_err = r.euler_des - r.euler
        for i, name in enumerate(AXES_ATT):
            axes[name] = {
                f"{k}_deg": math.degrees(v) for k, v in error_metrics(att_err[:, i]).items()
            }
        out["position_rms_m"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
        if "recovered" in scenario.type.run_metrics:  # a recovery from far off hover
            tilt = np.degrees(tilt_angle(r.quat_wxyz))
            ok = judged.status == Status.OK
            level = np.nonzero(tilt > 10.0)[0]
            # recovered: the run ends OK with the attitude back within 5 deg of level; the
            # position error left by a slow outer loop is reported on its own
            out["recovered"] = bool(ok and tilt[-1] < 5.0)
            out["final_position_error_m"] = float(np.linalg.norm(err[-1]))
            out["time_to_level_s"] = (
                float(t[level[-1] + 1])
                if ok and level.size and level[-1] + 1 < t.size
                else (0.0 if ok and not level.size else None)
            )
            out["altitude_lost_m"] = float(np.max(r.pos_E[:, 2] - r.pos_E[0, 2]))
    out["axes"] = axes
    return out


def format_metrics(metrics: dict[str, Any]) -> str:
    """Return a plain-text table of :func:`scenario_metrics` (one row per axis).

    The run's own metrics follow on one line.
    """
    from quadctl.core.text import text_table

    axes = metrics["axes"]
    cols: list[str] = []
    for m in axes.values():
        for k in m:
            if k not in cols:
                cols.append(k)

    def cell(v: Any) -> str:
        if v is None:
            return ""
        return "n/a" if isinstance(v, float) and math.isnan(v) else f"{v:.4g}"

    rows = [[name] + [cell(m.get(c)) for c in cols] for name, m in axes.items()]
    extra = {k: v for k, v in metrics.items() if k != "axes"}
    summary = "  ".join(
        f"{k}={v if not isinstance(v, float) else format(v, '.4g')}" for k, v in extra.items()
    )
    return text_table(["axis", *cols], rows) + "\n" + summary


def json_safe(obj: Any, where: str = "", undefined: dict[str, str] | None = None) -> Any:
    """``obj`` with every NaN or infinite number replaced by ``None`` (valid JSON).

    The top-level dict gains ``not_defined``: ``{"axes.pitch.rise_time_s": reason}``, the
    reason from :data:`NOT_DEFINED`.
    """
    top = undefined is None
    undefined = {} if top else undefined
    if isinstance(obj, dict):
        clean = {
            k: json_safe(v, f"{where}.{k}" if where else str(k), undefined) for k, v in obj.items()
        }
        if top and undefined:
            clean["not_defined"] = {**clean.get("not_defined", {}), **undefined}
        return clean
    if isinstance(obj, (list, tuple)):
        return [json_safe(v, f"{where}[{i}]", undefined) for i, v in enumerate(obj)]
    if isinstance(obj, (float, np.floating)) and not math.isfinite(float(obj)):
        name = where.rsplit(".", 1)[-1]
        undefined[where] = NOT_DEFINED.get(name, "not defined for this run")
        return None
    return obj
