"""The signals every box of the loop exchanges: measurement, reference, control output.

The wrench a controller returns is ``(T, L, M, N)``: total thrust T [N] along -z_B and body
moments (L, M, N) [N m] about x_B, y_B, z_B (:data:`WRENCH_NAMES`). The run status codes are
in :mod:`quadctl.core.status`. Frames and units: :mod:`quadctl.core.conventions`.
"""

from __future__ import annotations

from typing import Any

from jax import Array

from quadctl.core.pytree import pytree_dataclass

WRENCH_NAMES = ("T", "L", "M", "N")
"""Components of a wrench: thrust [N] along -z_B, moments [N m] about x_B, y_B, z_B."""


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


@pytree_dataclass
class ControlOutput:
    """What one controller update returns."""

    state: Any
    """The controller's new internal state (pytree; ``()`` if it has none)."""
    wrench: Array
    """(T, L, M, N): thrust [N] along -z_B and body moments [N m], (4,)."""
    status: Array
    """int32 run-status code (:class:`quadctl.core.status.Status`): OK, or SINGULAR when an Euler
    law approaches theta = ±90 deg (the wrench is then a safe finite fallback)."""
    euler_des: Array
    """The attitude set-point the inner loop tracked (phi_d, theta_d, psi_d) [rad], (3,)."""
