"""``PlantState``: the simulator's singularity-free state (quaternion attitude)."""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from jax import Array

from quadctl.core.lie import euler_zyx_to_quat_wxyz
from quadctl.core.precision import float64
from quadctl.core.pytree import pytree_dataclass
from quadctl.vehicle.params import VehicleParams


@pytree_dataclass
class PlantState:
    """Rigid body plus rotor speeds. NED/FRD, SI units."""

    pos_E: Array
    """Position of the centre of gravity in NED [m], (3,). ``z <= 0`` (above ground)."""
    vel_E: Array
    """Velocity in NED [m/s], (3,). (The thesis's body velocity V_b is ``R_EB^T vel_E``.)"""
    quat_wxyz: Array
    """Attitude quaternion, body to Earth, scalar first, (4,)."""
    omega_B: Array
    """Body angular rates (p, q, r) [rad/s], (3,)."""
    rotor_speed: Array
    """Rotor speeds Omega_1..4 [rad/s], (4,)."""


@float64
def hover_state(
    vehicle: VehicleParams,
    pos_E: Array | None = None,
    euler: Array | None = None,
    vel_E: Array | None = None,
    omega_B: Array | None = None,
) -> PlantState:
    """Return a state at ``pos_E`` (default origin) with rotors at hover speed.

    Parameters
    ----------
    vehicle
        ``VehicleParams``; sets the hover rotor speed.
    pos_E
        Position [m], NED (3,); default the origin (on the ground).
    euler
        Initial ZYX Euler angles (phi, theta, psi) [rad]; default level.
    vel_E
        Initial velocity [m/s], NED; default zero.
    omega_B
        Initial body rates [rad/s]; default zero.
    """
    z3 = jnp.zeros(3)
    q = (
        jnp.array([1.0, 0.0, 0.0, 0.0])
        if euler is None
        else euler_zyx_to_quat_wxyz(jnp.asarray(euler, float))
    )
    return PlantState(
        pos_E=z3 if pos_E is None else jnp.asarray(pos_E, float),
        vel_E=z3 if vel_E is None else jnp.asarray(vel_E, float),
        quat_wxyz=q,
        omega_B=z3 if omega_B is None else jnp.asarray(omega_B, float),
        rotor_speed=jnp.full(4, 1.0) * vehicle.hover_rotor_speed,
    )


@float64
def flying_start(vehicle: VehicleParams, reference: Any) -> PlantState:
    """Return the initial state of a flying start.

    Level, rotors at hover, at the reference's position and velocity at t = 0: what a run
    without its own initial state starts from (``simulate``, campaigns, Monte Carlo).

    Parameters
    ----------
    vehicle
        ``VehicleParams``; sets the hover rotor speed.
    reference
        Any reference with ``at(t)`` returning ``pos_E`` [m] and ``vel_E`` [m/s], NED.
    """
    r0 = reference.at(jnp.asarray(0.0))
    return hover_state(vehicle, pos_E=jnp.asarray(r0.pos_E), vel_E=jnp.asarray(r0.vel_E))
