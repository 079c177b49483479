"""The one controller interface.

A controller is a pure function of (time, measurement, reference, controller state, gains,
vehicle) that returns its new state and the wrench ``(T, L, M, N)``: total thrust T [N]
along -z_B and body moments (L, M, N) [N m] about x_B, y_B, z_B. Its memory (integrators)
is explicit: it goes in and comes out, so the step stays pure and jit/vmap/grad-able::

    out = controller.update(t, meas, ref, state, gains, vehicle, dt=dt, attitude_only=False)
    out.state, out.wrench, out.status, out.euler_des

``attitude_only`` (static) flies the attitude loop alone with thrust equal to the weight and
the attitude set-point ``ref.euler`` (thesis 4.2.1); otherwise the position loop tracks
``ref.pos_E`` and computes T and the roll/pitch set-points, yaw following ``ref.yaw``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import jax.numpy as jnp
from jax import Array

from quadctl._precision import float64
from quadctl._pytree import pytree_dataclass
from quadctl.errors import QuadctlError


class ControllerError(QuadctlError):
    """Unknown controller name or an invalid controller configuration."""


@pytree_dataclass
class Measurement:
    """The state as the controller sees it (after sensor delay and noise)."""

    pos_E: Array
    """Position in NED [m], (3,)."""
    vel_E: Array
    """Velocity in NED [m/s], (3,)."""
    quat_wxyz: Array
    """Attitude quaternion, body to Earth, scalar first, (4,)."""
    omega_B: Array
    """Body angular rates (p, q, r) [rad/s], (3,)."""


@pytree_dataclass
class Reference:
    """What the vehicle should do at one instant (flat outputs plus an attitude set-point)."""

    pos_E: Array
    """Desired position, NED [m], (3,)."""
    vel_E: Array
    """Its first derivative [m/s], (3,)."""
    acc_E: Array
    """Second derivative [m/s^2], (3,)."""
    jerk_E: Array
    """Third derivative [m/s^3], (3,)."""
    snap_E: Array
    """Fourth derivative [m/s^4], (3,)."""
    yaw: Array
    """Desired yaw psi_d [rad] (position mode)."""
    yaw_rate: Array
    """d psi_d / dt [rad/s]."""
    yaw_acc: Array
    """d^2 psi_d / dt^2 [rad/s^2]."""
    euler: Array
    """Attitude set-point (phi, theta, psi) [rad] for attitude-only mode, (3,)."""
    euler_rate: Array
    """Its derivative [rad/s], (3,)."""
    euler_acc: Array
    """Its second derivative [rad/s^2], (3,)."""


@float64
def hover_reference(pos_E: Array | None = None, yaw: float = 0.0) -> Reference:
    """A constant reference: hold ``pos_E`` (default origin at 0 m) with level attitude."""
    z3 = jnp.zeros(3)
    p = z3 if pos_E is None else jnp.asarray(pos_E, dtype=float)
    y = jnp.asarray(yaw, dtype=float)
    return Reference(
        pos_E=p,
        vel_E=z3,
        acc_E=z3,
        jerk_E=z3,
        snap_E=z3,
        yaw=y,
        yaw_rate=jnp.zeros(()),
        yaw_acc=jnp.zeros(()),
        euler=jnp.array([0.0, 0.0, 0.0]).at[2].set(y),
        euler_rate=z3,
        euler_acc=z3,
    )


@pytree_dataclass
class ControlOutput:
    """What one controller update returns."""

    state: Any
    """The controller's new internal state (pytree; ``()`` if it has none)."""
    wrench: Array
    """(T, L, M, N): thrust [N] along -z_B and body moments [N m], (4,)."""
    status: Array
    """int32 run-status code (``quadctl.sim.status.Status``): OK, or SINGULAR when an Euler
    law approaches theta = ±90 deg (the wrench is then a safe finite fallback)."""
    euler_des: Array
    """The attitude set-point the inner loop tracked (phi_d, theta_d, psi_d) [rad], (3,)."""


@dataclass(frozen=True)
class Controller:
    """A registered controller: its name, gains and pure functions."""

    name: str
    """Registry name used by the CLI, e.g. ``"backstepping"``."""
    description: str
    """One line for ``quadctl controllers``."""
    gains_type: type
    """Pytree dataclass of its gains; the defaults are the preset."""
    gains_source: str
    """Where the preset comes from (thesis table)."""
    init: Callable[[Any, Any], Any]
    """``init(gains, vehicle) -> state``: the initial (reset) controller state."""
    update: Callable[..., ControlOutput]
    """``update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only) -> ControlOutput``."""

    def default_gains(self) -> Any:
        """The shipped preset gains."""
        return self.gains_type()
