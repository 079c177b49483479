r"""Geometric tracking control on SO(3) (thesis 3.6, after Lee, Leok & McClamroch 2010), NED.

Convention map. Lee et al. (2010) use NED with thrust along ``-b3`` like us
(``m dv/dt = m g e3 - f R e3``), so their formulas carry over unchanged. The thesis's
(3.65) writes a z-up model with NED formulas; here everything is NED/FRD, ``R = R_EB``.

Plant: ``dx/dt = v``, ``m dv/dt = m g e3 - f R e3``, ``dR/dt = R hat(Omega)``,
``I_n dOmega/dt + Omega x I_n Omega = M + D_stab Omega``. With ``e_x = x - x_d``,
``e_v = v - v_d``:

    A    = -K_x e_x - K_v e_v - m g e3 + m x_dd_d                       (f_c^d of 3.73)
    b3c  = -A/||A||,  b1d = (cos psi_d, sin psi_d, 0)
    b2c  = (b3c x b1d)/||b3c x b1d||,  b1c = b2c x b3c,  R_c = [b1c b2c b3c]  (3.74)-(3.78)
    f    = c(Psi) ||A||   (thrust_mode = 0, thesis (3.73))
    f    = max(-A . R e3, 0)   (thrust_mode = 1, Lee et al. 2010)
    c(Psi) = clip((Psi_max - Psi)/Psi_max, 0, 1),  Psi = tr(K_R (I - R_c^T R))/2   (3.71)
    e_R  = (R_c^T R - R^T R_c)^vee / 2   (attitude_error = 0, thesis (3.72), Lee 2010)
    e_R  = (R_c^T R - R^T R_c)^vee / (2 sqrt(1 + tr(R_c^T R)))   (attitude_error = 1, Lee 2012)
    e_Omega = Omega - R^T R_c Omega_c
    M    = -K_R e_R - K_Omega e_Omega + Omega x I_n Omega
           - I_n (hat(Omega) R^T R_c Omega_c - R^T R_c dOmega_c/dt)                (3.79)
           [- D_stab Omega   only with damping_compensation = 1; (3.79) has none]

``Omega_c = (R_c^T dR_c/dt)^vee``, ``dOmega_c/dt = (R_c^T d^2R_c/dt^2 - hat(Omega_c)^2)^vee``
(the thesis's (3.80) drops the square). The derivatives of ``R_c`` are exact: ``R_c`` is a
smooth map of ``(A, psi_d)`` and ``dR_c/dt``, ``d^2R_c/dt^2`` are the first and second
derivatives at ``s = 0`` of ``R_c(A + s A_dot + s^2 A_ddot/2, psi_d + s psi_dot + s^2 psi_ddot/2)``
computed in closed form by :func:`rc_from_force_derivatives` (product rule on the cross
products and normalisations of (3.74)-(3.78)), which replaces the hand-written (3.82)-(3.92)
and their typos and equals two nested ``jax.jvp`` of ``R_c`` to 1e-12 (tested) at a
fraction of the operations.
``A_dot`` and ``A_ddot`` need the vehicle's acceleration and jerk; with ``feedforward = 0``
(the preset), as the thesis's ``D_f``, they come from the model with the current measured
attitude and the commanded thrust:

    a      = g e3 - (f/m) R e3                           (prediction, no motor lag)
    A_dot  = -K_x e_v - K_v (a - x_dd_d) + m x_ddd_d
    j      = -(f_dot R e3 + f R hat(Omega) e3)/m,   f_dot of f(A, psi_d, R) in closed form
    A_ddot = -K_x (a - x_dd_d) - K_v (j - x_ddd_d) + m x_dddd_d

With ``feedforward = 1`` (disturbance-consistent; the tuned sets) they are the acceleration
and jerk the law commands, the reference's: ``a = x_dd_d``, ``j = x_ddd_d``, so
``A_dot = -K_x e_v + m x_ddd_d`` and ``A_ddot = m x_dddd_d``. Under a constant force F
(wind, a mass error) the vehicle settles at rest, but the drag-free model then predicts
``a = -F/m``: ``A_dot = K_v F/m`` turns the commanded frame, the attitude settles off it
(``K_R e_R = K_Omega Omega_c``) and the steady offset grows to 1.2-1.4 ``F/k_x``. With
the commanded acceleration, ``Omega_c = 0`` at rest and the offset is ``F/k_x`` (zero with
the geometric PID's integral).

Attitude-only mode: thrust is the weight and ``R_c = R(ref.euler)`` (ZYX), whose
derivatives follow from ``ref.euler_rate`` and ``ref.euler_acc`` by the same nested jvp
(i.e. ``Omega_c = E(phi_d, theta_d) eta_dot_d`` and its derivative).

The law has no singularity (no Euler angles anywhere). Degenerate commands (``A = 0``,
or ``b3c`` parallel to ``b1d``) are guarded by a norm floor (1e-9), so every output stays
finite.

Large upsets. With ``attitude_error = 0`` the restoring term ``K_R e_R`` is
``K_R sin(angle)``, only 17 % of its peak at 170 deg; with the Table 3.8 gains on
``flyart`` the vehicle then falls 10 m before it has turned over. ``attitude_error = 1``
(Lee 2012, the default) keeps the restoring moment near its peak at large angles and recovers from
150, 170 and 179 deg of roll at 10 m with the Table 3.7/3.8 gains; the Euler-angle laws
cannot (their thrust (3.36) divides by ``cos(phi) cos(theta)``). ``thrust_mode = 1``
commands zero thrust while the vehicle is inverted, and a thrust-first mixer then has no
moment authority either: prefer ``thrust_mode = 0`` for upset recovery.

What Table 3.8 does on ``flyart`` behind the motor lag and the sensor delay (margins, the
yaw oscillation with ``attitude_error = 0``): docs/controllers.md.

Gains (Tables 3.7, 3.8): ``K_x = diag(kx, ky, kz)``, ``K_v = diag(kvx, kvy, kvz)``,
``K_R = diag(kR1, kR2, kR3)``, ``K_Omega = diag(kw1, kw2, kw3)``, ``Psi_max``.

References
----------
.. code-block:: bibtex

    @inproceedings{lee2010geometric,
      author    = {Lee, Taeyoung and Leok, Melvin and McClamroch, N. Harris},
      title     = {Geometric tracking control of a quadrotor {UAV} on {SE(3)}},
      booktitle = {49th IEEE Conference on Decision and Control (CDC)},
      pages     = {5420--5425}, year = {2010}}
    @article{lee2012exponential,
      author  = {Lee, Taeyoung},
      title   = {Exponential stability of an attitude tracking control system on {SO(3)}
                 for large-angle rotational maneuvers},
      journal = {Systems \& Control Letters}, volume = {61}, number = {1},
      pages   = {231--237}, year = {2012}}
    @mastersthesis{flyart_backstepping,
      title  = {Nonlinear attitude and position control for a quadrotor UAV},
      school = {Politecnico di Milano}, note = {Chapter 3.6}}
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from quadctl.controllers.base import AxisPID, Controller, ControllerError
from quadctl.controllers.gains import GeometricGains
from quadctl.controllers.linearisation import GEOMETRIC_PAIRS, geometric_tunable
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import (
    R_to_euler_zyx,
    euler_rates_matrix,
    euler_zyx_to_R,
    hat,
    quat_wxyz_to_R,
    vee,
)
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.core.status import Status
from quadctl.vehicle.params import VehicleParams


def _e3() -> Array:
    """e3, built at trace time so that it takes the run's precision (float64 or float32)."""
    return jnp.array([0.0, 0.0, 1.0])


_NORM_FLOOR = 1e-9


def _safe_norm(v: Array) -> Array:
    return jnp.sqrt(jnp.maximum(v @ v, _NORM_FLOOR**2))


def rc_from_force(A: Array, psi_d: Array) -> Array:
    """``R_c`` (3, 3) of (3.74)-(3.78): ``b3c = -A/||A||``, heading ``psi_d`` [rad]."""
    return _frame(A, psi_d).R


def _curve_derivatives(
    fn: Any, x: Array, x_dot: Array, x_ddot: Array
) -> tuple[Array, Array, Array]:
    """``(fn(x), d fn/dt, d^2 fn/dt^2)`` along ``x(t)`` with the given first two derivatives."""

    def curve(s: Array) -> Array:
        return fn(x + s * x_dot + 0.5 * s * s * x_ddot)

    def first(s: Array) -> Array:
        return jax.jvp(curve, (s,), (jnp.ones_like(s),))[1]

    s0 = jnp.zeros(())
    value, d1 = jax.jvp(curve, (s0,), (jnp.ones(()),))
    _, d2 = jax.jvp(first, (s0,), (jnp.ones(()),))
    return value, d1, d2


def _unit(v: Array) -> tuple[Array, Array, Array]:
    """``u = v/n``, ``n = ||v||`` floored like :func:`_safe_norm`, and whether ``n`` is above it."""
    vv = v @ v
    n = jnp.sqrt(jnp.maximum(vv, _NORM_FLOOR**2))
    return v / n, n, vv > _NORM_FLOOR**2


def _unit_rate(u: Array, n: Array, live: Array, v_dot: Array) -> tuple[Array, Array]:
    """``du/dt``, ``dn/dt`` of :func:`_unit`: ``n_dot = u.v_dot``, ``(v_dot - u n_dot)/n``."""
    n_dot = jnp.where(live, u @ v_dot, 0.0)
    return (v_dot - u * n_dot) / n, n_dot


def _unit_acc(
    u: Array, n: Array, live: Array, u_dot: Array, n_dot: Array, v_dot: Array, v_ddot: Array
) -> Array:
    """``d^2u/dt^2 = (v_ddot - 2 u_dot n_dot - u n_ddot)/n``, ``n_ddot = u_dot.v_dot+u.v_ddot``."""
    n_ddot = jnp.where(live, u_dot @ v_dot + u @ v_ddot, 0.0)
    return (v_ddot - 2.0 * u_dot * n_dot - u * n_ddot) / n


def _unit_derivatives(v: Array, v_dot: Array, v_ddot: Array) -> tuple[Array, Array, Array]:
    """``u = v/n``, ``du/dt``, ``d^2u/dt^2`` with ``n = ||v||`` floored like :func:`_safe_norm`.

    ``n_dot = u . v_dot``, ``u_dot = (v_dot - u n_dot)/n``, ``n_ddot = u_dot . v_dot + u . v_ddot``,
    ``u_ddot = (v_ddot - 2 u_dot n_dot - u n_ddot)/n`` (below the floor ``n`` is constant).
    """
    u, n, live = _unit(v)
    u_dot, n_dot = _unit_rate(u, n, live, v_dot)
    return u, u_dot, _unit_acc(u, n, live, u_dot, n_dot, v_dot, v_ddot)


class _Frame(NamedTuple):
    """The columns of ``R_c`` (3.74)-(3.78) and what their derivatives reuse."""

    b1: Array
    b2: Array
    b3: Array
    b1d: Array
    b1d_perp: Array
    c: Array
    n3: Array
    n2: Array
    live3: Array
    live2: Array

    @property
    def R(self) -> Array:
        return jnp.stack([self.b1, self.b2, self.b3], axis=1)


class _FrameRate(NamedTuple):
    """The first time derivatives of the columns of ``R_c`` and of their intermediates."""

    b1: Array
    b2: Array
    b3: Array
    b1d: Array
    c: Array
    n3: Array
    n2: Array

    @property
    def R(self) -> Array:
        return jnp.stack([self.b1, self.b2, self.b3], axis=1)


def _frame(A: Array, psi: Array) -> _Frame:
    """``R_c`` of (3.74)-(3.78) column by column: ``b3 = -A/||A||``, ``c = b3 x b1d``, ..."""
    b3, n3, live3 = _unit(-A)
    cs, sn = jnp.cos(psi), jnp.sin(psi)
    zero = 0.0 * psi
    b1d = jnp.stack([cs, sn, zero])
    b1d_perp = jnp.stack([-sn, cs, zero])
    c = jnp.cross(b3, b1d)
    b2, n2, live2 = _unit(c)
    b1 = jnp.cross(b2, b3)
    return _Frame(b1, b2, b3, b1d, b1d_perp, c, n3, n2, live3, live2)


def _frame_rate(fr: _Frame, A_dot: Array, psi_dot: Array) -> _FrameRate:
    """First derivatives of :func:`_frame` along ``(A_dot, psi_dot)`` (product rule)."""
    b3_d, n3_d = _unit_rate(fr.b3, fr.n3, fr.live3, -A_dot)
    b1d_d = psi_dot * fr.b1d_perp
    c_d = jnp.cross(b3_d, fr.b1d) + jnp.cross(fr.b3, b1d_d)
    b2_d, n2_d = _unit_rate(fr.b2, fr.n2, fr.live2, c_d)
    b1_d = jnp.cross(b2_d, fr.b3) + jnp.cross(fr.b2, b3_d)
    return _FrameRate(b1_d, b2_d, b3_d, b1d_d, c_d, n3_d, n2_d)


def _frame_acc(
    fr: _Frame, fd: _FrameRate, A_dot: Array, A_ddot: Array, psi_dot: Array, psi_ddot: Array
) -> Array:
    """``d^2R_c/dt^2`` (3, 3) of :func:`_frame` (product rule on the first derivatives)."""
    b3_dd = _unit_acc(fr.b3, fr.n3, fr.live3, fd.b3, fd.n3, -A_dot, -A_ddot)
    b1d_dd = psi_ddot * fr.b1d_perp - psi_dot**2 * fr.b1d
    c_dd = jnp.cross(b3_dd, fr.b1d) + 2.0 * jnp.cross(fd.b3, fd.b1d) + jnp.cross(fr.b3, b1d_dd)
    b2_dd = _unit_acc(fr.b2, fr.n2, fr.live2, fd.b2, fd.n2, fd.c, c_dd)
    b1_dd = jnp.cross(b2_dd, fr.b3) + 2.0 * jnp.cross(fd.b2, fd.b3) + jnp.cross(fr.b2, b3_dd)
    return jnp.stack([b1_dd, b2_dd, b3_dd], axis=1)


def rc_from_force_derivatives(
    A: Array, A_dot: Array, A_ddot: Array, psi: Array, psi_dot: Array, psi_ddot: Array
) -> tuple[Array, Array, Array]:
    """``R_c`` of :func:`rc_from_force` and its first two time derivatives, in closed form.

    Differentiates (3.74)-(3.78) column by column (product rule on the cross products,
    :func:`_unit_derivatives` on the normalisations): ``b3 = -A/||A||``,
    ``c = b3 x b1d``, ``b2 = c/||c||``, ``b1 = b2 x b3``. The same numbers as two nested
    forward-mode derivatives of :func:`rc_from_force` along ``(A(t), psi(t))`` (tested to
    1e-12), at about a third of the operations.

    Returns
    -------
    R_c, R_c_dot, R_c_ddot
        (3, 3) each; columns ``b1, b2, b3`` and their derivatives [1/s, 1/s^2].
    """
    fr = _frame(A, psi)
    fd = _frame_rate(fr, A_dot, psi_dot)
    return fr.R, fd.R, _frame_acc(fr, fd, A_dot, A_ddot, psi_dot, psi_ddot)


def frame_rates(R_c: Array, R_c_dot: Array, R_c_ddot: Array) -> tuple[Array, Array]:
    """Return ``Omega_c = (R_c^T dR_c/dt)^vee`` and its time derivative.

    ``dOmega_c/dt = (R_c^T d2R_c/dt2 - hat(Omega_c)^2)^vee``.

    Entry by entry from the columns ``b_i`` (no 3x3 products): ``(R^T R_dot)_ij = b_i . b_j_dot``,
    so ``Omega = (b3 . b2_dot, b1 . b3_dot, b2 . b1_dot)`` and, differentiating,
    ``dOmega/dt = (b3_dot . b2_dot + b3 . b2_ddot, ...)`` (the ``hat(Omega)^2`` term of (3.80)
    is ``-b_i_dot . b_j_dot``).
    """

    def dot_cols(a: Array, b: Array) -> Array:  # (a_3 . b_2, a_1 . b_3, a_2 . b_1), static slices
        a_perm = jnp.stack([a[:, 2], a[:, 0], a[:, 1]], axis=1)
        b_perm = jnp.stack([b[:, 1], b[:, 2], b[:, 0]], axis=1)
        return jnp.sum(a_perm * b_perm, axis=0)

    omega = dot_cols(R_c, R_c_dot)
    omega_dot = dot_cols(R_c_dot, R_c_dot) + dot_cols(R_c, R_c_ddot)
    return omega, omega_dot


def _thrust_rate(
    A: Array,
    A_dot: Array,
    R: Array,
    R_dot: Array,
    R_c: Array,
    R_c_dot: Array,
    f: Array,
    gains: GeometricGains,
    k_R: Array,
) -> Array:
    """``df/dt`` [N/s] of :func:`_thrust` in closed form (same branches and clips).

    Projection: ``f = max(-A . R e3, 0)``, ``f_dot = -(A_dot . R e3 + A . R_dot e3)`` while
    ``f > 0``. Thesis: ``f = c(Psi) ||A||``, ``f_dot = c_dot ||A|| + c (A . A_dot)/||A||``,
    ``c_dot = -Psi_dot/Psi_max`` inside the clip,
    ``Psi_dot = -tr(K_R (R_c_dot^T R + R_c^T R_dot))/2``.
    """
    proj_dot = jnp.where(
        -(A @ (R @ _e3())) > 0.0, -(A_dot @ (R @ _e3()) + A @ (R_dot @ _e3())), 0.0
    )
    psi = psi_error(R_c, R, k_R)
    psi_dot = -0.5 * jnp.sum(k_R * (jnp.sum(R_c_dot * R, axis=0) + jnp.sum(R_c * R_dot, axis=0)))
    raw = (gains.psi_max - psi) / gains.psi_max
    inside = (raw > 0.0) & (raw < 1.0)
    c = jnp.clip(raw, 0.0, 1.0)
    c_dot = jnp.where(inside, -psi_dot / gains.psi_max, 0.0)
    AA = A @ A
    n = jnp.sqrt(jnp.maximum(AA, _NORM_FLOOR**2))
    n_dot = jnp.where(AA > _NORM_FLOOR**2, (A @ A_dot) / n, 0.0)
    thesis_dot = c_dot * n + c * n_dot
    del f
    return jnp.where(gains.thrust_mode > 0.5, proj_dot, thesis_dot)


def psi_error(R_c: Array, R: Array, k_R: Array) -> Array:
    """Attitude error function ``Psi = tr(K_R (I - R_c^T R))/2`` [-] (3.71), ``K_R`` diagonal."""
    return 0.5 * jnp.sum(k_R * (1.0 - jnp.sum(R_c * R, axis=0)))  # diag(R_c^T R), no product


def attitude_error(R_c: Array, R: Array, mode: Array) -> Array:
    """Attitude error vector e_R [-], (3,), of the chosen ``attitude_error`` mode.

    ``mode = 0``: ``(R_c^T R - R^T R_c)^vee / 2`` (Lee et al. 2010, thesis (3.72)), the
    gradient of ``Psi = tr(I - R_c^T R)/2``; its magnitude is ``sin(angle)``, small near
    180 deg. ``mode = 1``: that vector divided by ``sqrt(1 + tr(R_c^T R))`` (Lee 2012),
    the gradient of ``Psi_2 = 2 - sqrt(1 + tr(R_c^T R))``; its
    magnitude is ``sin(angle/2)``, largest near 180 deg, and half of mode 0's at small
    angles. The denominator is floored (1e-3) so the output stays finite at 180 deg.
    """
    RctR = R_c.T @ R  # one product: R^T R_c is its transpose, tr(R_c^T R) its diagonal
    e = 0.5 * vee(RctR - RctR.T)
    large = e / jnp.sqrt(jnp.maximum(1.0 + jnp.trace(RctR), 1e-6))
    return jnp.where(mode > 0.5, large, e)


def thrust_scale(psi: Array, psi_max: Array) -> Array:
    """``c(Psi) = clip((Psi_max - Psi)/Psi_max, 0, 1)`` (3.73)."""
    return jnp.clip((psi_max - psi) / psi_max, 0.0, 1.0)


class AttitudeCommand(NamedTuple):
    """The commanded attitude and its derivatives, and the thrust of one update."""

    R_c: Array
    """Commanded attitude R_EB (3, 3)."""
    omega_c: Array
    """Commanded body rate Omega_c [rad/s], (3,)."""
    omega_c_dot: Array
    """Its time derivative [rad/s^2], (3,)."""
    thrust: Array
    """Thrust f [N]."""
    A: Array
    """Desired force A [N], NED (3,) (zero in attitude-only mode)."""


def _gains(g: GeometricGains) -> tuple[Array, Array, Array, Array]:
    k_x = jnp.stack([g.kx, g.ky, g.kz])
    k_v = jnp.stack([g.kvx, g.kvy, g.kvz])
    k_R = jnp.stack([g.kR1, g.kR2, g.kR3])
    k_w = jnp.stack([g.kw1, g.kw2, g.kw3])
    return k_x, k_v, k_R, k_w


def _thrust(A: Array, psi_d: Array, R: Array, gains: GeometricGains, k_R: Array) -> Array:
    """Thrust f [N] of the chosen ``thrust_mode`` (0 thesis c(Psi)||A||, 1 projection)."""
    return _thrust_of(A, rc_from_force(A, psi_d), R, gains, k_R)


def _thrust_of(A: Array, R_c: Array, R: Array, gains: GeometricGains, k_R: Array) -> Array:
    """:func:`_thrust` with ``R_c = rc_from_force(A, psi_d)`` already computed."""
    f_thesis = thrust_scale(psi_error(R_c, R, k_R), gains.psi_max) * _safe_norm(A)  # (3.73)
    f_proj = jnp.maximum(-(A @ (R @ _e3())), 0.0)  # Lee et al. (2010)
    return jnp.where(gains.thrust_mode > 0.5, f_proj, f_thesis)


def position_command(
    meas: Measurement,
    ref: Reference,
    gains: GeometricGains,
    vehicle: VehicleParams,
    extra_force: tuple[Array, Array, Array] | None = None,
) -> AttitudeCommand:
    """``R_c``, ``Omega_c``, ``dOmega_c/dt`` and ``f`` of the position law (exact derivatives).

    ``extra_force`` is an additional term of the desired force ``A`` with its first two
    time derivatives ([N], [N/s], [N/s^2], NED (3,) each), e.g. the integral action of
    :mod:`quadctl.controllers.geometric_pid`.
    """
    k_x, k_v, k_R, _ = _gains(gains)
    m = vehicle.mass
    R = quat_wxyz_to_R(meas.quat_wxyz)
    e_x = meas.pos_E - ref.pos_E  # (3.67)
    e_v = meas.vel_E - ref.vel_E
    F, F_dot, F_ddot = (jnp.zeros(3),) * 3 if extra_force is None else extra_force
    A = -k_x * e_x - k_v * e_v - m * GRAVITY * _e3() + m * ref.acc_E + F  # (3.73)
    # R_c (3.74)-(3.78) once, then its rate along (A, A_dot) gives f_dot; A_ddot needs
    # f_dot (the jerk), then the second derivative of R_c follows, each stage reusing the
    # last (rc_from_force_derivatives in three stages: same numbers, docs/benchmarks.md).
    frame = _frame(A, ref.yaw)
    R_c = frame.R
    f = _thrust_of(A, R_c, R, gains, k_R)
    commanded = gains.feedforward > 0.5  # the reference's acceleration and jerk
    model_acc = GRAVITY * _e3() - (f / m) * (R @ _e3())  # model prediction (thesis D_f)
    acc = jnp.where(commanded, ref.acc_E, model_acc)
    A_dot = -k_x * e_v - k_v * (acc - ref.acc_E) + m * ref.jerk_E + F_dot
    R_dot = R @ hat(meas.omega_B)
    frame_rate = _frame_rate(frame, A_dot, ref.yaw_rate)
    Rc_dot = frame_rate.R
    f_dot = _thrust_rate(A, A_dot, R, R_dot, R_c, Rc_dot, f, gains, k_R)
    model_jerk = -(f_dot * (R @ _e3()) + f * (R_dot @ _e3())) / m
    jerk = jnp.where(commanded, ref.jerk_E, model_jerk)
    A_ddot = -k_x * (acc - ref.acc_E) - k_v * (jerk - ref.jerk_E) + m * ref.snap_E + F_ddot
    Rc_ddot = _frame_acc(frame, frame_rate, A_dot, A_ddot, ref.yaw_rate, ref.yaw_acc)
    omega_c, omega_c_dot = frame_rates(R_c, Rc_dot, Rc_ddot)  # (3.80), corrected
    return AttitudeCommand(R_c=R_c, omega_c=omega_c, omega_c_dot=omega_c_dot, thrust=f, A=A)


def euler_body_rates(euler: Array, euler_rate: Array, euler_acc: Array) -> tuple[Array, Array]:
    """``Omega_c = E(phi, theta) eta_dot`` (2.13) and ``dOmega_c/dt = E eta_ddot + E_dot eta_dot``.

    The body rate and acceleration of ``R_c = R(eta)`` (ZYX) for Euler angles ``eta`` [rad]
    with the given derivatives, in closed form: the same as ``vee(R_c^T dR_c/dt)`` and its
    derivative by nested forward-mode (tested to 1e-12).
    """
    phi, theta = euler[0], euler[1]
    phi_d, theta_d = euler_rate[0], euler_rate[1]
    cf, sf, ct, st = jnp.cos(phi), jnp.sin(phi), jnp.cos(theta), jnp.sin(theta)
    E = euler_rates_matrix(phi, theta)
    zero = 0.0 * phi
    E_dot = jnp.array(
        [
            [zero, zero, -ct * theta_d],
            [zero, -sf * phi_d, cf * ct * phi_d - sf * st * theta_d],
            [zero, -cf * phi_d, -sf * ct * phi_d - cf * st * theta_d],
        ]
    )
    return E @ euler_rate, E @ euler_acc + E_dot @ euler_rate


def attitude_set_point_command(ref: Reference, vehicle: VehicleParams) -> AttitudeCommand:
    """Attitude-only command: ``R_c = R(ref.euler)``, its rates from the Euler derivatives."""
    R_c = euler_zyx_to_R(ref.euler)
    omega_c, omega_c_dot = euler_body_rates(ref.euler, ref.euler_rate, ref.euler_acc)
    f = vehicle.mass * GRAVITY + 0.0 * omega_c[0]
    return AttitudeCommand(
        R_c=R_c, omega_c=omega_c, omega_c_dot=omega_c_dot, thrust=f, A=jnp.zeros(3)
    )


def attitude_moments(
    R: Array, omega_B: Array, cmd: AttitudeCommand, gains: GeometricGains, vehicle: VehicleParams
) -> Array:
    """Moments (L, M, N) [N m] of the SO(3) attitude law (3.79), docs/design.md form."""
    _, _, k_R, k_w = _gains(gains)
    inertia = vehicle.inertia
    RtRc = R.T @ cmd.R_c
    e_R = attitude_error(cmd.R_c, R, gains.attitude_error)  # [Lee2010], thesis (3.72) / [Lee2012]
    w_c_B = RtRc @ cmd.omega_c  # Omega_c in the body frame
    e_w = omega_B - w_c_B  # [Lee2010], thesis (3.70)
    return (
        -k_R * e_R
        - k_w * e_w
        + jnp.cross(omega_B, inertia * omega_B)
        - inertia * (jnp.cross(omega_B, w_c_B) - RtRc @ cmd.omega_c_dot)  # hat(a) b = a x b
        - jnp.where(gains.damping_compensation > 0.5, 1.0, 0.0) * vehicle.damping * omega_B
    )  # (3.79) as [Lee2010]; the damping term only with damping_compensation = 1


def init(gains: GeometricGains, vehicle: VehicleParams) -> tuple[()]:
    """Return the (empty) state: the geometric law has no memory."""
    del gains, vehicle
    return ()


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: tuple[()],
    gains: GeometricGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One geometric update: (f, L, M, N); status is always OK (no singularity).

    Parameters
    ----------
    t
        Time [s] (unused).
    meas
        Measured state.
    ref
        Reference at ``t`` (position mode uses pos/vel/acc/jerk/snap and yaw with its two
        derivatives; attitude-only mode uses ``euler`` and its two derivatives).
    state
        ``()``.
    gains
        ``GeometricGains``.
    vehicle
        ``VehicleParams``.
    dt
        Controller period [s] (unused).
    attitude_only
        Thrust at the weight, ``R_c`` from ``ref.euler`` (static).
    """
    del t, dt
    R = quat_wxyz_to_R(meas.quat_wxyz)
    cmd = (
        attitude_set_point_command(ref, vehicle)
        if attitude_only
        else position_command(meas, ref, gains, vehicle)
    )
    moments = attitude_moments(R, meas.omega_B, cmd, gains, vehicle)
    wrench = jnp.concatenate([jnp.atleast_1d(cmd.thrust), moments])
    return ControlOutput(
        state=state,
        wrench=wrench,
        status=jnp.int32(int(Status.OK)),
        euler_des=R_to_euler_zyx(cmd.R_c),
    )


def linearise(axis: str, gains: Mapping[str, float], vehicle: VehicleParams) -> AxisPID:
    """Hover linearisation on ``axis``.

    ``K_P = kR / I``, ``K_D = kw / I`` (3.79); position ``kx / m``, ``kv / m`` (3.73). The gains are
    in N m/rad and N/m, hence the vehicle.
    """
    if vehicle is None:
        raise ControllerError("the geometric law's linearisation needs a vehicle (mass, inertia)")
    kp_name, kd_name = GEOMETRIC_PAIRS[axis]
    if axis in ("x", "y", "z"):
        scale = float(vehicle.mass)
    else:
        scale = float(vehicle.inertia[("roll", "pitch", "yaw").index(axis)])
    return AxisPID(kp=float(gains[kp_name]) / scale, kd=float(gains[kd_name]) / scale)


CONTROLLER = Controller(
    name="geometric",
    description="Geometric tracking control on SO(3) (thesis 3.6, Lee et al. 2010), no singularity",
    gains_type=GeometricGains,
    gains_source="Table 3.7 (position), Table 3.8 (attitude), Psi_max = 20",
    init=init,
    update=update,
    label="geometric",
    colour="#d62728",
    tables={"attitude": "Table 3.8", "position": "Table 3.7"},
    linearise=linearise,
    tunable=geometric_tunable(),
)
