"""Newton-Euler equations of the quadrotor in NED/FRD (thesis 2.3, docs/design.md, section 2).

    m dv_E/dt = R_EB (0, 0, -T) + (0, 0, m g) + F_dist_E           (2.22), (2.35)-(2.38)
    I_n dω_B/dt + ω_B × (I_n ω_B) = M_props + D ω_B + M_dist_B     (2.32), (2.36), (2.39)
    dq/dt = ½ q ⊗ (0, ω_B),  dΩ/dt = (k_m Th − Ω) / τ_m           (4.1)

Velocity is integrated in the Earth frame, which is the same rigid-body motion as the
thesis's body-frame form (2.22) (``m (dV_b/dt + ω_b × V_b) = F``, ``V_b = R^T v_E``).

Ground (thesis 4.1.1): while the vehicle touches the plane z = 0 and the net vertical
force presses it down (or is zero), it rests: no translational acceleration. It lifts
off as soon as the thrust's vertical component exceeds its weight. The position is also
projected onto z <= 0 after each step (``ground_projection``), with the downward velocity
removed (no bounce) and the horizontal velocity removed while pressed (sticking
friction). Rotation is not constrained by the ground (the landing gear is a point).
"""

from __future__ import annotations

from typing import Callable

import jax.numpy as jnp
from jax import Array

from quadctl.actuators.motor import motor_derivative
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import quat_wxyz_derivative, quat_wxyz_rotate
from quadctl.core.precision import float64
from quadctl.core.pytree import pytree_dataclass
from quadctl.dynamics.aero import aero_force_B
from quadctl.dynamics.state import PlantState
from quadctl.vehicle.params import VehicleParams


@pytree_dataclass
class Disturbance:
    """External force and moment, constant from ``t_start`` on (a step); zero before.

    A thrust bias ``dT`` [N] on rotor i (body position r_i) gives
    ``force_B = (0, 0, -dT)`` and ``torque_B = r_i × force_B``; see
    :func:`rotor_bias_disturbance`.
    """

    force_E: Array
    """Force in NED [N], (3,)."""
    torque_B: Array
    """Moment in body axes [N m], (3,)."""
    force_B: Array
    """Force in body axes [N], (3,) (rotates with the vehicle, e.g. a thrust bias)."""
    t_start: Array
    """Time the disturbance switches on [s]."""

    def at(self, t: Array) -> tuple[Array, Array, Array]:
        """(force_E, force_B, torque_B) at time ``t`` [s]."""
        on = (t >= self.t_start).astype(float)
        return on * self.force_E, on * self.force_B, on * self.torque_B


@float64
def no_disturbance() -> Disturbance:
    """Return a disturbance that is identically zero."""
    z3 = jnp.zeros(3)
    return Disturbance(force_E=z3, torque_B=z3, force_B=z3, t_start=jnp.zeros(()))


def rotor_wrench(rotor_speed: Array, vehicle: VehicleParams) -> Array:
    """(T, L, M, N) [N, N m] of the rotors at speeds Omega [rad/s]: ``chi @ Omega^2`` (2.37)."""
    return vehicle.mixer @ (rotor_speed**2)


def plant_derivative(
    t: Array,
    x: PlantState,
    throttle: Array,
    vehicle: VehicleParams,
    disturbance: Disturbance,
    wind_E: Array | None = None,
    rotor_effectiveness: Array | None = None,
) -> PlantState:
    """Time derivative of the plant state (a ``PlantState`` of rates).

    Parameters
    ----------
    t
        Time [s].
    x
        Current state.
    throttle
        Motor throttle commands, (4,), already clipped to ``[0, vehicle.max_throttle]``.
    vehicle
        ``VehicleParams``.
    disturbance
        External force/moment.
    wind_E
        Wind velocity in NED [m/s], (3,), held over the step; ``None`` (the thesis plant)
        leaves out the aerodynamic drag of :mod:`quadctl.dynamics.aero` altogether.
    rotor_effectiveness
        Fraction of its nominal thrust and drag torque each rotor produces, (4,) (a loss of
        effectiveness fault, :mod:`quadctl.actuators.faults`); ``None`` means all 1.
    """

    def external() -> tuple[Array, Array, Array]:
        f_dist_E, f_dist_B, m_dist_B = disturbance.at(t)
        if wind_E is not None:  # R^T v: the rotation of the conjugate quaternion
            conj = x.quat_wxyz * jnp.array([1.0, -1.0, -1.0, -1.0])
            air_B = quat_wxyz_rotate(conj, x.vel_E - wind_E)
            f_dist_B = f_dist_B + aero_force_B(air_B, x.rotor_speed, vehicle)
        return f_dist_E, f_dist_B, m_dist_B

    return loaded_derivative(x, throttle, vehicle, external, rotor_effectiveness)


ExternalLoads = Callable[[], tuple[Array | None, Array | None, Array | None]]
"""``() -> (force_E [N] (3,) NED, force_B [N] (3,) body, torque_B [N m] (3,) body)``, each
None when absent: the sum of the disturbances at the instant being evaluated."""


def loaded_derivative(
    x: PlantState,
    throttle: Array,
    vehicle: VehicleParams,
    external: ExternalLoads | None = None,
    rotor_effectiveness: Array | None = None,
) -> PlantState:
    """Time derivative of the plant state under external loads (:data:`ExternalLoads`).

    ``external`` is called once, after the rotors' wrench (None: no external load); the
    rest as :func:`plant_derivative`.
    """
    q = x.quat_wxyz
    if rotor_effectiveness is None:
        wrench = rotor_wrench(x.rotor_speed, vehicle)
    else:
        wrench = vehicle.mixer @ (rotor_effectiveness * x.rotor_speed**2)
    force_E, force_B, torque_B = (None, None, None) if external is None else external()
    thrust_B = jnp.array([0.0, 0.0, -wrench[0]])  # (2.35)-(2.36): along -z_B
    body_B = thrust_B if force_B is None else thrust_B + force_B
    # R v without building R (4 times per RK4 step): the same to round-off, fewer operations
    force = quat_wxyz_rotate(q, body_B) + jnp.array([0.0, 0.0, vehicle.mass * GRAVITY])
    force_E = force if force_E is None else force + force_E
    # Ground (4.1.1): at z >= 0 with a net downward (or zero) force, the vehicle rests.
    resting = (x.pos_E[2] >= 0.0) & (force_E[2] >= 0.0)
    acc_E = jnp.where(resting, 0.0, force_E / vehicle.mass)
    vel = jnp.where(resting, jnp.minimum(x.vel_E, 0.0) * jnp.array([0.0, 0.0, 1.0]), x.vel_E)

    inertia = vehicle.inertia
    moment_B = wrench[1:] + vehicle.damping * x.omega_B  # (2.36), (2.39)
    if torque_B is not None:
        moment_B = moment_B + torque_B
    omega_dot = (moment_B - jnp.cross(x.omega_B, inertia * x.omega_B)) / inertia  # (2.32)
    return PlantState(
        pos_E=vel,
        vel_E=acc_E,
        quat_wxyz=quat_wxyz_derivative(x.quat_wxyz, x.omega_B),
        omega_B=omega_dot,
        rotor_speed=motor_derivative(x.rotor_speed, throttle, vehicle),
    )


def ground_projection(x: PlantState) -> tuple[PlantState, Array]:
    """Project onto z <= 0 after a step; returns the state and the downward impact speed.

    At or below the ground, z is set to 0 and a downward velocity is removed (an inelastic
    contact, never an energy gain); the horizontal velocity is removed too (sticking).
    The quaternion is renormalised (RK4 drifts off the unit sphere by O(dt^5) per step).
    """
    below = x.pos_E[2] >= 0.0
    impact = jnp.where(below, jnp.maximum(x.vel_E[2], 0.0), 0.0)
    pos = x.pos_E.at[2].set(jnp.minimum(x.pos_E[2], 0.0))
    vel_touch = jnp.array([0.0, 0.0, 1.0]) * jnp.minimum(x.vel_E[2], 0.0)
    vel = jnp.where(below, vel_touch, x.vel_E)
    q = x.quat_wxyz / jnp.linalg.norm(x.quat_wxyz)
    return PlantState(
        pos_E=pos, vel_E=vel, quat_wxyz=q, omega_B=x.omega_B, rotor_speed=x.rotor_speed
    ), impact
