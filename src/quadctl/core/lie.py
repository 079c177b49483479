"""Rotation helpers named after the math: hat, vee, quaternions (wxyz), Euler ZYX.

All functions act on one rotation; batch with ``jax.vmap``.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array


def hat(v: Array) -> Array:
    """Skew-symmetric matrix of ``v`` (3,), so that ``hat(a) @ b == cross(a, b)``."""
    return jnp.array(
        [
            [0.0, -v[2], v[1]],
            [v[2], 0.0, -v[0]],
            [-v[1], v[0], 0.0],
        ]
    )


def vee(m: Array) -> Array:
    """Inverse of :func:`hat` for a (3, 3) skew-symmetric matrix."""
    return jnp.array([m[2, 1], m[0, 2], m[1, 0]])


def quat_wxyz_to_R(q: Array) -> Array:
    """Rotation matrix ``R_EB`` (3, 3) of a unit quaternion ``q = (w, x, y, z)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_wxyz_rotate(q: Array, v: Array) -> Array:
    """``quat_wxyz_to_R(q) @ v`` without the matrix: ``v + w t + u x t``, ``t = 2 u x v``.

    ``q = (w, u)``; the same expression as the matrix of :func:`quat_wxyz_to_R` for any
    ``q`` (``I (1 - 2|u|^2) + 2 u u^T + 2 w hat(u)``), in fewer operations; equal to it to
    round-off.
    """
    w, u = q[0], q[1:]
    t = 2.0 * jnp.cross(u, v)
    return v + w * t + jnp.cross(u, t)


def quat_wxyz_derivative(q: Array, omega_B: Array) -> Array:
    """Time derivative of ``q`` (wxyz) for body rates ``omega_B`` [rad/s]: ``0.5 q ⊗ (0, ω)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, qq, r = omega_B[0], omega_B[1], omega_B[2]
    return 0.5 * jnp.array(
        [
            -x * p - y * qq - z * r,
            w * p + y * r - z * qq,
            w * qq + z * p - x * r,
            w * r + x * qq - y * p,
        ]
    )


def euler_zyx_to_quat_wxyz(euler: Array) -> Array:
    """Quaternion (wxyz) of ZYX Euler angles ``(phi, theta, psi)`` [rad].

    Parameters
    ----------
    euler
        ``(phi, theta, psi)`` [rad], (3,).

    Returns
    -------
    Array
        The unit quaternion, scalar first, (4,).
    """
    hphi, htheta, hpsi = 0.5 * euler[0], 0.5 * euler[1], 0.5 * euler[2]
    cr, sr = jnp.cos(hphi), jnp.sin(hphi)
    cp, sp = jnp.cos(htheta), jnp.sin(htheta)
    cy, sy = jnp.cos(hpsi), jnp.sin(hpsi)
    return jnp.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_zyx_to_R(euler: Array) -> Array:
    """Return R_EB = R_z(psi) R_y(theta) R_x(phi) of euler = (phi, theta, psi) [rad], (2.5)."""
    phi, theta, psi = euler[0], euler[1], euler[2]
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    return jnp.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )


def R_to_euler_zyx(R: Array) -> Array:
    """ZYX Euler angles ``(phi, theta, psi)`` [rad] of ``R_EB``; theta in [-pi/2, pi/2]."""
    phi = jnp.arctan2(R[2, 1], R[2, 2])
    theta = jnp.arcsin(jnp.clip(-R[2, 0], -1.0, 1.0))
    psi = jnp.arctan2(R[1, 0], R[0, 0])
    return jnp.array([phi, theta, psi])


def quat_wxyz_to_euler_zyx(q: Array) -> Array:
    """ZYX Euler angles ``(phi, theta, psi)`` [rad] of a unit quaternion (wxyz).

    Parameters
    ----------
    q
        Unit quaternion, scalar first, (4,).

    Returns
    -------
    Array
        ``(phi, theta, psi)`` [rad], (3,).
    """
    return R_to_euler_zyx(quat_wxyz_to_R(q))


def euler_rates_matrix(phi: Array, theta: Array) -> Array:
    """``E(phi, theta)`` of eq. (2.13): ``omega_B = E @ d(phi, theta, psi)/dt``."""
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    return jnp.array(
        [
            [1.0, 0.0, -st],
            [0.0, cf, sf * ct],
            [0.0, -sf, cf * ct],
        ]
    )


def euler_rates_matrix_inv(phi: Array, theta: Array) -> Array:
    """Return ``W = E^-1`` of (2.14): ``d(phi, theta, psi)/dt = W @ omega_B``; singular at ±pi/2."""
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, tt = jnp.cos(theta), jnp.tan(theta)
    return jnp.array(
        [
            [1.0, sf * tt, cf * tt],
            [0.0, cf, -sf],
            [0.0, sf / ct, cf / ct],
        ]
    )


def wrap_angle(a: Array) -> Array:
    """Wrap an angle [rad] to ``[-pi, pi)``: the one angle wrap of quadctl.

    Written with operators only, so it keeps the type and precision of ``a`` (a float, a
    numpy array or a JAX array, traced or not).

    Parameters
    ----------
    a
        Angle(s) [rad].

    Returns
    -------
    Array
        The same angle(s) in ``[-pi, pi)``.
    """
    return (a + math.pi) % (2 * math.pi) - math.pi


@jax.jit
def _euler_of_quats(q: Array) -> Array:
    flat = jnp.reshape(q, (-1, 4))
    return jnp.reshape(jax.vmap(quat_wxyz_to_euler_zyx)(flat), q.shape[:-1] + (3,))


def quats_to_euler_zyx(q_wxyz: Any) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) [rad] of quaternions (..., 4), as numpy float64.

    :func:`quat_wxyz_to_euler_zyx` jitted and vmapped over every leading axis (a time
    history ``(N, 4)`` or a batch ``(B, N, 4)``), evaluated in float64.
    """
    with jax.enable_x64(True):
        return np.asarray(_euler_of_quats(jnp.asarray(np.asarray(q_wxyz, dtype=np.float64))))


@jax.jit
def _quats_of_eulers(e: Array) -> Array:
    flat = jnp.reshape(e, (-1, 3))
    return jnp.reshape(jax.vmap(euler_zyx_to_quat_wxyz)(flat), e.shape[:-1] + (4,))


def eulers_to_quats(euler_zyx: Any) -> np.ndarray:
    """Return unit quaternions (wxyz) of ZYX Euler angles (..., 3) [rad], as numpy float64.

    :func:`euler_zyx_to_quat_wxyz`, jitted and vmapped over the leading axes.
    """
    with jax.enable_x64(True):
        return np.asarray(_quats_of_eulers(jnp.asarray(np.asarray(euler_zyx, dtype=np.float64))))


def unwrap_time(angles: Any, axis: int = -2) -> np.ndarray:
    """Angles [rad] made continuous along the time axis (no jumps of 2 pi), numpy.

    Time histories are ``(N, 3)`` or ``(B, N, 3)``: time is the second-last axis.
    """
    a = np.asarray(angles, dtype=np.float64)
    return np.unwrap(a, axis=axis) if a.ndim >= 2 and a.shape[axis] > 1 else a
