"""Judging a logged run: the statuses a control engineer applies beyond the loop's own.

The jitted loop flags what makes a run impossible to go on with (``diverged``,
``singular``, ``hit_ground``). A run can stay finite and still be lost: a vehicle that
spins in yaw, one that lies on its side at hover altitude, one whose oscillation grows.
:func:`assess` reads the logged run and applies these criteria, in this order of time
(the first one to hold sets the status and the event time; "saturated" only when no
other criterion holds):

``lost_control``
    * **envelope**: the tracking error leaves the envelope around the reference (or,
      starting outside it, never comes in): the
      attitude error angle (the rotation between the reference attitude and the true
      one) exceeds ``attitude_envelope_deg`` (attitude-only runs), or the position
      error ``|pos_E - ref_pos_E|`` exceeds ``position_envelope_m`` (position runs);
    * **altitude**: in position mode, the vertical error ``|z - z_ref|`` exceeds
      ``altitude_envelope_m`` (a vehicle that cannot hold its altitude, sinking towards
      the ground while the horizontal error stays small);
    * **tilt**: in position mode, the tilt (angle between ``z_B`` and the vertical)
      stays beyond ``tilt_limit_deg`` for longer than ``tilt_hold_s``;
    * **yaw rotation**: the vehicle has turned about the vertical by more than
      ``yaw_rotation_deg`` beyond the turn the reference asked for (continuous yaw
      rotation; the turn is the integral of the vertical component of the angular
      velocity in E, so it does not depend on an Euler-angle representation);
    * **saturated** (judged last, when none of the others holds): over the last quarter
      of the run the mixer saturated for more than
      ``saturated_fraction`` of the time while the tracking error's RMS there exceeds
      ``saturated_error_deg`` / ``saturated_error_m`` and does not shrink (its peak over
      the second half of that quarter is at least ``saturated_closing`` of the first
      half's): the vehicle flies at its actuators' limits, off the reference, instead of
      under its control law.
``unstable`` (judged on the tracking error and, in position runs, also on the attitude
error against the inner loop's set-point)
    * **growth**: after the first quarter of the run (the transient), the run is cut into
      ``growth_windows`` windows of equal length; the envelope of the error (the
      logarithm of each window's peak, least-squares fitted against time) grows by more
      than ``growth_ratio`` over them, the peaks rise window after window (rank
      correlation with time at least ``growth_rank``), and the last window's peak is
      above ``growth_floor_deg`` / ``growth_floor_m``: an oscillation or a drift whose
      amplitude keeps growing. A fit over several windows, not one window against
      another, so that the random peaks of a turbulent hover do not read as growth;
      and, since the six peaks of a stationary random error still rise in order about
      once in a hundred flights (more for the slow wander that turbulence with scale
      lengths of tens of metres brings), the rise must also be one growing oscillation
      (a sinusoid growing at the fitted rate, of at least ``growth_cycles`` cycles,
      explains at least ``growth_coherence`` of the error's variance after the
      transient, or of one of its axes' for an error norm), or a steady drift (a
      straight line explains at least ``growth_drift`` of it; tracking error only), or
      end above ``growth_large`` times the floor;
      judged only when each window lasts at least ``growth_min_window_s`` (a shorter run
      is still in its transient). The attitude error of a position run is judged on its
      peak-to-peak swing per window instead of its peak: a slow drift of its level while
      the position holds (an integrator taking up a steady wind) is no instability;
    * **one axis**: each of the roll, pitch and yaw errors is judged alone on its swings
      the same way, with the floor ``growth_floor_axis_deg``, when the run's tracking
      error as a whole does not decay (a slow unstable mode of one axis, masked in the
      attitude error angle by a larger steady error of another axis);
    * **no decay**: with a reference constant over the second half of the run (steps,
      hover, disturbance, upset), the error shows at least two swings (peaks of
      prominence above ``settle_floor_deg`` / ``settle_floor_m``) in the second half, the
      last at least ``decay_ratio`` times the largest, and one sinusoid explains at
      least ``periodic_fraction`` of its variance there: a sustained (limit-cycle)
      oscillation rather than a decaying transient or the random swings of a hover in
      turbulence.

The event time is the first time the criterion holds; metrics are computed up to it
(:func:`quadctl.sim.metrics.scenario_metrics`). A run the loop already stopped keeps its
status. The criteria and their defaults are stated in docs/design.md (run status) and
printed in every campaign report.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import find_peaks
from scipy.stats import spearmanr

from quadctl.core.lie import eulers_to_quats
from quadctl.core.status import Status


@dataclass(frozen=True)
class ControlCriteria:
    """Thresholds of :func:`assess` (defaults stated in docs/design.md, run status)."""

    attitude_envelope_deg: float = 90.0
    """Attitude-only runs: largest attitude error angle [deg] before ``lost_control``."""
    position_envelope_m: float = 5.0
    """Position runs: largest position error [m] before ``lost_control`` (the hover and
    disturbance scenarios use 2 m, the figure-8 its own size (amplitude, 1 m), the upset
    10 m: :mod:`quadctl.sim.scenarios`)."""
    altitude_envelope_m: float = 5.0
    """Position runs: largest vertical error [m] before ``lost_control``; by default the
    position envelope's (a recovery from an upset may lose a few metres), tighter for the
    hover, figure-8 and disturbance at 2 m of altitude (0.5 m), looser for the upset
    (10 m, its altitude)."""
    tilt_limit_deg: float = 90.0
    """Position runs: tilt [deg] beyond which the thrust no longer holds altitude."""
    tilt_hold_s: float = 1.0
    """... for longer than this [s] (an upset start gets this long to turn over)."""
    yaw_rotation_deg: float = 360.0
    """Turn about the vertical beyond the reference's [deg] before ``lost_control``."""
    saturated_fraction: float = 0.5
    """Fraction of the last quarter of the run the mixer saturated, beyond which, ..."""
    saturated_error_deg: float = 5.0
    """... with an RMS attitude error there above this [deg] (attitude-only runs), ..."""
    saturated_error_m: float = 0.2
    """... or an RMS position error above this [m] (position runs), the run is ``lost_control``."""
    saturated_closing: float = 0.8
    """... unless the error is shrinking: its peak over the second half of the last quarter
    below this fraction of the first half's (still closing in on the reference at the
    actuators' limits, e.g. a large yaw step: a transient, not a loss)."""
    growth_ratio: float = 1.5
    """Growth of the fitted error envelope over the windows after the first quarter beyond
    which the run is ``unstable``."""
    growth_windows: int = 6
    """Windows the run after its first quarter is cut into for the growth fit."""
    growth_min_window_s: float = 0.4
    """Shortest window [s]: a run whose windows would be shorter is not judged for growth."""
    growth_floor_axis_deg: float = 0.01
    """Per-axis (roll, pitch, yaw) errors whose last swing is below this [deg] never count
    as growth (far above rounding; a slow unstable mode of one axis shows long before it
    is large)."""
    growth_rank: float = 0.9
    """Least rank correlation (Spearman) of the window peaks with time: the peaks rise
    window after window (0.9 of six windows: at most one adjacent pair out of order)."""
    growth_cycles: float = 3.0
    """A growing oscillation completes at least this many cycles after the transient ..."""
    growth_coherence: float = 0.8
    """... and, its fitted growth divided out and its trend removed, one sinusoid of such a
    frequency explains at least this fraction of its variance there: a growing
    oscillation, not the random wander of an error driven by turbulence or noise (whose
    window peaks rise in order about once in a hundred flights per signal)."""
    growth_drift: float = 0.9
    """... or a drift: a straight line explains at least this fraction of the error's variance
    after the transient (an error that keeps growing steadily, not a random wander) ..."""
    growth_large: float = 10.0
    """... a last peak (swing) above this many times ``growth_floor_deg`` / ``growth_floor_m``
    (an error that large whose peaks keep rising is growing, whatever its shape)."""
    growth_floor_deg: float = 2.0
    """Attitude errors below this [deg] never count as growth."""
    growth_floor_m: float = 0.1
    """Position errors below this [m] never count as growth."""
    settle_floor_deg: float = 3.0
    """Constant reference: swings of the attitude error of more than this [deg] (peak
    prominence), ..."""
    settle_floor_m: float = 0.15
    """... or of the position error of more than this [m], at least two in the run's second
    half, ..."""
    decay_ratio: float = 0.8
    """... the last at least this fraction of the largest, ..."""
    periodic_fraction: float = 0.8
    """... and one sinusoid explaining at least this fraction of the error's variance there
    (a limit cycle, not the random swings of a hover in turbulence), make the run
    ``unstable``."""

    def describe(self) -> list[tuple[str, str]]:
        """(status, criterion) rows in words, for reports and docs."""
        return [
            (
                "lost_control",
                f"attitude error beyond {self.attitude_envelope_deg:g}° (attitude-only runs) "
                f"or position error beyond {self.position_envelope_m:g} m (position runs)",
            ),
            (
                "lost_control",
                f"vertical error beyond {self.altitude_envelope_m:g} m (position runs)",
            ),
            (
                "lost_control",
                f"tilt beyond {self.tilt_limit_deg:g}° for more than {self.tilt_hold_s:g} s "
                f"(position runs)",
            ),
            (
                "lost_control",
                f"turned more than {self.yaw_rotation_deg:g}° about the vertical beyond the "
                f"reference",
            ),
            (
                "lost_control",
                f"none of the others holds, and over the last quarter of the run the mixer "
                f"saturated more than {self.saturated_fraction:.0%} of the time with an RMS "
                f"tracking error above {self.saturated_error_deg:g}° / "
                f"{self.saturated_error_m:g} m that does not shrink (its peak over the "
                f"quarter's second half at least {self.saturated_closing:.0%} of the first "
                f"half's: flying at the actuators' limits, off the reference)",
            ),
            (
                "unstable",
                f"after the first quarter of the run, the envelope of the tracking error (or, in "
                f"position runs, of the attitude error), fitted to the peaks of "
                f"{self.growth_windows} windows of at least {self.growth_min_window_s:g} s, grows "
                f"more than {self.growth_ratio:g} ×, the peaks rising window after window (rank "
                f"correlation ≥ {self.growth_rank:g}), and ends above "
                f"{self.growth_floor_deg:g}° / {self.growth_floor_m:g} m; and the rise is no "
                f"chance ordering of a stationary random error's peaks: one sinusoid growing "
                f"at the fitted rate (≥ {self.growth_cycles:g} cycles) explains ≥ "
                f"{self.growth_coherence:.0%} of the error's variance after the transient (or "
                f"of one of its axes'), or a straight line ≥ {self.growth_drift:.0%} of it "
                f"(tracking error), or it ends above {self.growth_large:g} × the floor "
                f"(growing oscillation or drift)",
            ),
            (
                "unstable",
                f"one axis: the roll, pitch or yaw error, judged alone by its swings as above "
                f"(a growing oscillation, or ending above "
                f"{self.growth_large * self.growth_floor_deg:g}°), "
                f"grows (its last swing above {self.growth_floor_axis_deg:g}°) while the run's "
                f"tracking error as a whole does not decay (a slow unstable mode of one axis "
                f"masked by a steady error of another)",
            ),
            (
                "unstable",
                f"reference constant over the second half: at least two swings of the error of "
                f"more than {self.settle_floor_deg:g}° / {self.settle_floor_m:g} m (peak "
                f"prominence) in the second half, the last at least {self.decay_ratio:g} × the "
                f"largest, one sinusoid explaining at least {self.periodic_fraction:.0%} of its "
                f"variance (sustained oscillation, no decay)",
            ),
        ]


DEFAULT_CRITERIA = ControlCriteria()


@dataclass(frozen=True)
class Assessment:
    """Status of a run after :func:`assess`."""

    status: Status
    t_event: float
    """Time the status was set [s] (inf when OK)."""
    reason: str
    """What happened, in words ("" when OK)."""


def attitude_error_angle(quat_wxyz: np.ndarray, ref_euler: np.ndarray) -> np.ndarray:
    """Return the angle [rad] from the reference attitude (ZYX ``ref_euler``) to the true one.

    ``2 arccos |q_ref . q|``, shape (N,).
    """
    q_ref = eulers_to_quats(ref_euler)
    dot = np.abs(np.sum(q_ref * np.asarray(quat_wxyz), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def tilt_angle(quat_wxyz: np.ndarray) -> np.ndarray:
    """Angle [rad] between ``z_B`` and the vertical, ``arccos R_33``, (N,)."""
    q = np.asarray(quat_wxyz)
    r33 = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.arccos(np.clip(r33, -1.0, 1.0))


def vertical_turn(t: np.ndarray, quat_wxyz: np.ndarray, omega_B: np.ndarray) -> np.ndarray:
    """Turn about the vertical [rad] since t[0]: trapezoidal integral of ``(R_EB omega_B)_z``."""
    w, x, y, z = (np.asarray(quat_wxyz)[..., i] for i in range(4))
    # third row of R_EB (wxyz): (2(xz - wy), 2(yz + wx), 1 - 2(x^2 + y^2))
    r3 = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    rate = np.sum(r3 * np.asarray(omega_B), axis=-1)
    out = np.zeros_like(rate)
    out[1:] = np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))
    return out


def _first(mask: np.ndarray) -> int | None:
    i = np.flatnonzero(mask)
    return int(i[0]) if i.size else None


def _held(mask: np.ndarray, t: np.ndarray, hold: float) -> int | None:
    """First index at which ``mask`` has been true for longer than ``hold`` [s]."""
    start = None
    for i in np.flatnonzero(mask):
        if start is None or not mask[i - 1] or i == 0:
            start = i
        if t[i] - t[start] > hold:
            return int(i)
    return None


def set_point_error_deg(result: Any, attitude_only: bool) -> np.ndarray:
    """Return the attitude error angle [deg], (..., N), also of a whole batch at once.

    Against the reference (attitude-only runs) or the inner loop's set-point (position runs).
    """
    des = result.ref_euler if attitude_only else result.euler_des
    return np.degrees(attitude_error_angle(result.quat_wxyz, des))


def tracking_error(
    result: Any, attitude_only: bool, attitude_error: np.ndarray | None = None
) -> tuple[np.ndarray, str]:
    """Return the run's tracking error and its unit.

    Attitude error angle [deg] (attitude-only runs; ``attitude_error`` if given, from
    :func:`set_point_error_deg`) or position error norm [m] (position runs).
    """
    if attitude_only:
        if attitude_error is None:
            attitude_error = set_point_error_deg(result, True)
        return attitude_error, "deg"
    return np.linalg.norm(np.asarray(result.pos_E) - np.asarray(result.ref_pos_E), axis=-1), "m"


def assess(
    result: Any,
    attitude_only: bool,
    criteria: ControlCriteria = DEFAULT_CRITERIA,
    attitude_error: np.ndarray | None = None,
) -> Assessment:
    """Status of one logged run (a single-run :class:`~quadctl.sim.result.SimResult`).

    Parameters
    ----------
    result
        The run, on its own duration.
    attitude_only
        True for attitude-only runs (attitude envelope), False for position runs
        (position envelope and tilt limit).
    criteria
        Thresholds; see the module docstring.
    attitude_error
        The run's :func:`set_point_error_deg`, if already computed (for a batch at once).
    """
    status = Status(int(result.status))
    if status is not Status.OK:
        t_ev = float(result.t_event)
        known = getattr(result, "meta", {}).get("status_reason")  # judged before
        return Assessment(
            status,
            t_ev,
            known
            if isinstance(known, str) and known
            else f"{status.name.lower()} at t = {t_ev:.3g} s",
        )
    t = np.asarray(result.t)
    if attitude_error is None:
        attitude_error = set_point_error_deg(result, attitude_only)
    err, unit = tracking_error(result, attitude_only, attitude_error)
    limit = criteria.attitude_envelope_deg if attitude_only else criteria.position_envelope_m
    found = _envelope_events(err, unit, limit)
    if not attitude_only:
        found += _position_events(result, t, criteria)
    # the inner set-point's yaw is wrapped to (-pi, pi]; a reference turning past 180 deg is
    # a turn asked for, not a jump
    des = np.unwrap(np.asarray(result.ref_euler if attitude_only else result.euler_des), axis=0)
    found += _yaw_events(result, t, des, criteria)
    found += _oscillation_events(result, attitude_only, t, err, unit, attitude_error, des, criteria)
    if not found:  # last: a run at its limits that none of the above explains
        sat = _saturated(err, unit, np.asarray(result.saturation), criteria)
        found += [sat] if sat is not None else []
    if not found:
        return Assessment(Status.OK, math.inf, "")
    i, st, why = min(found, key=lambda f: f[0])
    return Assessment(st, float(t[i]), f"{why}, at t = {t[i]:.3g} s")


Event = tuple[int, Status, str]
"""(sample index, status, reason) of something a run did wrong."""


def _envelope_events(err: np.ndarray, unit: str, limit: float) -> list[Event]:
    """Find the tracking error ``err`` (T,) leaving the envelope ``limit`` [``unit``]."""
    inside = _first(err <= limit)
    if inside is None:  # started outside and never came in
        return [
            (err.size - 1, Status.LOST_CONTROL, f"tracking error never within the {limit:g} "
             f"{unit} envelope")
        ]  # fmt: skip
    i = _first(err[inside:] > limit)
    if i is None:
        return []
    i += inside
    why = f"tracking error {err[i]:.3g} {unit} beyond the {limit:g} {unit} envelope"
    return [(i, Status.LOST_CONTROL, why)]


def _position_events(result: Any, t: np.ndarray, criteria: ControlCriteria) -> list[Event]:
    """Find a position run leaving its altitude envelope, or tilted past the limit too long."""
    found: list[Event] = []
    dz = np.abs(np.asarray(result.pos_E)[:, 2] - np.asarray(result.ref_pos_E)[:, 2])
    i = _first(dz > criteria.altitude_envelope_m)
    if i is not None:
        why = (
            f"vertical error {dz[i]:.3g} m beyond the {criteria.altitude_envelope_m:g} m "
            "altitude envelope"
        )
        found.append((i, Status.LOST_CONTROL, why))
    tilt = np.degrees(tilt_angle(result.quat_wxyz))
    i = _held(tilt > criteria.tilt_limit_deg, t, criteria.tilt_hold_s)
    if i is not None:
        why = f"tilt beyond {criteria.tilt_limit_deg:g}° for more than {criteria.tilt_hold_s:g} s"
        found.append((i, Status.LOST_CONTROL, why))
    return found


def _yaw_events(
    result: Any, t: np.ndarray, des: np.ndarray, criteria: ControlCriteria
) -> list[Event]:
    """Find a turn about the vertical beyond the reference's (a continuous yaw rotation).

    ``des`` is the unwrapped attitude set-point [rad], (T, 3).
    """
    yaw_ref = des[:, 2]
    excess = np.degrees(
        np.abs(vertical_turn(t, result.quat_wxyz, result.omega_B) - (yaw_ref - yaw_ref[0]))
    )
    i = _first(excess > criteria.yaw_rotation_deg)
    if i is None:
        return []
    why = (
        f"turned {excess[i]:.0f}° about the vertical beyond the reference (continuous yaw rotation)"
    )
    return [(i, Status.LOST_CONTROL, why)]


def _oscillation_events(
    result: Any,
    attitude_only: bool,
    t: np.ndarray,
    err: np.ndarray,
    unit: str,
    attitude_error: np.ndarray,
    des: np.ndarray,
    criteria: ControlCriteria,
) -> list[Event]:
    """Find growing oscillations of the tracking error, then of single axes.

    In a position run the attitude error to the inner set-point is judged too; single axes
    only while the whole error does not decay.
    """
    n = t.size
    axes = axis_errors(result, attitude_only, des)  # the components an oscillation lives in
    parts = axes if attitude_only else np.asarray(result.pos_E) - np.asarray(result.ref_pos_E)
    signals = [(err, unit, "tracking error", ref_constant(result, attitude_only, n), False, parts)]
    if not attitude_only:
        # the inner loop too: an attitude oscillation under a held position, judged on its
        # swings (a slow drift of the attitude error while the position holds, such as an
        # integrator taking up a steady wind, is no instability)
        constant = ref_constant(result, False, n)
        signals.append((attitude_error, "deg", "attitude error", constant, True, axes))
    found: list[Event] = []
    for e, u, what, constant, swing, components in signals:
        found += _growth(e, u, what, constant, t, criteria, swing, components)
    whole = growth_factor(t, err, criteria)
    if whole is not None and whole[0] >= 1.0 / criteria.growth_ratio:
        # one axis growing while the run's error as a whole does not decay (not the
        # coupling of a decaying transient into another axis)
        found += _axis_growth(result, attitude_only, t, criteria, axes)
    return found


def ref_constant(result: Any, attitude_only: bool, n: int) -> bool:
    """Return True when the reference (attitude or position) is constant over the second half."""
    name = "ref_euler" if attitude_only else "ref_pos_E"
    half = np.asarray(getattr(result, name))[n // 2 :]
    return bool(np.all(np.ptp(half, axis=0) < 1e-9)) if half.size else False


def _saturated(
    err: np.ndarray, unit: str, saturation: np.ndarray, c: ControlCriteria
) -> tuple[int, Status, str] | None:
    """``lost_control`` finding of a run at its actuators' limits over its last quarter."""
    n = err.size
    if n < 8 or saturation.shape[0] != n:
        return None
    q4 = slice((3 * n) // 4, n)
    frac = float(np.mean(saturation[q4]))
    rms = float(np.sqrt(np.mean(err[q4] ** 2)))
    limit = c.saturated_error_deg if unit == "deg" else c.saturated_error_m
    if frac <= c.saturated_fraction or rms <= limit:
        return None
    tail = np.abs(err[q4])
    half = tail.size // 2
    if np.max(tail[half:]) < c.saturated_closing * np.max(tail[:half]):
        return None  # still closing in on the reference at the limits: a transient, not a loss
    return (
        (3 * n) // 4,
        Status.LOST_CONTROL,
        f"saturated {frac:.0%} of the last quarter with an RMS tracking error of {rms:.3g} {unit} "
        f"(above {limit:g} {unit}): flying at the actuators' limits, off the reference",
    )


def _window_fit(
    t: np.ndarray, e: np.ndarray, c: ControlCriteria, swing: bool
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(slope of the log window peaks [1/s], window peaks, window centres [s]), or None."""
    n = e.size
    i0 = n // 4
    if n - i0 < 2 * c.growth_windows or (t[-1] - t[i0]) < c.growth_windows * c.growth_min_window_s:
        return None
    edges = np.linspace(i0, n, c.growth_windows + 1).astype(int)
    starts = edges[:-1]  # window k is e[edges[k]:edges[k + 1]], the last one to the end
    e = np.asarray(e, dtype=float)
    peaks = np.maximum.reduceat(e, starts)
    if swing:
        peaks = peaks - np.minimum.reduceat(e, starts)
    centres = np.add.reduceat(np.asarray(t, dtype=float), starts) / np.diff(edges)
    logs = np.log(np.maximum(peaks, 1e-12))
    dc = centres - np.mean(centres)
    slope = float(dc @ (logs - np.mean(logs)) / (dc @ dc))  # least-squares line
    return slope, peaks, centres


def growth_factor(
    t: np.ndarray, e: np.ndarray, c: ControlCriteria, swing: bool = False
) -> tuple[float, np.ndarray] | None:
    """Growth of the error envelope after the first quarter of the run, and the window peaks.

    The samples after the first quarter are cut into ``c.growth_windows`` windows; the
    logarithm of each window's peak (``swing``: its peak-to-peak swing, which a slow
    drift of the signal's level does not raise) is fitted by least squares against the
    window's mean time, and the growth is the fitted line's rise from the first window to
    the last, ``exp(slope (t_last - t_first))``. None when a window would be shorter than
    ``c.growth_min_window_s`` (too short a run to tell growth from its transient).
    """
    fit = _window_fit(t, e, c, swing)
    if fit is None:
        return None
    slope, peaks, centres = fit
    return float(np.exp(slope * (centres[-1] - centres[0]))), peaks


def oscillation_fraction(t: np.ndarray, e: np.ndarray, growth: float, c: ControlCriteria) -> float:
    """Return how much of the error after the transient is one growing oscillation (0 to 1).

    After the first quarter of the run (``T`` seconds), with its linear trend removed,
    the error is fitted by least squares with one sinusoid growing at the fitted rate,
    ``growth ** ((t - t_0) / T) (a sin 2 pi f t + b cos 2 pi f t)`` (plus a constant and a
    trend), at the frequency ``f`` of at least ``c.growth_cycles`` cycles over ``T``
    where the periodogram of the error with its growth divided out peaks; the fraction
    of its variance that fit explains is returned. Near 1 for an exponentially growing
    oscillation (also of an error norm, a rectified sine) above a stationary noise; well
    below for a stationary random error: the slow wander of a flight in turbulence and
    the noise-driven swings of a damped mode have no one frequency that holds over ``T``.
    """
    i0 = e.size // 4
    ts, x = t[i0:] - t[i0], np.asarray(e[i0:], dtype=float)
    span = float(ts[-1])
    if x.size < 8 or span <= 0.0:
        return 0.0
    x = x - np.polyval(np.polyfit(ts, x, 1), ts)
    total = float(np.var(x))
    if total == 0.0:
        return 0.0
    envelope = np.exp(math.log(max(growth, 1e-12)) * ts / span)
    y = x / envelope
    dt = float(ts[1] - ts[0])
    freqs = np.fft.rfftfreq(8 * y.size, dt)
    power = np.abs(np.fft.rfft(y - np.mean(y), 8 * y.size)) ** 2
    allowed = np.flatnonzero(freqs >= c.growth_cycles / span)
    if allowed.size == 0:
        return 0.0
    w = 2.0 * np.pi * freqs[allowed[int(np.argmax(power[allowed]))]]
    basis = np.stack(
        [envelope * np.sin(w * ts), envelope * np.cos(w * ts), np.ones_like(ts), ts], axis=1
    )
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(1.0 - np.var(x - basis @ coef) / total)


def drift_fraction(t: np.ndarray, e: np.ndarray) -> float:
    """Return the fraction of the error's variance after the transient a straight line explains."""
    i0 = e.size // 4
    ts, x = t[i0:] - t[i0], np.asarray(e[i0:], dtype=float)
    total = float(np.var(x))
    if x.size < 8 or total == 0.0:
        return 0.0
    return float(1.0 - np.var(x - np.polyval(np.polyfit(ts, x, 1), ts)) / total)


def coherent(
    t: np.ndarray, e: np.ndarray, components: np.ndarray | None, growth: float, c: ControlCriteria
) -> bool:
    """Tell whether ``e``, or one of its ``components`` (N, k), is one growing oscillation.

    :func:`oscillation_fraction` at least ``c.growth_coherence``. An error norm (the
    position error, the attitude error angle) mixes the axes and their noise; the
    oscillation of an unstable mode lives in one direction, so its components are asked
    too.
    """
    signals = [e] + ([] if components is None else list(np.asarray(components).T))
    return any(oscillation_fraction(t, x, growth, c) >= c.growth_coherence for x in signals)


def grows(
    t: np.ndarray,
    e: np.ndarray,
    grown: tuple[float, np.ndarray] | None,
    floor: float,
    c: ControlCriteria,
    *,
    large: float,
    swing: bool,
    components: np.ndarray | None = None,
) -> bool:
    """Tell whether an error whose window fit is ``grown`` (:func:`growth_factor`) grows.

    Its fitted envelope rises more than ``c.growth_ratio``, its last window peak (swing)
    is above ``floor``, the peaks rise in order (:func:`rises`), and the rise is not the
    chance ordering of a stationary random error's peaks: the last peak is above
    ``large``, or the error (or one of its ``components``) is one growing oscillation
    (:func:`coherent`), or, judged by its peaks (not ``swing``), it drifts steadily
    (:func:`drift_fraction` at least ``c.growth_drift``).
    """
    if grown is None:
        return False
    g, peaks = grown
    if not (g > c.growth_ratio and peaks[-1] > floor and rises(peaks, c)):
        return False
    return (
        peaks[-1] >= large
        or coherent(t, e, components, g, c)
        or (not swing and drift_fraction(t, e) >= c.growth_drift)
    )


def rises(peaks: np.ndarray, c: ControlCriteria) -> bool:
    """Tell whether the window peaks rise with time.

    True for a Spearman rank correlation of at least ``c.growth_rank``: a stationary
    random error, such as a hover in turbulence, has peaks in no order, though its
    fitted envelope can still rise by chance.
    """
    n = peaks.size
    if n < 2 or not np.all(np.isfinite(peaks)):
        return False
    if np.unique(peaks).size < n:  # ties: scipy's average ranks
        rho = spearmanr(np.arange(n), peaks)[0]
    else:  # distinct peaks: 1 - 6 sum d^2 / (n (n^2 - 1)), as spearmanr, without its overhead
        d = np.argsort(np.argsort(peaks)) - np.arange(n)
        rho = 1.0 - 6.0 * float(np.sum(d * d)) / (n * (n * n - 1))
    return bool(np.isfinite(rho) and rho >= c.growth_rank)


def sine_fraction(t: np.ndarray, e: np.ndarray) -> float:
    """Return the fraction of the variance of ``e`` its best single sinusoid explains.

    The sinusoid (plus a constant) is at the frequency of the periodogram's peak
    (zero-padded 8 x), then a
    least-squares fit of ``a sin + b cos + c`` there. Near 1 for a limit cycle (also of
    an error angle, a rectified sine), well below for a random error.
    """
    x = e - np.mean(e)
    if e.size < 4 or float(np.var(x)) == 0.0:
        return 0.0
    dt = float(t[1] - t[0])
    freqs = np.fft.rfftfreq(8 * e.size, dt)
    power = np.abs(np.fft.rfft(x, 8 * e.size)) ** 2
    f = freqs[1 + int(np.argmax(power[1:]))]
    basis = np.stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)], 1)
    coef, *_ = np.linalg.lstsq(basis, e, rcond=None)
    return float(1.0 - np.var(e - basis @ coef) / np.var(e))


def axis_errors(
    result: Any, attitude_only: bool, unwrapped: np.ndarray | None = None
) -> np.ndarray:
    """Roll, pitch and yaw errors [deg], (N, 3).

    Against the reference (attitude-only runs) or the inner loop's set-point (position runs);
    ``unwrapped``: that set-point already unwrapped along time, if at hand.
    """
    if unwrapped is None:
        des = np.asarray(result.ref_euler if attitude_only else result.euler_des)
        unwrapped = np.unwrap(des, axis=0)
    return np.degrees(unwrapped - np.asarray(result.euler))


def _axis_growth(
    result: Any,
    attitude_only: bool,
    t: np.ndarray,
    c: ControlCriteria,
    axes: np.ndarray | None = None,
) -> list:
    """``unstable`` findings of the roll, pitch and yaw errors one by one, by their swings.

    A slowly growing oscillation of one axis (an unstable yaw mode) is masked in the
    attitude error angle by a larger steady error of another axis; each axis's error
    (against the reference in attitude-only runs, the inner loop's set-point in position
    runs) is judged on its own, with the floor ``c.growth_floor_axis_deg``. Asked only of
    runs whose tracking error as a whole does not decay (its envelope falls by less than
    ``1 / c.growth_ratio``): a decaying transient coupling into another axis is no
    instability of that axis. ``axes``: the run's :func:`axis_errors`, if already computed.
    """
    err = axis_errors(result, attitude_only) if axes is None else axes
    out = []
    for k, name in enumerate(("roll", "pitch", "yaw")):
        grown = growth_factor(t, err[:, k], c, swing=True)
        large = c.growth_large * c.growth_floor_deg
        if not grows(t, err[:, k], grown, c.growth_floor_axis_deg, c, large=large, swing=True):
            continue
        g, swings = grown
        n = t.size
        out.append(
            (
                n - (n - n // 4) // c.growth_windows,
                Status.UNSTABLE,
                f"{name} error swings grew {g:.3g} × after the transient (window swings "
                f"{swings[0]:.3g} to {swings[-1]:.3g} deg: a growing {name} oscillation)",
            )
        )
    return out


def _growth(
    e: np.ndarray,
    unit: str,
    what: str,
    constant: bool,
    t: np.ndarray,
    c: ControlCriteria,
    swing: bool = False,
    components: np.ndarray | None = None,
) -> list:
    """Return the ``unstable`` findings of one error signal.

    Growth (of its peaks, or ``swing``: of its peak-to-peak swings) that is a growing
    oscillation of the signal or of one of its ``components`` (N, k) (the axes of an
    error norm, :func:`oscillation_fraction`), or, under a constant reference, no decay.
    """
    n = e.size
    if n < 8:
        return []
    floor = c.growth_floor_deg if unit == "deg" else c.growth_floor_m
    out = []
    grown = growth_factor(t, e, c, swing)
    large = c.growth_large * floor
    if grows(t, e, grown, floor, c, large=large, swing=swing, components=components):
        g, peaks = grown
        # the event: the first sample after the transient beyond growth_ratio x the first
        # window's peak (the start of the last window if the peaks grew by less)
        beyond = np.flatnonzero(e[n // 4 :] > max(c.growth_ratio * peaks[0], floor))
        last = n - (n - n // 4) // c.growth_windows
        i = n // 4 + int(beyond[0]) if beyond.size else last
        out.append(
            (
                i,
                Status.UNSTABLE,
                f"{what} {'swings' if swing else 'envelope'} grew {g:.3g} × after the "
                f"transient (window {'swings' if swing else 'peaks'} "
                f"{peaks[0]:.3g} to {peaks[-1]:.3g} {unit})",
            )
        )
    settle = c.settle_floor_deg if unit == "deg" else c.settle_floor_m
    if constant:
        half = e[n // 2 :]
        peaks, props = find_peaks(half, prominence=settle)
        heights = half[peaks]
        if (
            peaks.size >= 2
            and heights[-1] >= c.decay_ratio * heights.max()
            and sine_fraction(t[n // 2 :], half) >= c.periodic_fraction
        ):
            i = n // 2 + int(peaks[1])
            out.append(
                (
                    i,
                    Status.UNSTABLE,
                    f"{what} keeps swinging under a constant reference ({peaks.size} swings "
                    f"of more than {settle:g} {unit} in the second half, the last "
                    f"{heights[-1]:.3g} {unit}: sustained oscillation)",
                )
            )
    return out


def with_assessment(
    result: Any,
    attitude_only: bool,
    criteria: ControlCriteria = DEFAULT_CRITERIA,
    attitude_error: np.ndarray | None = None,
) -> Any:
    """Return the result (single run or batch) with its status and event time set by :func:`assess`.

    The reasons go to ``meta["status_reason"]`` (a list for a batch). ``attitude_error``:
    the :func:`set_point_error_deg` of the result, if already computed (the compiled single
    run does).
    """
    if not result.batched:
        a = assess(result, attitude_only, criteria, attitude_error)
        return dataclasses.replace(
            result,
            status=np.asarray(int(a.status)),
            t_event=np.asarray(a.t_event),
            meta={**result.meta, "status_reason": a.reason},
        )
    att = (  # one conversion for the whole batch
        set_point_error_deg(result, attitude_only) if attitude_error is None else attitude_error
    )
    found = [assess(result.run(i), attitude_only, criteria, att[i]) for i in range(len(result))]
    return dataclasses.replace(
        result,
        status=np.asarray([int(a.status) for a in found]),
        t_event=np.asarray([a.t_event for a in found]),
        meta={**result.meta, "status_reason": [a.reason for a in found]},
    )
