"""Aerodynamic forces on the vehicle from its velocity relative to the air.

With ``v_rel_B = R_EB^T (v_E - w_E)`` the air-relative velocity in body axes (``w_E`` the
wind, :mod:`quadctl.dynamics.wind`), the force in body axes is, per axis i::

    F_i = - d_lin_i v_i - d_quad_i |v_i| v_i - k_rd_i (sum_j |Omega_j|) v_i

- body (parasitic) drag: linear and quadratic coefficients per axis, ``d_quad = rho C_D A / 2``;
- rotor (induced) drag: blade flapping and induced drag of each rotor, proportional to its
  speed and to the air-relative velocity in the rotor plane (Mahony, Kumar & Corke 2012,
  eq. (39); Faessler, Franchi & Scaramuzza 2018), ``k_rd = (k_x, k_y, k_z)``; for most
  vehicles ``k_z`` (out of plane) is small or zero.

The coefficients are vehicle parameters (``drag_linear``, ``drag_quadratic``,
``rotor_drag`` in the vehicle TOML, documented there). The model acts only in runs given a
``Wind`` (even a zero one): runs without wind keep the drag-free plant of the thesis, so
their results do not change.

References
----------
Mahony, R., Kumar, V., Corke, P. (2012). Multirotor aerial vehicles: modeling, estimation,
and control of quadrotor. IEEE Robotics & Automation Magazine 19(3).
Faessler, M., Franchi, A., Scaramuzza, D. (2018). Differential flatness of quadrotor
dynamics subject to rotor drag for accurate tracking of high-speed trajectories. IEEE RA-L 3(2).
Foerster, J. (2015). System identification of the Crazyflie 2.0 nano quadrocopter (ETH).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from quadctl.vehicle.params import VehicleParams


def aero_force_B(v_rel_B: Array, rotor_speed: Array, vehicle: VehicleParams) -> Array:
    """Body drag plus rotor drag in body axes [N], (3,).

    Parameters
    ----------
    v_rel_B
        Velocity of the vehicle relative to the air, body axes FRD [m/s], (3,).
    rotor_speed
        Rotor speeds Omega [rad/s], (4,).
    vehicle
        ``VehicleParams`` (``drag_linear`` [N s/m], ``drag_quadratic`` [N s^2/m^2],
        ``rotor_drag`` [N s/m per rad/s], each (3,)).
    """
    body = -vehicle.drag_linear * v_rel_B - vehicle.drag_quadratic * jnp.abs(v_rel_B) * v_rel_B
    rotor = -vehicle.rotor_drag * jnp.sum(jnp.abs(rotor_speed)) * v_rel_B
    return body + rotor
