r"""Geometric PID on SE(3).

The geometric law of :mod:`quadctl.controllers.geometric` with integral action (Goodarzi, Lee & Leok
2013), the thesis's own future work, NED.

Integral terms (with ``e_x, e_v, e_R, e_Omega`` as in the geometric law)::

    e_i = int (e_v + c1 e_x) dt,   A = A_geometric - k_i e_i                   [Goodarzi 2013] (19)
    e_I = int (e_Omega + c2 e_R) dt,  M = M_geometric - k_I e_I                 [Goodarzi 2013] (12)

each integrator limited per axis from the vehicle's authority
(:mod:`quadctl.controllers.integrators`; the paper bounds ``e_i`` with a saturation
function): ``k_i |e_i|`` within 1.25 times the force the vehicle can add beyond hover
(:func:`~quadctl.controllers.integrators.force_authority`, ``tilt_max`` 60 deg) and
``k_I |e_I|`` within 1.25 times the moment authority, ``ei_max`` / ``eI_max`` optional caps
on top (0: none); each is held while its axis's command (the force ``A + m g e3``
beyond hover, the moment) is beyond the authority and the step would push it further
(conditional integration). The extra force enters the commanded attitude with its exact
derivatives: ``d(-k_i e_i)/dt = -k_i (e_v + c1 e_x)`` and ``d^2/dt^2 = -k_i (a - x_dd_d +
c1 e_v)`` with the model's acceleration prediction ``a`` (zero while held). The
integrators advance by explicit Euler at the controller period, after the output is
computed from their current value.

Lyapunov property (attitude, constant disturbance moment Delta, constant R_c, equal gains
per axis, the design model ``J dOmega/dt + Omega x J Omega = M + Delta`` of (3.65); with the
damping compensation on, ``+ D Omega`` on both sides): with
``e~ = e_I - Delta / k_I``,
``V = e_Omega.J e_Omega / 2 + k_R Psi + c2 e_R.J e_Omega + k_I |e~|^2 / 2`` has
``dV/dt = -k_Omega |e_Omega|^2 - c2 k_R |e_R|^2 - c2 k_Omega e_R.e_Omega + c2 de_R/dt.J e_Omega``,
negative definite in (e_R, e_Omega) for ``c2 < 4 k_R k_Omega / (k_Omega^2 + 4 k_R lambda_max(J))``
(``|de_R/dt| <= |e_Omega|``); tested on a rollout of that model. With integral action the
steady position error under a constant force (wind, a thrust bias) vanishes.

References
----------
.. code-block:: bibtex

    @inproceedings{goodarzi2013geometric,
      author    = {Goodarzi, Farhad and Lee, Daewon and Lee, Taeyoung},
      title     = {Geometric nonlinear {PID} control of a quadrotor {UAV} on {SE(3)}},
      booktitle = {European Control Conference (ECC)},
      pages     = {3845--3850}, year = {2013}}
"""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
from jax import Array

from quadctl.actuators.mixer import moment_authority
from quadctl.controllers.base import Controller
from quadctl.controllers.gains import GeometricPIDGains
from quadctl.controllers.geometric import (
    _e3,
    attitude_error,
    attitude_moments,
    attitude_set_point_command,
    position_command,
)
from quadctl.controllers.integrators import (
    ATTITUDE_BAND,
    POSITION_BAND,
    force_authority,
    integral_limit,
    integrate_conditional,
    integrator_moving,
)
from quadctl.controllers.linearisation import geometric_tunable
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import R_to_euler_zyx, quat_wxyz_to_R
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.core.status import Status
from quadctl.vehicle.params import VehicleParams

POSITION_TILT_MAX = math.radians(60.0)
"""Tilt [rad] at which the force authority of the position integral is taken (the
geometric law has no tilt limit of its own; 60 deg as the Euler laws' preset)."""


def init(gains: GeometricPIDGains, vehicle: VehicleParams) -> tuple[Array, Array]:
    """Return the reset state ``(e_i, e_I)``: both integrators at zero, (3,) each."""
    del gains, vehicle
    return jnp.zeros(3), jnp.zeros(3)


def integral_moment(e_I: Array, gains: GeometricPIDGains) -> Array:
    """Attitude integral moment ``-k_I e_I`` [N m], (3,)."""
    return -gains.ki_R * e_I


def attitude_errors(
    R: Array, omega_B: Array, cmd: Any, gains: GeometricPIDGains
) -> tuple[Array, Array]:
    """``(e_R, e_Omega)`` of the geometric law for the command ``cmd``."""
    e_R = attitude_error(cmd.R_c, R, gains.attitude_error)
    e_w = omega_B - R.T @ cmd.R_c @ cmd.omega_c
    return e_R, e_w


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: tuple[Array, Array],
    gains: GeometricPIDGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One geometric-PID update: (f, L, M, N) and the advanced integrators.

    Parameters
    ----------
    t
        Time [s] (unused).
    meas, ref
        Measured state and reference (as :func:`quadctl.controllers.geometric.update`).
    state
        ``(e_i [m], e_I [rad])``, (3,) each.
    gains
        ``GeometricPIDGains``.
    vehicle
        ``VehicleParams``.
    dt
        Controller period [s] (the integrators' step).
    attitude_only
        Thrust at the weight, ``R_c`` from ``ref.euler``; the position integrator rests.
    """
    del t
    e_i, e_I = state
    R = quat_wxyz_to_R(meas.quat_wxyz)
    k_i = jnp.stack([gains.ki_x, gains.ki_y, gains.ki_z])
    e_x = meas.pos_E - ref.pos_E
    e_v = meas.vel_E - ref.vel_E
    if attitude_only:
        cmd = attitude_set_point_command(ref, vehicle)
        e_i_new = e_i
    else:
        rate = e_v + gains.c1 * e_x  # d e_i / dt
        force = -k_i * e_i  # [Goodarzi 2013] (19)
        # anti-windup (quadctl.controllers.integrators): the force beyond hover it asks for
        f_auth = force_authority(vehicle, POSITION_TILT_MAX)
        k_x = jnp.stack([gains.kx, gains.ky, gains.kz])
        k_v = jnp.stack([gains.kvx, gains.kvy, gains.kvz])
        beyond = -k_x * e_x - k_v * e_v + vehicle.mass * ref.acc_E + force  # A + m g e3
        ei_limit = integral_limit(gains.ei_max, f_auth, k_i)
        live = integrator_moving(e_i, rate, ei_limit, beyond, f_auth, push=-1.0)
        # the model's acceleration at hover thrust, as the geometric law predicts it (D_f)
        model_acc = GRAVITY * _e3() - (vehicle.weight / vehicle.mass) * (R @ _e3())
        acc = jnp.where(gains.feedforward > 0.5, ref.acc_E, model_acc)  # as the law's own
        force_dot = jnp.where(live, -k_i * rate, 0.0)
        force_ddot = jnp.where(live, -k_i * (acc - ref.acc_E + gains.c1 * e_v), 0.0)
        cmd = position_command(
            meas, ref, gains, vehicle, extra_force=(force, force_dot, force_ddot)
        )
        e_i_new = integrate_conditional(
            e_i, rate, dt, ei_limit, beyond, f_auth, push=-1.0, band=gains.c1 * POSITION_BAND
        )
    moments = attitude_moments(R, meas.omega_B, cmd, gains, vehicle) + integral_moment(e_I, gains)
    e_R, e_w = attitude_errors(R, meas.omega_B, cmd, gains)
    m_auth = moment_authority(vehicle)
    eI_limit = integral_limit(gains.eI_max, m_auth, gains.ki_R * jnp.ones(3))
    e_I_new = integrate_conditional(
        e_I,
        e_w + gains.c2 * e_R,
        dt,
        eI_limit,
        moments,
        m_auth,
        push=-1.0,
        band=gains.c2 * ATTITUDE_BAND,
    )  # [Goodarzi 2013] (12)
    wrench = jnp.concatenate([jnp.atleast_1d(cmd.thrust), moments])
    return ControlOutput(
        state=(e_i_new, e_I_new),
        wrench=wrench,
        status=jnp.int32(int(Status.OK)),
        euler_des=R_to_euler_zyx(cmd.R_c),
    )


CONTROLLER = Controller(
    name="geometric-pid",
    description="Geometric PID on SE(3) (Goodarzi, Lee & Leok 2013): geometric law + integral "
    "action",
    gains_type=GeometricPIDGains,
    gains_source=(
        "Tables 3.7, 3.8 + integral terms (assumed: k_i = 2, c1 = 1.5, k_I = 0.05, "
        "c2 = 2; Goodarzi, Lee & Leok 2013)"
    ),
    init=init,
    update=update,
    colour="#8c564b",
    tables={"attitude": "Table 3.8", "position": "Table 3.7"},
    tunable=geometric_tunable(integral=True),
)
