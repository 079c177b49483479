"""Position references: hover, the 8-shaped trajectory (thesis 4.2.2) and a circle.

The figure-8 is a lemniscate of Gerono in the horizontal plane,

    x_d = A sin(w t),   y_d = (A / 2) sin(2 w t),   z_d = -h,

whose derivatives are analytic to any order (here to snap, needed by the geometric law's
feed-forward). At t = 0 its acceleration is zero, so a vehicle started level at the
reference's position and velocity is exactly trimmed (a "flying start").
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any

import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import Reference


@pytree_dataclass
class Hover:
    """Hold ``pos_E`` [m] (NED; default 2 m altitude) at yaw ``yaw`` [rad]."""

    pos_E: Any = dataclasses.field(default_factory=lambda: np.array([0.0, 0.0, -2.0]))
    """Position to hold [m], NED, (3,)."""
    yaw: Any = np.float64(0.0)
    """Yaw to hold [rad]."""

    def at(self, t: Array) -> Reference:
        """Return the (constant) reference at time ``t`` [s].

        Parameters
        ----------
        t
            Time [s].
        """
        # constant in t: inside a compiled loop XLA computes it (and e.g. cos, sin of the
        # yaw in a law) once, outside the loop
        z3 = jnp.zeros(3)
        y = jnp.asarray(self.yaw)
        return Reference(
            pos_E=jnp.asarray(self.pos_E) + z3,
            vel_E=z3,
            acc_E=z3,
            jerk_E=z3,
            snap_E=z3,
            yaw=y,
            yaw_rate=0.0 * y,
            yaw_acc=0.0 * y,
            euler=jnp.stack([0.0 * y, 0.0 * y, y]),
            euler_rate=z3,
            euler_acc=z3,
        )


class _ConstantYawCurve(abc.ABC):
    """A position curve with analytic derivatives, flown at constant yaw.

    Subclasses (pytree dataclasses with a ``yaw`` field [rad]) give
    ``_position_derivative(t, k)``.
    """

    def derivative(self, t: Array, k: int) -> Array:
        """Return the k-th time derivative of the position reference at ``t`` [m/s^k], NED, (3,).

        Parameters
        ----------
        t
            Time [s].
        k
            Order of the derivative (0 is the position).
        """
        return self._position_derivative(t, k)

    @abc.abstractmethod
    def _position_derivative(self, t: Array, k: int) -> Array:
        """Return the ``k``-th time derivative of the curve's position at ``t`` (NED) [m/s^k]."""

    def at(self, t: Array) -> Reference:
        """Return the reference at time ``t`` [s]: the curve and its derivatives to snap.

        Parameters
        ----------
        t
            Time [s].
        """
        y = jnp.asarray(self.yaw)  # constant in t (computed once outside a compiled loop)
        z3 = jnp.zeros(3)
        return Reference(
            pos_E=self.derivative(t, 0),
            vel_E=self.derivative(t, 1),
            acc_E=self.derivative(t, 2),
            jerk_E=self.derivative(t, 3),
            snap_E=self.derivative(t, 4),
            yaw=y,
            yaw_rate=0.0 * y,
            yaw_acc=0.0 * y,
            euler=jnp.stack([0.0 * y, 0.0 * y, y]),
            euler_rate=z3,
            euler_acc=z3,
        )


def _sin_derivative(phase: Array, k: int) -> Array:
    """``sin(phase + k pi/2)``, the k-th derivative of ``sin`` over ``w^k``, as +-sin or +-cos.

    The same sine and cosine for every ``k`` (XLA computes each once per time).
    """
    value = jnp.sin(phase) if k % 2 == 0 else jnp.cos(phase)
    return -value if k % 4 >= 2 else value


@pytree_dataclass
class Figure8(_ConstantYawCurve):
    """Lemniscate of Gerono: amplitude A [m], frequency w [rad/s], altitude h [m], yaw [rad].

    The period is 2 pi / w; the y excursion is A/2 at twice the frequency.
    """

    amplitude: Any = np.float64(1.0)
    """A [m]: half the x extent."""
    omega: Any = np.float64(1.35)
    """w [rad/s] (thesis: 1.35 for the backstepping family, 0.5 for geometric)."""
    altitude: Any = np.float64(2.0)
    """h [m] above the ground (z_d = -h)."""
    yaw: Any = np.float64(0.0)
    """Constant yaw set-point [rad]."""

    def _position_derivative(self, t: Array, k: int) -> Array:
        """Return the k-th derivative of ``(A sin(w t), (A / 2) sin(2 w t), -h)``."""
        a, w = self.amplitude, self.omega
        x = a * w**k * _sin_derivative(w * t, k)
        y = 0.5 * a * (2.0 * w) ** k * _sin_derivative(2.0 * w * t, k)
        z = -self.altitude if k == 0 else 0.0 * self.altitude
        return jnp.stack([x, y, jnp.broadcast_to(z, jnp.shape(x))])


@pytree_dataclass
class Circle(_ConstantYawCurve):
    """Circle started at its own rim, with a vertical wobble (the DiffTune benchmark's).

        x_d = r (1 - cos(w t)),   y_d = r sin(w t),   z_d = -h + a_z sin(w t)   (NED)

    Cheng et al. (IEEE T-RO 2024) fly ``x_d = (2(1 - cos t), 2 sin t, 0.1 sin t)`` m: radius
    2 m, 1 rad/s, 0.1 m wobble; ``h`` lifts it clear of the ground plane (their model has
    none). Derivatives are analytic to any order.
    """

    radius: Any = np.float64(2.0)
    """r [m]."""
    omega: Any = np.float64(1.0)
    """w [rad/s]."""
    z_amplitude: Any = np.float64(0.1)
    """a_z [m]: amplitude of the vertical wobble (NED z, positive down)."""
    altitude: Any = np.float64(2.0)
    """h [m] above the ground at the centre of the wobble."""
    yaw: Any = np.float64(0.0)
    """Constant yaw set-point [rad]."""

    def _position_derivative(self, t: Array, k: int) -> Array:
        """Return the k-th derivative of ``(r (1 - cos(w t)), r sin(w t), -h + a_z sin(w t))``."""
        r, w, az = self.radius, self.omega, self.z_amplitude
        ph = w * t + k * jnp.pi / 2.0  # d^k/dt^k sin(w t) = w^k sin(w t + k pi/2), cos alike
        x = (r if k == 0 else 0.0) - r * w**k * jnp.cos(ph)
        y = r * w**k * jnp.sin(ph)
        z = (-self.altitude if k == 0 else 0.0) + az * w**k * jnp.sin(ph)
        return jnp.stack([x, y, z])
