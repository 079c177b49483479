"""Mixer: (T, L, M, N) -> squared rotor speeds, inverting chi (2.37), with saturation.

Two documented saturation priorities (docs/design.md, section 3); yaw is given up first in
both:

- ``"attitude"`` (default, as flight stacks do): roll and pitch first, then thrust, then
  yaw (described below);
- ``"thrust"``: thrust first, then roll and pitch moments, then yaw. The thrust
  is clipped to what four rotors can give, and, when the (L, M) part does not fit on top of
  it, lowered towards the largest thrust at which it fits, though never below hover
  (:func:`thrust_first_collective`: thrust above the weight is not kept at the moments'
  expense, so an upset cannot pin every rotor at full speed); the (L, M) part is then
  scaled by the largest factor s1 in [0, 1] that keeps every rotor inside
  ``[0, Omega_max^2]``; the yaw part is then scaled by the largest s2 in [0, 1] that still
  fits.
- ``"attitude"`` in detail: roll and pitch first, then thrust, then yaw ("air mode" in
  PX4's terms). The (L, M) part is scaled only if its spread across the rotors exceeds the
  range; the collective thrust is then moved, as little as possible, into the interval
  that fits it; yaw is scaled last. This keeps moment authority when the thrust law asks
  for more (or less) than the rotors can give, e.g. when inverted: with thrust first, an
  inverted vehicle whose thrust law asks for zero thrust has no moment authority left
  (every rotor at zero) and never turns over.

Directions are preserved (no axis is distorted), only magnitudes are given up. A step is
flagged saturated when any of these reductions is active.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from quadctl.core.conventions import GRAVITY
from quadctl.vehicle.params import VehicleParams


def _largest_feasible_scale(base: Array, delta: Array, hi: Array) -> Array:
    """Largest s in [0, 1] with 0 <= base + s delta <= hi for every rotor (base feasible)."""
    safe = jnp.where(delta == 0.0, 1.0, delta)
    # one division: the room to the bound the rotor moves towards, over its rate
    moves = (delta > 0.0) | (delta < 0.0)
    room = jnp.where(moves, jnp.where(delta > 0.0, hi - base, -base) / safe, jnp.inf)
    return jnp.clip(jnp.min(room), 0.0, 1.0)


PRIORITIES = ("attitude", "thrust")
"""Saturation priorities of :func:`mix`."""

DEFAULT_PRIORITY = "attitude"
"""The default saturation priority (roll/pitch, then thrust, then yaw)."""


def moment_authority(vehicle: VehicleParams) -> Array:
    """Largest |L|, |M|, |N| [N m] each axis can get alone at hover thrust, (3,).

    For each axis i, the largest ``s`` with every squared rotor speed of
    ``mixer_inv @ (m g, s e_i)`` inside ``[0, Omega_max^2]`` (the mixer's box, both signs
    alike for the symmetric layouts). Anti-windup clamps are sized from it.
    """
    inv = vehicle.mixer_inv
    hi = vehicle.max_rotor_speed**2
    base = inv[:, 0] * vehicle.mass * GRAVITY
    return jnp.stack([_room(base, inv[:, i], hi) for i in (1, 2, 3)])


def _room(base: Array, delta: Array, hi: Array) -> Array:
    """Largest s >= 0 with 0 <= base + s delta <= hi for every rotor."""
    safe = jnp.where(delta == 0.0, 1.0, delta)
    room = jnp.where(delta > 0.0, (hi - base) / safe, jnp.where(delta < 0.0, -base / safe, jnp.inf))
    return jnp.maximum(jnp.min(room), 0.0)


def thrust_first_collective(thrust: Array, w_lm: Array, vehicle: VehicleParams) -> Array:
    """Thrust [N] the thrust-first mixer keeps when the roll/pitch moments do not fit.

    Thrust first, but not beyond hover at the moments' expense: the thrust is lowered to
    the largest ``T_fit = 4 K_T (Omega_max^2 - max_i w_lm,i)`` at which the whole (L, M)
    part ``w_lm`` [rad^2/s^2] fits under the rotors' maximum, though never below the hover
    thrust ``m g`` (nor below the thrust asked for): ``min(T, max(T_fit, min(m g, T)))``.
    When the moments fit, ``T`` is returned unchanged. Without this bound a law that asks for
    full thrust while its moments saturate (an upset: the Euler laws' ``1/(cos phi cos
    theta)``, the geometric ``||A||``) pins every rotor at its maximum with no moment left,
    and the vehicle never turns over (it climbs hundreds of metres, or drives into the
    ground inverted).
    """
    k4 = 4.0 * vehicle.K_T
    t_fit = k4 * (vehicle.max_rotor_speed**2 - jnp.max(w_lm))
    t_hover = vehicle.mass * GRAVITY
    return jnp.minimum(thrust, jnp.maximum(t_fit, jnp.minimum(t_hover, thrust)))


def mix(
    wrench: Array, vehicle: VehicleParams, priority: str = DEFAULT_PRIORITY
) -> tuple[Array, Array]:
    """Rotor speed commands for a wrench, under saturation.

    Parameters
    ----------
    wrench
        (T, L, M, N): thrust [N] along -z_B, body moments [N m], (4,).
    vehicle
        ``VehicleParams``.
    priority
        ``"attitude"`` (default) or ``"thrust"`` (static; see the module docstring).

    Returns
    -------
    rotor_speed_cmd
        Commanded rotor speeds [rad/s], (4,), in ``[0, Omega_max]``.
    saturated
        True if the wrench could not be delivered exactly.
    """
    inv = vehicle.mixer_inv
    hi = vehicle.max_rotor_speed**2
    t_max = 4.0 * vehicle.K_T * hi
    w_lm = inv[:, 1:3] @ wrench[1:3]
    if priority == "thrust":
        thrust = thrust_first_collective(jnp.clip(wrench[0], 0.0, t_max), w_lm, vehicle)
        w_t = inv[:, 0] * thrust
        s1 = _largest_feasible_scale(w_t, w_lm, hi)
        w1 = w_t + s1 * w_lm
        thrust_cut = thrust != wrench[0]
    elif priority == "attitude":
        lo_lm, hi_lm = jnp.min(w_lm), jnp.max(w_lm)
        spread = hi_lm - lo_lm
        # double where: the untaken branch's derivative at spread = 0 (hover) is infinite,
        # which reverse mode would multiply by a zero cotangent (NaN)
        over = spread > hi
        s1 = jnp.where(over, hi / jnp.where(over, spread, 1.0), 1.0)
        w_lm = s1 * w_lm
        c_want = wrench[0] / (4.0 * vehicle.K_T)  # collective per rotor (inv[:, 0] is uniform)
        # min/max of s1 w_lm are s1 min/max of w_lm (s1 >= 0; rounding is monotonic), bit for bit
        c = jnp.clip(c_want, -(s1 * lo_lm), hi - s1 * hi_lm)
        w1 = c + w_lm
        thrust_cut = c != c_want
    else:
        raise ValueError(f"mixer priority must be one of {PRIORITIES}, got {priority!r}")
    w_n = inv[:, 3] * wrench[3]
    s2 = _largest_feasible_scale(w1, w_n, hi)
    w = jnp.clip(w1 + s2 * w_n, 0.0, hi)
    saturated = thrust_cut | (s1 < 1.0) | (s2 < 1.0)
    return jnp.sqrt(jnp.maximum(w, 1e-12)), saturated  # floor keeps gradients finite
