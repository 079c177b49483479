"""Defects of a log's data: held samples, saturated gyro or motors, battery sag.

Thresholds (stated, not tuned to the data):

- gap: an interval over 1.5 times the median (a row missing);
- held: a channel whose whole vector repeats the previous sample's exactly, in more than
  :data:`HELD_REPORT_FRACTION` of the samples (a slower stream resampled onto the log's grid);
- gyro saturated: a component within 1 % of the sensor's range, :data:`GYRO_RANGE_RAD_S`
  (the Crazyflie's BMI088 at its +-2000 deg/s setting);
- motor saturated: a PWM within :data:`PWM_SATURATION_MARGIN` of 65535 while flying;
- battery sag: loaded voltage under :data:`BATTERY_LOW_V` or a drop of more than
  :data:`BATTERY_DROP_V` over the log (a 1S LiPo is 4.2 V full, about 3.7 V nominal).
"""

from __future__ import annotations

import numpy as np

from quadctl.flightlogs.record import Defect, FlightRecord

HELD_REPORT_FRACTION = 0.01
GYRO_RANGE_RAD_S = float(np.deg2rad(2000.0))
PWM_MAX = 65535.0
PWM_SATURATION_MARGIN = 0.005 * PWM_MAX
BATTERY_LOW_V = 3.3
BATTERY_DROP_V = 0.4


def held_mask(x: np.ndarray) -> np.ndarray:
    """(N,) True where sample k repeats sample k-1 exactly (all components)."""
    x = np.asarray(x)
    same = np.all(x[1:] == x[:-1], axis=tuple(range(1, x.ndim)))
    return np.concatenate([[False], same])


def gyro_saturated_mask(record: FlightRecord) -> np.ndarray:
    """(N,) True where a gyro component is within 1 % of the sensor's range."""
    if record.rate_B is None:
        return np.zeros(record.n, bool)
    return np.any(np.abs(record.rate_B) >= 0.99 * GYRO_RANGE_RAD_S, axis=1)


def motor_saturated_mask(record: FlightRecord) -> np.ndarray:
    """(N,) True where a motor command is at full scale (within the margin)."""
    return np.any(record.rotor_pwm >= PWM_MAX - PWM_SATURATION_MARGIN, axis=1)


def motors_off_mask(record: FlightRecord) -> np.ndarray:
    """(N,) True where every motor command is zero (on the ground, disarmed)."""
    return np.all(record.rotor_pwm <= 0.0, axis=1)


def _ranges(mask: np.ndarray, t: np.ndarray, limit: int = 3) -> str:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    spans = [(t[a], t[b - 1]) for a, b in zip(edges[::2], edges[1::2])]
    text = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in spans[:limit])
    return text + (f" and {len(spans) - limit} more" if len(spans) > limit else "")


def find_defects(record: FlightRecord) -> list[Defect]:
    """Return the defects of a record (an empty list for clean data)."""
    out: list[Defect] = []
    t = record.time_s
    channels = {
        "position": record.pos_E,
        "attitude": record.quat_wxyz,
        "gyro": record.rate_B,
        "accelerometer": record.specific_force_B,
        "motors": record.rotor_pwm,
        "battery": None if record.battery_v is None else record.battery_v[:, None],
    }
    flying = ~motors_off_mask(record)
    for name, x in channels.items():
        if x is None:
            continue
        held = held_mask(x) & flying
        frac = float(held.mean())
        if frac > HELD_REPORT_FRACTION:
            out.append(
                Defect(
                    "held",
                    name,
                    frac,
                    f"{name}: {100 * frac:.1f} % of the flying samples "
                    "repeat the previous one (a slower stream resampled)",
                )
            )
    steps = np.diff(t)
    if t.size > 2:
        gaps = np.flatnonzero(steps > 1.5 * np.median(steps))
        if gaps.size:
            out.append(
                Defect(
                    "gap",
                    "time",
                    float(gaps.size / t.size),
                    f"{gaps.size} missing sample(s) (intervals over 1.5 times the median), first "
                    f"at {t[gaps[0]]:.2f} s",
                )
            )
    sat = gyro_saturated_mask(record)
    if sat.any():
        out.append(
            Defect(
                "gyro_saturated",
                "gyro",
                float(sat.mean()),
                f"gyro within 1 % of +-2000 deg/s at {int(sat.sum())} samples ({_ranges(sat, t)})",
            )
        )
    for i in range(4):
        m = (record.rotor_pwm[:, i] >= PWM_MAX - PWM_SATURATION_MARGIN) & flying
        if m.any():
            out.append(
                Defect(
                    "motor_saturated",
                    f"rotor {i + 1}",
                    float(m.mean()),
                    f"rotor {i + 1} at full PWM in {100 * m.mean():.1f} % of the samples "
                    f"({_ranges(m, t)})",
                )
            )
    v = record.battery_v
    if v is not None and flying.any():
        vf = v[flying]
        low, drop = float(vf.min()), float(v[0] - vf.min())
        if low < BATTERY_LOW_V or drop > BATTERY_DROP_V:
            frac = float(np.mean(vf < BATTERY_LOW_V))
            out.append(
                Defect(
                    "battery_sag",
                    "battery",
                    frac,
                    f"battery {v[0]:.2f} V at the start, {low:.2f} V at its lowest in flight "
                    f"(under {BATTERY_LOW_V} V in {100 * frac:.0f} % of the flying samples): "
                    "thrust per PWM falls with it",
                )
            )
    return out
