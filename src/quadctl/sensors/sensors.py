"""Sensor model: the true state reaches the controller through a transport delay.

The delay line runs at the physics rate and holds the ``d`` states before the current
one, ``d = delay / dt`` (which must be an integer: the delay is exact in samples), as a
ring buffer indexed by the step count. The controller reads the oldest entry, i.e. the
state of exactly ``d`` physics steps ago. Before the
line fills, it holds the initial state (the vehicle was at rest there before t = 0).

Noise (off by default, as in the thesis scenarios) is white Gaussian plus a constant bias
drawn once from an explicit PRNG key, per channel: position [m], velocity [m/s],
attitude [rad] (a small rotation applied to the quaternion), body rates [rad/s].
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import Measurement
from quadctl.dynamics.state import PlantState


@pytree_dataclass
class SensorNoise:
    """Standard deviations of white noise and of the constant bias per channel."""

    pos_std: Any = np.float64(0.0)
    """White noise on position [m]."""
    vel_std: Any = np.float64(0.0)
    """White noise on velocity [m/s]."""
    att_std: Any = np.float64(0.0)
    """White noise on attitude (rotation angle per axis) [rad]."""
    gyro_std: Any = np.float64(0.0)
    """White noise on body rates [rad/s]."""
    gyro_bias_std: Any = np.float64(0.0)
    """Std of the constant gyro bias drawn at t = 0 [rad/s]."""
    att_bias_std: Any = np.float64(0.0)
    """Std of the constant attitude bias drawn at t = 0 [rad]."""


def _as_measurement(x: PlantState) -> Measurement:
    return Measurement(pos_E=x.pos_E, vel_E=x.vel_E, quat_wxyz=x.quat_wxyz, omega_B=x.omega_B)


_ROW = (("pos_E", 0, 3), ("vel_E", 3, 6), ("quat_wxyz", 6, 10), ("omega_B", 10, 13))
"""Where each measured quantity sits in a row of the delay line."""


def _row(x: PlantState) -> Array:
    """Return the measured part of ``x`` as one row (13,): position, velocity, quaternion, rates."""
    return jnp.concatenate([x.pos_E, x.vel_E, x.quat_wxyz, x.omega_B])


def _from_row(row: Array) -> Measurement:
    """Return the :class:`Measurement` of a row of :func:`_row` (static slices)."""
    return Measurement(**{name: row[a:b] for name, a, b in _ROW})


def delay_init(x0: PlantState, delay_steps: int) -> Array:
    """Return a delay line of ``delay_steps`` copies of the initial measurement, (d, 13).

    One array, one row per slot (:func:`_row`): the ring is read and written with one
    indexed access per step instead of one per measured quantity.
    """
    n = max(delay_steps, 1)
    row = _row(x0)
    return jnp.broadcast_to(row, (n,) + row.shape)


def delay_push(line: Array, x: PlantState, delay_steps: int, step: Array) -> Array:
    """Store ``x``, the state of physics step ``step``, in the ring buffer.

    The line is a ring of ``d = delay_steps`` slots: the state of step ``j`` lives in slot
    ``j mod d``, so writing step ``k`` overwrites step ``k - d``, which :func:`delay_output`
    has just read. One indexed write per step instead of shifting the whole line.
    """
    if delay_steps == 0:
        return _row(x)[None]
    slot = jnp.mod(step, delay_steps)
    return jax.lax.dynamic_update_index_in_dim(line, _row(x), slot, 0)


def delay_output(line: Array, x: PlantState, delay_steps: int, step: Array) -> Measurement:
    """Return the measurement at physics step ``step``.

    The state of step ``step - d`` (slot ``step mod d``, the initial state before the line fills),
    or the true state when there is no delay.
    """
    if delay_steps == 0:
        return _as_measurement(x)
    slot = jnp.mod(step, delay_steps)
    return _from_row(jax.lax.dynamic_index_in_dim(line, slot, 0, keepdims=False))


def delay_read(
    line: Array, x: PlantState, buffer_steps: int, delay: Array, step: Array
) -> Measurement:
    """Return the measurement ``delay`` physics steps old (a run-time int in [0, buffer_steps]).

    ``line`` is the ring of :func:`delay_push` with ``D = buffer_steps`` slots at physics
    step ``step``: the state of step ``step - delay`` is in slot ``(step - delay) mod D``
    (the initial state before the line fills); delay 0 is the current state.
    """
    if buffer_steps == 0:
        return _as_measurement(x)
    delay = jnp.clip(delay, 0, buffer_steps)
    slot = jnp.mod(step - delay, buffer_steps)
    old = jax.lax.dynamic_index_in_dim(line, slot, 0, keepdims=False)
    return _from_row(jnp.where(delay == 0, _row(x), old))


def _small_rotation_quat(v: Array) -> Array:
    half = 0.5 * v
    return jnp.concatenate([jnp.ones(1), half]) / jnp.sqrt(1.0 + half @ half)


def _quat_mul(a: Array, b: Array) -> Array:
    w1, v1 = a[0], a[1:]
    w2, v2 = b[0], b[1:]
    return jnp.concatenate([jnp.array([w1 * w2 - v1 @ v2]), w1 * v2 + w2 * v1 + jnp.cross(v1, v2)])


def measure(
    line: Array,
    x: PlantState,
    delay_steps: int,
    noise: SensorNoise | None,
    key: Array | None,
    bias: tuple[Array, Array] | None,
    delayed: Measurement | None = None,
    step: Array | int = 0,
) -> Measurement:
    """Return what the controller sees: delayed state plus (optional) noise and bias.

    ``bias`` is (gyro_bias (3,), att_bias (3,)) drawn once per run; ``key`` is this
    sample's PRNG key; ``step`` is the physics step (the ring buffer's read position).
    ``delayed``, when given, is the already delayed state (:func:`delay_read`). With
    ``noise=None`` the delayed true state is returned.
    """
    m = delay_output(line, x, delay_steps, step) if delayed is None else delayed
    if noise is None:
        return m
    k1, k2, k3, k4 = jax.random.split(key, 4)
    gyro_bias, att_bias = bias
    pos = m.pos_E + noise.pos_std * jax.random.normal(k1, (3,))
    vel = m.vel_E + noise.vel_std * jax.random.normal(k2, (3,))
    dq = _small_rotation_quat(att_bias + noise.att_std * jax.random.normal(k3, (3,)))
    q = _quat_mul(m.quat_wxyz, dq)
    omega = m.omega_B + gyro_bias + noise.gyro_std * jax.random.normal(k4, (3,))
    return Measurement(pos_E=pos, vel_E=vel, quat_wxyz=q, omega_B=omega)
