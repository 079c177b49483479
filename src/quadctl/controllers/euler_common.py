"""Pieces shared by the Euler-angle laws: angle errors, gyroscopic terms, the position law.

Position law (thesis 3.2.2, docs/design.md, section 4), NED, thrust along -z_B:

    x_dd = -(T/m)(c_psi s_theta c_phi + s_psi s_phi),
    y_dd = -(T/m)(s_psi s_theta c_phi - c_psi s_phi),
    z_dd = g - (T/m) c_phi c_theta                                                         (3.31)

Per axis with e = p_d - p and e_v = v - v_d - a e (plain-backstepping sign convention),
V = (e^2 + e_v^2)/2 gives dV/dt = -a e^2 - a' e_v^2 for the desired acceleration

    acc* = acc_d + (1 - a^2) e - (a + a') e_v.

Then T = m (g - acc*_z) / (c_phi c_theta)                                                  (3.36)
and u_x = -m acc*_x / T, u_y = -m acc*_y / T                                               (3.40)
solved without the yaw singularity of (3.41) (docs/design.md):
sin phi_d = u_x s_psi - u_y c_psi,  sin theta_d = (u_x c_psi + u_y s_psi) / cos phi_d.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from quadctl.actuators.mixer import moment_authority
from quadctl.controllers.integrators import ATTITUDE_BAND, integral_limit, integrate_conditional
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import quat_wxyz_to_euler_zyx, quat_wxyz_to_R, wrap_angle
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import ControlOutput
from quadctl.core.status import Status
from quadctl.vehicle.params import VehicleParams

EULER_SINGULAR_LIMIT = math.radians(89.0)
"""|theta| [rad] beyond which every Euler-angle law stops with status SINGULAR."""

MIN_TILT_COSINE = math.cos(math.radians(80.0))
"""Floor of c_phi c_theta in the thrust law (3.36): keeps T finite when tilted far."""


def angle_error(desired: Array, actual: Array) -> Array:
    """``desired - actual`` [rad], with the yaw component wrapped to [-pi, pi)."""
    e = jnp.asarray(desired) - jnp.asarray(actual)
    return e.at[2].set(wrap_angle(e[2]))


def gyroscopic_terms(omega_B: Array, inertia: Array) -> Array:
    """``((Iyy - Izz) q r, (Izz - Ixx) p r, (Ixx - Iyy) p q)`` [N m] of (3.18)/(3.20)."""
    p, q, r = omega_B[0], omega_B[1], omega_B[2]
    ixx, iyy, izz = inertia[0], inertia[1], inertia[2]
    return jnp.stack([(iyy - izz) * q * r, (izz - ixx) * p * r, (ixx - iyy) * p * q])


def position_acceleration_backstepping(
    pos_E: Array, vel_E: Array, ref: Any, a_first: Array, a_second: Array
) -> Array:
    """Desired acceleration acc* [m/s^2], NED (3,), per axis (a_first, a_second) = (a7, a8) etc."""
    e = ref.pos_E - pos_E
    e_v = vel_E - ref.vel_E - a_first * e
    return ref.acc_E + (1.0 - a_first**2) * e - (a_first + a_second) * e_v


def thrust_and_tilt(
    acc_star: Array, euler: Array, mass: Array, tilt_max: Array
) -> tuple[Array, Array]:
    """Thrust T [N] (3.36) and roll/pitch set-points [rad] (3.38) for a desired acceleration.

    The roll and pitch set-points are clipped to ``tilt_max``; T is floored at zero.
    """
    phi, theta, psi = euler[0], euler[1], euler[2]
    tilt_cos = jnp.maximum(jnp.cos(phi) * jnp.cos(theta), MIN_TILT_COSINE)
    thrust = jnp.maximum(mass * (GRAVITY - acc_star[2]) / tilt_cos, 0.0)  # (3.36)
    t_safe = jnp.maximum(thrust, 0.05 * mass * GRAVITY)
    u_x = -mass * acc_star[0] / t_safe  # (3.40)
    u_y = -mass * acc_star[1] / t_safe
    s_max = jnp.sin(tilt_max)
    s_phi = jnp.clip(u_x * jnp.sin(psi) - u_y * jnp.cos(psi), -s_max, s_max)
    phi_d = jnp.arcsin(s_phi)
    s_theta = jnp.clip((u_x * jnp.cos(psi) + u_y * jnp.sin(psi)) / jnp.cos(phi_d), -s_max, s_max)
    theta_d = jnp.arcsin(s_theta)
    return thrust, jnp.stack([phi_d, theta_d])


# ----- integral action (integral backstepping, coupled integral backstepping, PID) ----------


@pytree_dataclass
class IntegratorState:
    """Integrators of the laws with integral action (their explicit memory).

    ``init(gains, vehicle)`` returns zeros; resetting the controller means replacing the
    state with a fresh ``init(...)`` (or :func:`zero_integrators`).
    """

    xi_att: Array
    """Attitude integrals of (phi_d - phi, theta_d - theta, psi_d - psi) [rad s], (3,)."""
    xi_pos: Array
    """Position integrals of (x_d - x, y_d - y, z_d - z) in NED [m s], (3,)."""


def zero_integrators() -> IntegratorState:
    """Return an ``IntegratorState`` with every integrator at zero (the reset state)."""
    return IntegratorState(xi_att=jnp.zeros(3), xi_pos=jnp.zeros(3))


def init_integrators(gains: Any, vehicle: VehicleParams) -> IntegratorState:
    """Return zero integrators: the ``init`` (initial and reset state) of the laws with xi."""
    del gains, vehicle
    return zero_integrators()


def integral_backstepping_acceleration(
    e: Array, e2: Array, xi: Array, acc_d: Array, a_first: Array, a_second: Array, lam: Array
) -> Array:
    """Desired second derivative of integral backstepping, corrected (3.53), per axis.

    ``acc* = acc_d + (1 + lam - a^2) e + (a + a') e2 - lam a xi`` with ``e = q_d - q``,
    ``xi = int e``, ``e2 = dq_d + lam xi + a e - dq``. On ``d^2 q / dt^2 = acc*``,
    ``V = (e^2 + e2^2 + lam xi^2)/2`` has ``dV/dt = -a e^2 - a' e2^2``.
    """
    return acc_d + (1.0 + lam - a_first**2) * e + (a_first + a_second) * e2 - lam * a_first * xi


def position_acceleration_integral(
    pos_E: Array, vel_E: Array, ref: Any, xi_pos: Array, a_first: Array, a_second: Array, lam: Array
) -> Array:
    """Desired acceleration acc* [m/s^2], NED (3,), of integral backstepping on each axis.

    Per axis, ``e = p_d - p``, ``xi = int e dt``, ``e_v = v_d + lam xi + a e - v`` (the
    integral-backstepping sign convention, opposite to plain backstepping's ``e_v``), and
    ``acc* = acc_d + (1 + lam - a^2) e + (a + a') e_v - lam a xi``. On the double
    integrator ``d^2 p/dt^2 = acc*``, ``V = (e^2 + e_v^2 + lam xi^2)/2`` gives
    ``dV/dt = -a e^2 - a' e_v^2``. With ``lam = 0`` it equals
    :func:`position_acceleration_backstepping` exactly.
    """
    e = ref.pos_E - pos_E
    e_v = ref.vel_E + lam * xi_pos + a_first * e - vel_E
    return integral_backstepping_acceleration(e, e_v, xi_pos, ref.acc_E, a_first, a_second, lam)


def reference_tilt(acc: Array, psi: Array) -> Array:
    """Roll and pitch [rad] that point the thrust for the acceleration ``acc`` [m/s^2] (NED).

    (3.36)-(3.40) at the set-point itself: ``f = g e3 - acc = (T/m) R e3``; with ``f'`` the
    specific thrust turned by ``-psi``, ``sin phi = -f'_y / |f|`` and ``sin theta = f'_x /
    (|f| cos phi)``, which is :func:`thrust_and_tilt` when the measured attitude equals it.
    """
    f = jnp.array([0.0, 0.0, GRAVITY]) - acc
    c, s = jnp.cos(psi), jnp.sin(psi)
    fx, fy = c * f[0] + s * f[1], -s * f[0] + c * f[1]
    norm = jnp.linalg.norm(f)
    phi = jnp.arcsin(-fy / norm)
    return jnp.stack([phi, jnp.arcsin(fx / (norm * jnp.cos(phi)))])


def tilt_feedforward(ref: Any, tilt_d: Array, tilt_max: Array) -> tuple[Array, Array]:
    """Rate [rad/s] and acceleration [rad/s^2] of the tilt the reference asks for, (2,) each.

    The time derivatives of :func:`reference_tilt` along the reference (acceleration, jerk
    and snap; heading, yaw rate and yaw acceleration), by forward-mode differentiation:
    the roll/pitch set-point's ``eta_dot_d``, ``eta_ddot_d`` of (3.24)-(3.30) in position
    mode. They vanish unless the run's feed-forward mode is ``rate+acc`` (no jerk or snap
    reaches the law otherwise, :mod:`quadctl.references.feedforward`), and on an axis whose
    set-point is clipped at ``tilt_max``.
    """

    def rate(a: Array, psi: Array, j: Array, r: Array) -> Array:
        return jax.jvp(reference_tilt, (a, psi), (j, r))[1]

    a, psi, j, r = ref.acc_E, ref.yaw, ref.jerk_E, ref.yaw_rate
    tilt_rate, tilt_acc = jax.jvp(rate, (a, psi, j, r), (j, r, ref.snap_E, ref.yaw_acc))
    live = jnp.abs(tilt_d) < tilt_max
    return jnp.where(live, tilt_rate, 0.0), jnp.where(live, tilt_acc, 0.0)


def inner_setpoint(tilt_d: Array, ref: Any, tilt_max: Array) -> tuple[Array, Array, Array]:
    """(euler_d, rate_d, acc_d) of the inner loop in position mode.

    Roll/pitch from the position law, with the rate and acceleration of the tilt the
    reference asks for (:func:`tilt_feedforward`; the thesis takes them as zero, which the
    feed-forward mode ``rate`` reproduces), yaw from ``ref``.
    """
    tilt_rate, tilt_acc = tilt_feedforward(ref, tilt_d, tilt_max)
    euler_d = jnp.stack([tilt_d[0], tilt_d[1], ref.yaw])
    rate_d = jnp.concatenate([tilt_rate, jnp.atleast_1d(ref.yaw_rate)])
    acc_d = jnp.concatenate([tilt_acc, jnp.atleast_1d(ref.yaw_acc)])
    return euler_d, rate_d, acc_d


def singular_fallback(
    singular: Array, wrench: Array, vehicle: VehicleParams
) -> tuple[Array, Array]:
    """(wrench, status) of an Euler law: the safe wrench (weight, no moment) when singular."""
    safe = jnp.zeros(4).at[0].set(vehicle.mass * GRAVITY)
    status = jnp.where(singular, int(Status.SINGULAR), int(Status.OK)).astype(jnp.int32)
    return jnp.where(singular, safe, wrench), status


def euler_with_singularity(quat_wxyz: Array, limit: Array) -> tuple[Array, Array]:
    """ZYX Euler angles of a measured attitude for an Euler law, and its singularity flag.

    ``singular`` is ``|theta| > limit`` (tested as ``|sin theta| > sin(limit)``, limit in
    (0, 90 deg)). When singular, the angles are those of the level attitude instead: the
    law's output is replaced by the fallback wrench anyway, and evaluating the Euler
    extraction at theta = ±90 deg (where ``arcsin`` and ``arctan2(0, 0)`` have infinite or
    undefined derivatives) would put NaN into gradients through the unselected branch.
    """
    R = quat_wxyz_to_R(quat_wxyz)
    singular = jnp.abs(R[2, 0]) > jnp.sin(limit)  # R[2, 0] = -sin(theta)
    level = jnp.array([1.0, 0.0, 0.0, 0.0])
    quat_safe = jnp.where(singular, level, quat_wxyz)
    return quat_wxyz_to_euler_zyx(quat_safe), singular


def integral_attitude_output(
    euler: Array,
    euler_d: Array,
    singular: Array,
    thrust: Array,
    moments: Array,
    state: IntegratorState,
    xi_pos: Array,
    moment_per_xi: Array,
    xi_max: Array,
    vehicle: VehicleParams,
    dt: float,
) -> ControlOutput:
    """Advance the attitude integrator and return the update's output (Euler laws with xi).

    Anti-windup (:mod:`quadctl.controllers.integrators`): the integral's moment
    ``moment_per_xi * xi`` stays within 1.25x each axis's moment authority, and the
    integrator is held while the moment is beyond it. The wrench is replaced by the safe
    one when ``singular`` (:func:`singular_fallback`).

    Parameters
    ----------
    euler, euler_d
        Measured and set-point ZYX Euler angles [rad], (3,).
    singular
        The singularity flag of :func:`euler_with_singularity`.
    thrust
        Collective thrust [N].
    moments
        The attitude law's moments (L, M, N) [N m], (3,).
    state
        The integrators before the step; ``state.xi_att`` [rad s] is advanced.
    xi_pos
        The position integrator after the step [m s], (3,).
    moment_per_xi
        Moment per unit of the attitude integral [N m / (rad s)], (3,).
    xi_max
        Optional cap on the attitude integral [rad s] (0: none).
    vehicle
        ``VehicleParams``.
    dt
        Control period [s].
    """
    m_auth = moment_authority(vehicle)
    att_limit = integral_limit(xi_max, m_auth, moment_per_xi)
    xi_att = integrate_conditional(
        state.xi_att,
        angle_error(euler_d, euler),
        dt,
        att_limit,
        moments,
        m_auth,
        band=ATTITUDE_BAND,
    )
    wrench = jnp.concatenate([jnp.atleast_1d(jnp.asarray(thrust, float)), moments])
    wrench, status = singular_fallback(singular, wrench, vehicle)
    return ControlOutput(
        state=IntegratorState(xi_att=xi_att, xi_pos=xi_pos),
        wrench=wrench,
        status=status,
        euler_des=euler_d,
    )
