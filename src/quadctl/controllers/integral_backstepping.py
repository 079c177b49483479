r"""Integral backstepping attitude and position control (thesis 3.4), corrected per docs/design.md.

Attitude, per axis (phi shown; theta with a3, a4, lam_theta and psi with a5, a6, lam_psi),
under the decoupling assumption d(phi, theta, psi)/dt ≈ (p, q, r) (3.19), i.e. on
model (3.20) ``Ixx dp/dt = (Iyy - Izz) q r + (dL/dp) p + L``, ``dphi/dt = p``:

    e   = phi_d - phi,    xi = ∫ e dt                                              (3.48)
    e2  = phi_dot_d + lam xi + a1 e - p        (opposite sign to plain backstepping)   (3.50)
    L   = Ixx [(1 + lam - a1^2) e + (a1 + a2) e2 - lam a1 xi + phi_ddot_d]
          - (Iyy - Izz) q r - (dL/dp) p                                             (3.53)-(3.54)

Lyapunov derivation. With ``V = (e^2 + e2^2 + lam xi^2)/2`` and ``dxi/dt = e``:
``de/dt = phi_dot_d - p = e2 - lam xi - a1 e`` and
``de2/dt = phi_ddot_d + lam e + a1 de/dt - dp/dt``. The law makes
``dp/dt = phi_ddot_d + (1 + lam - a1^2) e + (a1 + a2) e2 - lam a1 xi``, so

    dV/dt = e (e2 - lam xi - a1 e) + lam xi e + e2 (lam e + a1 e2 - a1 lam xi - a1^2 e
            - (1 + lam - a1^2) e - (a1 + a2) e2 + lam a1 xi)
          = -a1 e^2 - a2 e2^2.

Expanded (e2 = lam xi + a1 e + de/dt) the law is the PID
``Ixx [lam a2 xi + (1 + lam + a1 a2) e + (a1 + a2) de/dt]`` plus feed-forward and
compensation: K_I = Ixx lam a2, K_P = Ixx (1 + lam + a1 a2), K_D = Ixx (a1 + a2) (the thesis
prints ``1 + lam - a1 a2`` in (3.55)/(3.56), a sign typo).

Position (optional integral action, not in the thesis). Per axis, ``e = p_d - p``,
``xi = ∫ e dt``, ``e_v = v_d + lam xi + a e - v`` and
``acc* = acc_d + (1 + lam - a^2) e + (a + a') e_v - lam a xi``: the same algebra on the
double integrator ``d^2 p/dt^2 = acc*`` gives ``dV/dt = -a e^2 - a' e_v^2`` for
``V = (e^2 + e_v^2 + lam xi^2)/2``. With ``lam_x = lam_y = lam_z = 0`` (the preset) this is
exactly the backstepping position law (3.36)-(3.40) with Table 3.3 gains (axis gains:
x a9, a10, lam_x; y a11, a12, lam_y; z a7, a8, lam_z). Thrust and tilt set-points then
follow :func:`quadctl.controllers.euler_common.thrust_and_tilt`. The integral gain of the
expanded PID is ``lam a'``: with Table 3.3's ``a8 = 0.010`` the z integral is weak unless
``lam_z`` is large; on x, y (``a10 = 7.88``) ``lam = 0.05`` is already effective.

Integrators and anti-windup. The integrators are the controller state
(:class:`~quadctl.controllers.euler_common.IntegratorState`), advanced once per controller
period ``dt`` by explicit Euler with the error of the current update (the law uses the
integral accumulated up to the previous update). Each is limited per axis from the
vehicle's actuator authority (:mod:`quadctl.controllers.integrators`): the integral moment
``K_I xi = I lam a_even xi`` may reach 1.25 times the axis's moment authority at hover
thrust (:func:`quadctl.actuators.mixer.moment_authority`; 1.73 N m roll/pitch, 0.143 N m
yaw on ``flyart``), and the position integral's acceleration ``lam a' xi`` 1.25 times the
loop's acceleration authority (``g tan(tilt_max)`` horizontally, ``min(g, T_max/m - g)``
vertically); ``xi_max`` [rad s] and ``xi_pos_max`` [m s] are optional caps on top (0, the
default: none). An integrator is held while its axis's command (the moment, ``acc*``) is
beyond the authority and the step would push it further (conditional integration), so
the large limits do not wind up on steps and upsets. ``init(gains, vehicle)``
returns zero integrators; a user resets the controller by replacing its state with a fresh
``CONTROLLER.init(gains, vehicle)``. In attitude-only mode the position integrators stay at zero.

Note on the Table 3.5 preset: ``lam_phi = lam_theta = 0.010`` gives roll/pitch integral
actions whose closed-loop pole is at about ``lam a2 / (1 + a1 a2) ≈ 1.4e-3 1/s`` (a time
constant of 12 min), so only yaw (``lam_psi = 20.6``) has effective integral action.

References
----------
.. code-block:: bibtex

    @mastersthesis{flyart_backstepping,
      title  = {Nonlinear attitude and position control for a quadrotor UAV},
      school = {Politecnico di Milano}, note = {Chapter 3.4}}
    @inproceedings{bouabdallah2007full,
      author = {Bouabdallah, S. and Siegwart, R.},
      title = {Full control of a quadrotor}, booktitle = {IEEE/RSJ IROS}, year = {2007}}
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from jax import Array

from quadctl.controllers.base import Controller
from quadctl.controllers.euler_common import (
    EULER_SINGULAR_LIMIT,
    IntegratorState,
    angle_error,
    euler_with_singularity,
    gyroscopic_terms,
    init_integrators as init,
    inner_setpoint,
    integral_attitude_output,
    integral_backstepping_acceleration,
    position_acceleration_integral,
    thrust_and_tilt,
)
from quadctl.controllers.gains import IntegralBacksteppingGains
from quadctl.controllers.integrators import (
    POSITION_BAND,
    acceleration_authority,
    integral_limit,
    integrate_conditional,
)
from quadctl.controllers.linearisation import linearise_integral_backstepping, lyapunov_tunable
from quadctl.core.conventions import GRAVITY
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.vehicle.params import VehicleParams


def attitude_moments(
    euler: Array,
    omega_B: Array,
    euler_d: Array,
    rate_d: Array,
    acc_d: Array,
    xi: Array,
    a_odd: Array,
    a_even: Array,
    lam: Array,
    vehicle: VehicleParams,
) -> Array:
    """Integral-backstepping moments (L, M, N) [N m], corrected (3.53)-(3.54).

    Parameters
    ----------
    euler
        Measured (phi, theta, psi) [rad], (3,).
    omega_B
        Measured body rates (p, q, r) [rad/s], (3,); used as the Euler rates (3.19).
    euler_d, rate_d, acc_d
        Set-point [rad], its rate [rad/s] and acceleration [rad/s^2], (3,) each.
    xi
        Integrals of the attitude error [rad s], (3,).
    a_odd, a_even, lam
        Per-axis gains (a1, a3, a5), (a2, a4, a6) [1/s] and (lam_phi, lam_theta, lam_psi).
    vehicle
        ``VehicleParams`` (inertia, damping derivatives).
    """
    e = angle_error(euler_d, euler)  # (3.48)
    e2 = rate_d + lam * xi + a_odd * e - omega_B  # (3.50), eta_dot ≈ omega_B (3.19)
    eta_ddot = integral_backstepping_acceleration(e, e2, xi, acc_d, a_odd, a_even, lam)  # (3.53)
    inertia = vehicle.inertia
    return (
        inertia * eta_ddot - gyroscopic_terms(omega_B, inertia) - vehicle.damping * omega_B
    )  # (3.54)


def gain_vectors(g: Any) -> tuple[Array, ...]:
    """(a_odd, a_even, lambda, position a_first, a_second, lambda) vectors; x, y, z order."""
    a_odd = jnp.stack([g.a1, g.a3, g.a5])
    a_even = jnp.stack([g.a2, g.a4, g.a6])
    lam = jnp.stack([g.lam_phi, g.lam_theta, g.lam_psi])
    p_first = jnp.stack([g.a9, g.a11, g.a7])  # x, y, z
    p_second = jnp.stack([g.a10, g.a12, g.a8])
    p_lam = jnp.stack([g.lam_x, g.lam_y, g.lam_z])
    return a_odd, a_even, lam, p_first, p_second, p_lam


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: IntegratorState,
    gains: IntegralBacksteppingGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One integral-backstepping update: (T, L, M, N) and the advanced integrators.

    Parameters
    ----------
    t
        Time [s] (unused: the law is time-invariant given the reference).
    meas
        Measured state.
    ref
        Reference at ``t``.
    state
        Integrators accumulated up to the previous update.
    gains
        ``IntegralBacksteppingGains``.
    vehicle
        ``VehicleParams``.
    dt
        Controller period [s] (integration step).
    attitude_only
        Thrust at the weight, attitude set-point ``ref.euler`` (static).
    """
    del t
    euler, singular = euler_with_singularity(meas.quat_wxyz, EULER_SINGULAR_LIMIT)
    return cascade_update(
        euler, singular, meas, ref, state, gains, vehicle, dt, attitude_only, attitude_moments
    )


def cascade_update(
    euler: Array,
    singular: Array,
    meas: Measurement,
    ref: Reference,
    state: IntegratorState,
    gains: Any,
    vehicle: VehicleParams,
    dt: float,
    attitude_only: bool,
    moments_fn: Any,
) -> ControlOutput:
    """Integral position loop -> (T, roll/pitch set-points) -> ``moments_fn`` attitude law.

    Shared by integral backstepping and its coupled formulation, which differ only in the
    attitude law ``moments_fn(euler, omega_B, euler_d, rate_d, acc_d, xi, a_odd, a_even,
    lam, vehicle)`` and in the Euler angles they are given.
    """
    a_odd, a_even, lam, p_first, p_second, p_lam = gain_vectors(gains)
    if attitude_only:
        thrust = vehicle.mass * GRAVITY
        euler_d, rate_d, acc_d = ref.euler, ref.euler_rate, ref.euler_acc
        xi_pos = state.xi_pos
    else:
        acc_star = position_acceleration_integral(
            meas.pos_E, meas.vel_E, ref, state.xi_pos, p_first, p_second, p_lam
        )
        thrust, tilt_d = thrust_and_tilt(acc_star, euler, vehicle.mass, gains.tilt_max)
        euler_d, rate_d, acc_d = inner_setpoint(tilt_d, ref, gains.tilt_max)
        # anti-windup (quadctl.controllers.integrators): the integral's acceleration
        # lam a' xi within 1.25x the loop's authority, held while acc* is beyond it
        acc_auth = acceleration_authority(vehicle, gains.tilt_max)
        pos_limit = integral_limit(gains.xi_pos_max, acc_auth, p_lam * p_second)
        xi_pos = integrate_conditional(
            state.xi_pos,
            ref.pos_E - meas.pos_E,
            dt,
            pos_limit,
            acc_star,
            acc_auth,
            band=POSITION_BAND,
        )
    moments = moments_fn(
        euler, meas.omega_B, euler_d, rate_d, acc_d, state.xi_att, a_odd, a_even, lam, vehicle
    )
    # anti-windup: the integral's moment I lam a_even xi (the K_I of the expanded PID)
    # within 1.25x each axis's moment authority, held while the moment is beyond it
    return integral_attitude_output(
        euler,
        euler_d,
        singular,
        thrust,
        moments,
        state,
        xi_pos,
        vehicle.inertia * lam * a_even,
        gains.xi_max,
        vehicle,
        dt,
    )


CONTROLLER = Controller(
    name="integral-backstepping",
    description="Integral backstepping attitude + position law (thesis 3.4), anti-windup",
    gains_type=IntegralBacksteppingGains,
    gains_source="Table 3.5 (attitude), Table 3.3 (position)",
    init=init,
    update=update,
    label="integral-backstepping",
    colour="#ff7f0e",
    tables={"attitude": "Table 3.5", "position": "Table 3.3"},
    tunable=lyapunov_tunable(integral=True),
    linearise=linearise_integral_backstepping,
    # the position loop keeps the default shaping (quadctl.tuning.weights.DEFAULT_SHAPING)
    tuning_weights={"attitude": (4.5, 6.5, 18.09, "thesis Table 3.4")},
)
