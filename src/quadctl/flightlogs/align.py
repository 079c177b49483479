"""Aligning a motion-capture body frame with the IMU's, from the samples at rest.

Motion capture defines the body frame by the markers, which sit a few degrees off the
vehicle's axes. At rest before take-off the accelerometer gives the direction of gravity
in the IMU (body) frame, ``d_B = -f / |f|``, and the motion capture gives it in the marker
frame, ``d_M = R_EM^T e_z``. The smallest rotation ``R_MB`` with ``R_MB d_B = d_M``
(about the axis ``d_B x d_M``) aligns the two up to a yaw, which rest cannot show; then
``R_EB = R_EM R_MB`` for every sample.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quadctl.flightlogs.record import FlightRecord

MIN_REST_SAMPLES = 10
MAX_ALIGNMENT_DEG = 15.0
"""A larger offset is not a marker misplacement: the alignment is refused (None)."""


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def _rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)^T v for unit quaternions (..., 4) and a vector (3,)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    return np.einsum("...ji,j->...i", R, v)


def rest_samples(record: FlightRecord) -> np.ndarray:
    """Return the indices of the first run of samples with every motor off (before take-off)."""
    off = np.all(record.rotor_pwm <= 0.0, axis=1)
    if not off[0]:
        return np.zeros(0, int)
    end = int(np.argmin(off)) if not off.all() else record.n
    return np.arange(end)


def mocap_alignment(record: FlightRecord) -> np.ndarray | None:
    """Quaternion q_MB (scalar first) from the rest samples, or None if it cannot be had."""
    idx = rest_samples(record)
    if record.quat_wxyz is None or record.specific_force_B is None or idx.size < MIN_REST_SAMPLES:
        return None
    d_b = -record.specific_force_B[idx].mean(axis=0)
    d_m = _rotate_inverse(record.quat_wxyz[idx], np.array([0.0, 0.0, 1.0])).mean(axis=0)
    if np.linalg.norm(d_b) < 1.0:  # not a reading at rest (m/s^2)
        return None
    d_b, d_m = d_b / np.linalg.norm(d_b), d_m / np.linalg.norm(d_m)
    axis = np.cross(d_b, d_m)
    s, c = np.linalg.norm(axis), float(np.dot(d_b, d_m))
    angle = float(np.arctan2(s, c))
    if np.degrees(angle) > MAX_ALIGNMENT_DEG:
        return None
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = axis / s
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def align_mocap(record: FlightRecord) -> tuple[FlightRecord, float | None]:
    """Return the record with its attitude in the IMU frame, and the correction angle [deg].

    Unchanged (angle None) when the log has no rest samples or no pose.
    """
    q_mb = mocap_alignment(record)
    if q_mb is None:
        return record, None
    q = _qmul(record.quat_wxyz, q_mb)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    angle = float(np.degrees(2 * np.arccos(np.clip(abs(q_mb[0]), 0.0, 1.0))))
    return dataclasses.replace(record, quat_wxyz=q), angle
