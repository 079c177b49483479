"""The thesis's Euler-angle state form (2.33)-(2.34), kept as a reference for tests.

State ``(V_b, pos_E, omega_B, eta)`` with ``eta = (phi, theta, psi)`` (ZYX):

    dV_b/dt  = -omega_B × V_b + F_ext / m          F_ext = F_g + F_props (+ dist)   (2.22)
    dpos_E/dt = T_BE^T V_b                                                            (2.34)
    domega_B/dt = I_n^-1 (-omega_B × I_n omega_B + M_ext)                             (2.32)
    deta/dt  = E^-1 omega_B                                                           (2.14)

It is singular at theta = ±90 deg; the simulator itself uses a quaternion. No ground.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import euler_rates_matrix_inv, euler_zyx_to_R
from quadctl.vehicle.params import VehicleParams


def euler_state_derivative(x: Array, rotor_speed: Array, vehicle: VehicleParams) -> Array:
    """d/dt of the 12-vector ``(u, v, w, N, E, D, p, q, r, phi, theta, psi)`` (2.34)."""
    v_b, omega, eta = x[0:3], x[6:9], x[9:12]
    R = euler_zyx_to_R(eta)  # R_EB = T_BE^T
    wrench = vehicle.mixer @ rotor_speed**2  # (2.37)
    f_g = R.T @ jnp.array([0.0, 0.0, vehicle.mass * GRAVITY])  # (2.38)
    f_ext = f_g + jnp.array([0.0, 0.0, -wrench[0]])  # (2.43)
    m_ext = wrench[1:] + vehicle.damping * omega  # (2.39), (2.43)
    inertia = vehicle.inertia
    return jnp.concatenate(
        [
            -jnp.cross(omega, v_b) + f_ext / vehicle.mass,
            R @ v_b,
            (-jnp.cross(omega, inertia * omega) + m_ext) / inertia,
            euler_rates_matrix_inv(eta[0], eta[1]) @ omega,
        ]
    )
