"""Backstepping attitude and position control (thesis 3.2), corrected as in docs/design.md.

Attitude, per axis (phi shown; theta with a3, a4 and psi with a5, a6), under the
decoupling assumption d(phi, theta, psi)/dt ≈ (p, q, r) (3.19):

    e1 = phi_d - phi,   e2 = p - phi_dot_d - a1 e1                              (3.23)-(3.24)
    L  = Ixx [(1 - a1^2) e1 - (a1 + a2) e2 + phi_ddot_d] - (Iyy - Izz) q r - (dL/dp) p   (3.30)

On model (3.20), V = (e1^2 + e2^2)/2 has dV/dt = -a1 e1^2 - a2 e2^2 (the thesis prints
-Ixx(1 - a1^2) e1 in (3.28)/(3.30), a sign typo). Expanded, the law is the PD (3.44):
Ixx [(1 + a1 a2) e1 + (a1 + a2) de1/dt] plus feed-forward and compensation terms.

Position: :mod:`quadctl.controllers.euler_common`. In position mode the roll/pitch
set-points come from the position law, with the rate and acceleration of the tilt the
reference asks for (:func:`~quadctl.controllers.euler_common.tilt_feedforward`; the thesis
takes them as zero, as the feed-forward mode ``rate`` does); yaw follows ``ref.yaw`` with
its derivatives.

References
----------
.. code-block:: bibtex

    @mastersthesis{flyart_backstepping,
      title  = {Nonlinear attitude and position control for a quadrotor UAV},
      school = {Politecnico di Milano}, note = {Chapter 3.2}}
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from quadctl.controllers.base import Controller
from quadctl.controllers.euler_common import (
    EULER_SINGULAR_LIMIT,
    angle_error,
    euler_with_singularity,
    gyroscopic_terms,
    inner_setpoint,
    position_acceleration_backstepping,
    singular_fallback,
    thrust_and_tilt,
)
from quadctl.controllers.gains import BacksteppingGains
from quadctl.controllers.linearisation import linearise_backstepping, lyapunov_tunable
from quadctl.core.conventions import GRAVITY
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.vehicle.params import VehicleParams


def attitude_moments(
    euler: Array,
    omega_B: Array,
    euler_d: Array,
    rate_d: Array,
    acc_d: Array,
    a_odd: Array,
    a_even: Array,
    vehicle: VehicleParams,
) -> Array:
    """Backstepping moments (L, M, N) [N m] (3.30), per axis gains (a1, a3, a5), (a2, a4, a6)."""
    e1 = angle_error(euler_d, euler)  # (3.21)
    e2 = omega_B - rate_d - a_odd * e1  # (3.24) with eta_dot ≈ omega_B (3.19)
    eta_ddot = (1.0 - a_odd**2) * e1 - (a_odd + a_even) * e2 + acc_d  # corrected (3.29)
    inertia = vehicle.inertia
    return (
        inertia * eta_ddot - gyroscopic_terms(omega_B, inertia) - vehicle.damping * omega_B
    )  # (3.30)


def _gain_vectors(g: BacksteppingGains) -> tuple[Array, Array, Array, Array]:
    a_odd = jnp.stack([g.a1, g.a3, g.a5])
    a_even = jnp.stack([g.a2, g.a4, g.a6])
    p_first = jnp.stack([g.a9, g.a11, g.a7])  # x, y, z
    p_second = jnp.stack([g.a10, g.a12, g.a8])
    return a_odd, a_even, p_first, p_second


def init(gains: BacksteppingGains, vehicle: VehicleParams) -> tuple[()]:
    """Backstepping has no internal state."""
    del gains, vehicle
    return ()


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: tuple[()],
    gains: BacksteppingGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One backstepping update: (T, L, M, N) from the measurement and the reference."""
    del t, dt
    euler, singular = euler_with_singularity(meas.quat_wxyz, EULER_SINGULAR_LIMIT)
    a_odd, a_even, p_first, p_second = _gain_vectors(gains)
    if attitude_only:
        thrust = vehicle.mass * GRAVITY
        euler_d, rate_d, acc_d = ref.euler, ref.euler_rate, ref.euler_acc
    else:
        acc_star = position_acceleration_backstepping(
            meas.pos_E, meas.vel_E, ref, p_first, p_second
        )
        thrust, tilt_d = thrust_and_tilt(acc_star, euler, vehicle.mass, gains.tilt_max)
        euler_d, rate_d, acc_d = inner_setpoint(tilt_d, ref, gains.tilt_max)
    moments = attitude_moments(euler, meas.omega_B, euler_d, rate_d, acc_d, a_odd, a_even, vehicle)
    wrench = jnp.concatenate([jnp.atleast_1d(jnp.asarray(thrust, float)), moments])
    wrench, status = singular_fallback(singular, wrench, vehicle)
    return ControlOutput(state=state, wrench=wrench, status=status, euler_des=euler_d)


CONTROLLER = Controller(
    name="backstepping",
    description="Backstepping attitude + position law (thesis 3.2), eta_dot ≈ omega_B",
    gains_type=BacksteppingGains,
    gains_source="Table 3.2 (attitude), Table 3.3 (position)",
    init=init,
    update=update,
    label="backstepping",
    colour="#1f77b4",
    tables={"attitude": "Table 3.2", "position": "Table 3.3"},
    tunable=lyapunov_tunable(integral=False),
    linearise=linearise_backstepping,
    # tuning weights: the thesis's backstepping shaping (3.3.1, Table 3.1) is the default
    # (quadctl.tuning.weights.DEFAULT_SHAPING), so the record names none
)
