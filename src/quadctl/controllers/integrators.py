r"""Integrator limits derived from the vehicle's authority, and conditional integration.

Every law with integral action (pid, integral backstepping and its coupled form, the
geometric PID) and any plugin that declares an integrator sizes and advances it here, so
that one rule holds for all:

**Limit.** The integral term alone may ask for up to ``AUTHORITY_MARGIN`` (1.25) times
what the mixer can add beyond hover on its axis:

    |K_I xi| <= 1.25 * authority     i.e.  xi_limit = 1.25 * authority / K_I

with ``K_I`` what one unit of the integrator adds to the command on that axis, and the
authority:

- moment [N m], per body axis: the largest ``|L|``, ``|M|``, ``|N|`` the mixer gives alone
  at hover thrust (:func:`quadctl.actuators.mixer.moment_authority`; 1.73 N m roll/pitch,
  0.143 N m yaw on ``flyart``);
- force [N], NED (:func:`force_authority`): horizontally the force of the tilt limit with
  the thrust holding the weight, ``m g tan(tilt_max)``, at most what full thrust leaves
  beside the weight, ``sqrt(T_max^2 - (m g)^2)``; vertically ``min(m g, T_max - m g)``
  (down to zero thrust, up to full thrust).

So the integral can cancel any steady disturbance the vehicle could cancel at all, with
25 % to spare for a vehicle off its model (a heavier vehicle, a weaker rotor), and never
asks for more. A gain set may cap it further with its ``*_max`` gain (``xi_max``,
``xi_pos_max``, ``ei_max``, ``eI_max``): a positive value is an upper bound on top of the
derived one, 0 (the default) means the derived limit alone.

**Anti-windup: conditional integration.** On an axis whose command is beyond its authority
(the mixer will not deliver it: a 60 deg step, an upset, a start far from the set-point),
the integrator is held whenever this step would push the command further out; it still
integrates back. And far from the set-point it integrates at most the error at the edge of
a small-signal band, :data:`ATTITUDE_BAND` (0.1 rad) or :data:`POSITION_BAND` (0.5 m):
what it learns is the steady disturbance, not the transient of an upset or a large step.
Neither rule moves the equilibrium (zero error is still the only rest point of an active
integrator), so steady disturbances are still cancelled exactly; with the derived limits
far above the old fixed ones, they are what keeps upsets from winding up (measured in
docs/design.md).

A plugin with an integrator calls :func:`integral_limit` for its limit and
:func:`integrate_conditional` for its step, with the authority of the axis the integral
acts on (:func:`force_authority`, :func:`acceleration_authority`, or
:func:`quadctl.actuators.mixer.moment_authority`).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from quadctl.core.conventions import GRAVITY
from quadctl.vehicle.params import VehicleParams

AUTHORITY_MARGIN = 1.25
"""Integral limit over the axis's authority [-]: the integral alone may ask for 25 % more
than the nominal vehicle can add beyond hover (covers a vehicle 25 % off its model)."""


ATTITUDE_BAND = 0.1
"""Largest attitude error an attitude integrator integrates at [rad] (about 6 deg)."""
POSITION_BAND = 0.5
"""Largest position error a position integrator integrates at [m]."""


def max_thrust(vehicle: VehicleParams) -> Array:
    """Total thrust of four rotors at full speed ``4 K_T Omega_max^2`` [N]."""
    return 4.0 * vehicle.K_T * vehicle.max_rotor_speed**2


def force_authority(vehicle: VehicleParams, tilt_max: Array) -> Array:
    """Largest force [N] the vehicle can add beyond hover per NED axis (x, y, z), (3,).

    Horizontal: ``min(m g tan(tilt_max), sqrt(T_max^2 - (m g)^2))`` (the tilt limit, the
    thrust holding the weight); vertical: ``min(m g, T_max - m g)`` (both signs alike).
    """
    weight = vehicle.mass * GRAVITY
    t_max = max_thrust(vehicle)
    spare = jnp.sqrt(jnp.maximum(t_max**2 - weight**2, 0.0))
    horizontal = jnp.minimum(weight * jnp.tan(tilt_max), spare)
    vertical = jnp.maximum(jnp.minimum(weight, t_max - weight), 0.0)
    return jnp.stack([horizontal, horizontal, vertical])


def acceleration_authority(vehicle: VehicleParams, tilt_max: Array) -> Array:
    """Return :func:`force_authority` per unit mass [m/s^2], (3,).

    ``g tan(tilt_max)`` and ``min(g, T_max/m - g)`` on a vehicle whose full thrust exceeds
    what the tilt limit needs.
    """
    return force_authority(vehicle, tilt_max) / vehicle.mass


def integral_limit(
    cap: Array, authority: Array, gain: Array, margin: float = AUTHORITY_MARGIN
) -> Array:
    """Per-axis integrator limit [unit of xi]: ``margin * authority / gain``, capped by ``cap``.

    Parameters
    ----------
    cap
        The gain set's ``*_max``: a positive upper bound on top, or 0 for none.
    authority
        What the actuators can add beyond hover on each axis (a moment [N m], a force [N]
        or an acceleration [m/s^2]), (3,).
    gain
        What one unit of the integrator adds to the command on that axis (same unit as
        ``authority`` per unit of xi), (3,); an axis with ``gain = 0`` has no integral
        action and gets limit 0 (its integrator stays at zero).
    margin
        Limit over authority (default :data:`AUTHORITY_MARGIN`).
    """
    gain = jnp.abs(gain)
    active = gain > 0.0
    derived = margin * authority / jnp.where(active, gain, 1.0)
    capped = jnp.where(cap > 0.0, jnp.minimum(cap, derived), derived)
    return jnp.where(active, capped, 0.0)


def integrate_conditional(
    xi: Array,
    rate: Array,
    dt: float,
    limit: Array,
    command: Array,
    authority: Array,
    push: float = 1.0,
    band: Array | float = jnp.inf,
) -> Array:
    """One explicit-Euler step ``xi + rate dt``, held where it would deepen a saturation.

    Parameters
    ----------
    xi
        The integrators, (3,).
    rate
        ``d xi/dt`` of this step, (3,).
    dt
        Controller period [s].
    limit
        :func:`integral_limit`, (3,): the result is clamped to ``[-limit, limit]``.
    command
        What the law asks on each axis beyond hover, in the unit of ``authority``, (3,).
    authority
        What the actuators can give on each axis, (3,).
    push
        Sign of ``d command / d xi`` (+1 when the integral adds ``+K_I xi``, -1 for the
        geometric PID's ``-k_i e_i``).
    band
        Largest ``|rate|`` integrated (:data:`ATTITUDE_BAND`, :data:`POSITION_BAND`, in
        the integrand's unit): far from the set-point the integrator moves no faster than
        at the edge of that band.

    Returns
    -------
    Array
        The advanced integrators, (3,). On an axis with ``|command| > authority`` the
        step is skipped when ``push * rate`` has the sign of ``command`` (conditional
        integration); elsewhere it is taken.
    """
    frozen = (jnp.abs(command) > authority) & (push * rate * command > 0.0)
    step = jnp.clip(rate, -band, band) * dt
    return jnp.clip(jnp.where(frozen, xi, xi + step), -limit, limit)


def integrator_moving(
    xi: Array,
    rate: Array,
    limit: Array,
    command: Array,
    authority: Array,
    push: float = 1.0,
) -> Array:
    """Where :func:`integrate_conditional` lets the integrator move this step, (3,) bool.

    Neither held by the conditional rule nor pressed against its limit (``|xi| >= limit``
    with ``rate`` pointing outwards). A law that feeds the integral's derivative forward
    (the geometric PID) zeroes it where this is False.
    """
    frozen = (jnp.abs(command) > authority) & (push * rate * command > 0.0)
    at_limit = (jnp.abs(xi) >= limit) & (rate * xi >= 0.0)
    return ~frozen & ~at_limit
