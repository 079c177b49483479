r"""Coupled integral backstepping, the thesis's "second formulation" (3.5), docs/design.md form.

The decoupling assumption ``eta_dot ≈ omega_B`` (3.19) is dropped: with ``W = E^-1``
(2.14), ``eta_dot = W omega`` and ``eta_ddot = W_dot omega + W omega_dot``. Vector form,
``A1 = diag(a1, a3, a5)``, ``A2 = diag(a2, a4, a6)``, ``Lam = diag(lam_phi, lam_theta, lam_psi)``:

    e         = eta_d - eta,   xi = ∫ e dt
    e2        = eta_dot_d + Lam xi + A1 e - W omega
    eta_ddot* = eta_ddot_d + (I + Lam - A1^2) e + (A1 + A2) e2 - Lam A1 xi
    omega_dot* = W^-1 (eta_ddot* - W_dot omega)         (W^-1 = E(phi, theta), eq. 2.13)
    M         = I_n omega_dot* + omega x (I_n omega) - D_stab omega                (3.62)-(3.64)

On the exact plant ``I_n omega_dot + omega x I_n omega = M + D_stab omega``,
``eta_dot = W omega``, the law gives ``omega_dot = omega_dot*`` hence
``eta_ddot = eta_ddot*`` exactly, and per axis the integral-backstepping algebra of
:mod:`quadctl.controllers.integral_backstepping` gives, for
``V = (e^T e + e2^T e2 + xi^T Lam xi)/2``, ``dV/dt = -e^T A1 e - e2^T A2 e2``.

``W_dot`` is the derivative of ``W(phi, theta)`` along ``(phi_dot, theta_dot) = (W omega)_{1,2}``,
computed exactly by forward-mode differentiation (``jax.jvp``) of :func:`W_matrix`.

Singularity. ``W`` has ``1/cos(theta)``: the law is infeasible at ``theta = ±90 deg``. When
``|theta| > min(theta_max, 89.5 deg)`` (``theta_max`` a gain, default 85 deg) the update
reports ``Status.SINGULAR`` and returns the safe finite wrench (weight, zero moments). The
law itself is then evaluated at the level attitude and otherwise at ``|theta| <= 89.5
deg`` (``cos(theta) >= 8.7e-3``), so no NaN appears in either branch of the selection
(which would otherwise poison gradients).

Position loop and integrators: as :mod:`quadctl.controllers.integral_backstepping`
(explicit-Euler integrators in :class:`IntegratorState`, limits derived from the authority,
conditional integration; reset with ``init``).

References
----------
.. code-block:: bibtex

    @mastersthesis{flyart_backstepping,
      title  = {Nonlinear attitude and position control for a quadrotor UAV},
      school = {Politecnico di Milano}, note = {Chapter 3.5}}
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax import Array

from quadctl.controllers.base import Controller
from quadctl.controllers.euler_common import (
    IntegratorState,
    angle_error,
    euler_with_singularity,
    integral_backstepping_acceleration,
)
from quadctl.controllers.gains import CoupledIntegralBacksteppingGains
from quadctl.controllers.integral_backstepping import cascade_update, init
from quadctl.controllers.linearisation import linearise_integral_backstepping, lyapunov_tunable
from quadctl.core.lie import euler_rates_matrix, euler_rates_matrix_inv
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.vehicle.params import VehicleParams

THETA_EVAL_LIMIT = math.radians(89.5)
"""|theta| [rad] at which the law is evaluated at most (cos(theta) >= 8.7e-3)."""


def W_matrix(phi: Array, theta: Array) -> Array:
    """``W = E^-1`` (2.14): ``eta_dot = W omega_B``; the caller keeps ``|theta| < 90 deg``."""
    return euler_rates_matrix_inv(phi, theta)


def W_and_rate(euler: Array, omega_B: Array) -> tuple[Array, Array, Array]:
    """``(W, dW/dt, eta_dot)`` at ``euler`` for body rates ``omega_B`` [rad/s].

    ``dW/dt = dW/dphi phi_dot + dW/dtheta theta_dot`` with ``eta_dot = W omega_B``, by jvp.
    """
    phi, theta = euler[0], euler[1]
    W = W_matrix(phi, theta)
    eta_dot = W @ omega_B
    _, W_dot = jax.jvp(W_matrix, (phi, theta), (eta_dot[0], eta_dot[1]))
    return W, W_dot, eta_dot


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
    """Coupled integral-backstepping moments (L, M, N) [N m], (3.62)-(3.64) made consistent.

    Parameters
    ----------
    euler
        Measured (phi, theta, psi) [rad], (3,), with ``|theta| < 90 deg``.
    omega_B
        Measured body rates (p, q, r) [rad/s], (3,).
    euler_d, rate_d, acc_d
        Set-point [rad], its rate [rad/s] and acceleration [rad/s^2], (3,) each.
    xi
        Integrals of the attitude error [rad s], (3,).
    a_odd, a_even, lam
        Diagonals of A1 = (a1, a3, a5), A2 = (a2, a4, a6) [1/s] and Lam.
    vehicle
        ``VehicleParams`` (inertia, damping derivatives D_stab).
    """
    W, W_dot, eta_dot = W_and_rate(euler, omega_B)
    e = angle_error(euler_d, euler)
    e2 = rate_d + lam * xi + a_odd * e - eta_dot
    eta_ddot = integral_backstepping_acceleration(e, e2, xi, acc_d, a_odd, a_even, lam)
    omega_dot = euler_rates_matrix(euler[0], euler[1]) @ (eta_ddot - W_dot @ omega_B)
    inertia = vehicle.inertia
    return inertia * omega_dot + jnp.cross(omega_B, inertia * omega_B) - vehicle.damping * omega_B


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: IntegratorState,
    gains: CoupledIntegralBacksteppingGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One coupled integral-backstepping update; SINGULAR beyond ``|theta| > theta_max``.

    Parameters are as :func:`quadctl.controllers.integral_backstepping.update`.
    """
    del t
    lim = jnp.minimum(gains.theta_max, THETA_EVAL_LIMIT)
    euler_meas, singular = euler_with_singularity(meas.quat_wxyz, lim)
    euler = euler_meas.at[1].set(jnp.clip(euler_meas[1], -lim, lim))  # keeps cos(theta) > 0
    return cascade_update(
        euler, singular, meas, ref, state, gains, vehicle, dt, attitude_only, attitude_moments
    )


CONTROLLER = Controller(
    name="coupled-integral-backstepping",
    description="Coupled integral backstepping (thesis 3.5), exact W = E^-1, singularity flagged",
    gains_type=CoupledIntegralBacksteppingGains,
    gains_source="Table 3.6 (attitude), Table 3.3 (position)",
    init=init,
    update=update,
    label="coupled-integral-backstepping",
    colour="#2ca02c",
    tables={"attitude": "Table 3.6", "position": "Table 3.3"},
    tunable=lyapunov_tunable(integral=True),
    linearise=linearise_integral_backstepping,  # at hover E = W = I: the PID of (3.56)
)
