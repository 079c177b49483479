"""Frame and unit conversions of the logs into quadctl's NED/FRD SI conventions.

One function per conversion, each tested (``tests/test_flightlogs.py``):

- a z-up world frame (Vicon: x, y horizontal, z up) to NED: ``(x, y, z) -> (x, -y, -z)``,
  a rotation by pi about x, so x stays "north" and the frame stays right-handed;
- the Crazyflie body frame FLU (x forward, y left, z up) to FRD: the same rotation P;
- an attitude ``R_WB`` (body FLU to z-up world) to ``R_EB = P R_WB P`` (body FRD to NED); for
  the quaternion ``(w, x, y, z)`` this flips the signs of y and z;
- an accelerometer reading in g (specific force, FLU) to m/s^2 in FRD;
- a gyro reading in deg/s to rad/s;
- the Crazyflie's motor numbering to quadctl's rotor order.

Crazyflie 2.x motors (seen from above, front up): M1 front right, M2 rear right, M3 rear
left, M4 front left; M1 and M3 spin counter-clockwise, M2 and M4 clockwise. quadctl's
rotors (``ROTOR_LAYOUT``): 1 front left and 3 rear right clockwise, 2 front right and 4 rear
left counter-clockwise. So quadctl's rotors 1-4 are the Crazyflie's M4, M1, M2, M3 (each
in the same place with the same spin). The logs confirm it: regressed on the four
commands, the measured roll acceleration rises with M3 and M4 (left), the pitch one with
M1 and M4 (front) and the FRD yaw one with M1 and M3.
"""

from __future__ import annotations

import numpy as np

from quadctl.core.conventions import GRAVITY

_FLIP_YZ = np.array([1.0, -1.0, -1.0])
"""P = diag(1, -1, -1): a rotation by pi about x."""


def zup_world_to_ned(v: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) in a z-up world frame to NED: ``P v``."""
    return np.asarray(v, float) * _FLIP_YZ


def flu_to_frd(v: np.ndarray) -> np.ndarray:
    """Body vectors (..., 3) in FLU (x forward, y left, z up) to FRD: ``P v``."""
    return np.asarray(v, float) * _FLIP_YZ


def quat_xyzw_flu_zup_to_wxyz_frd_ned(q_xyzw: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) scalar last, body FLU to z-up world, to scalar first FRD to NED.

    ``R_EB = P R_WB P`` with ``P`` a rotation by pi about x; conjugating by it flips the
    y and z components of the vector part. The result is normalised, with w >= 0.
    """
    q = np.asarray(q_xyzw, float)
    out = np.stack([q[..., 3], q[..., 0], -q[..., 1], -q[..., 2]], axis=-1)
    out = out / np.linalg.norm(out, axis=-1, keepdims=True)
    return np.where(out[..., :1] < 0.0, -out, out)


def accel_g_flu_to_specific_force_frd(a_g: np.ndarray) -> np.ndarray:
    """Accelerometer readings (..., 3) in g, FLU, to specific force [m/s^2] in FRD.

    At rest a z-up accelerometer reads (0, 0, +1) g; in FRD that is (0, 0, -g).
    """
    return flu_to_frd(a_g) * GRAVITY


def deg_to_rad_per_s(w_dps: np.ndarray) -> np.ndarray:
    """Angular rates [deg/s] to [rad/s]."""
    return np.deg2rad(np.asarray(w_dps, float))


def crazyflie_motors_to_quadctl(m1_to_m4: np.ndarray) -> np.ndarray:
    """Motor columns (..., 4) in Crazyflie order M1..M4 to quadctl's rotor order."""
    return np.asarray(m1_to_m4)[..., [3, 0, 1, 2]]
