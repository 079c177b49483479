"""Hover linearisations of the control laws as per-axis 2-DOF PID gains (thesis 3.3).

With the reference derivatives set to zero (as the thesis does in 3.3) every law acts on
the error proportionally (and integrally) and on the measured rate derivatively:

=============================  ===================  ==================  =============
law                            K_P                  K_D                 K_I
=============================  ===================  ==================  =============
backstepping (3.44)            1 + a1 a2            a1 + a2             0
integral backstepping (3.56)   1 + lam + a1 a2      a1 + a2             lam a2
geometric, attitude (3.79)     kR / I               kw / I              0
geometric, position (3.73)     kx / m               kv / m              0
=============================  ===================  ==================  =============

(per unit inertia or mass; a1, a2 stand for the axis's pair, e.g. a3, a4 on pitch). A law
whose record has no ``linearise`` is linearised by :func:`jacobian_pid`: ``jax.jacfwd`` of
its ``update`` at hover trim.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from quadctl.controllers.axes import AXES, AxisPID, TunableGain
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import euler_zyx_to_quat_wxyz
from quadctl.core.signals import ControlOutput, Measurement, Reference

if TYPE_CHECKING:
    from quadctl.vehicle import VehicleParams


class Law(Protocol):
    """What :func:`jacobian_pid` needs of a controller record (``quadctl.Controller``)."""

    gains_type: type
    """Pytree dataclass of its gains."""
    init: Callable[[Any, Any], Any]
    """``init(gains, vehicle) -> state``."""
    update: Callable[..., ControlOutput]
    """``update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only) -> ControlOutput``."""


LYAPUNOV_PAIRS = {
    "roll": ("a1", "a2"),
    "pitch": ("a3", "a4"),
    "yaw": ("a5", "a6"),
    "z": ("a7", "a8"),
    "x": ("a9", "a10"),
    "y": ("a11", "a12"),
}
"""The Lyapunov parameters of each axis in the backstepping family (Tables 3.2, 3.3, 3.5)."""

INTEGRAL_GAIN = {
    "roll": "lam_phi",
    "pitch": "lam_theta",
    "yaw": "lam_psi",
    "x": "lam_x",
    "y": "lam_y",
    "z": "lam_z",
}
"""The integral gain lambda of each axis in the integral-backstepping family."""


def lyapunov_tunable(integral: bool) -> dict[str, tuple[TunableGain, ...]]:
    """Return the tunable gains of the backstepping family per axis (Tables 3.2, 3.3, 3.5).

    Each axis has its pair of Lyapunov parameters [1/s]; with ``integral`` the attitude axes
    also their lambda [1/s^2] (the position lambdas stay 0, as in the thesis).
    """
    out: dict[str, tuple[TunableGain, ...]] = {}
    for axis in AXES:
        gains = tuple(TunableGain(n, "1/s") for n in LYAPUNOV_PAIRS[axis])
        if integral and axis in ("roll", "pitch", "yaw"):
            gains += (TunableGain(INTEGRAL_GAIN[axis], "1/s^2"),)
        out[axis] = gains
    return out


GEOMETRIC_PAIRS = {
    "roll": ("kR1", "kw1"),
    "pitch": ("kR2", "kw2"),
    "yaw": ("kR3", "kw3"),
    "x": ("kx", "kvx"),
    "y": ("ky", "kvy"),
    "z": ("kz", "kvz"),
}
"""The geometric law's (stiffness, damping) gains of each axis (Tables 3.7, 3.8)."""


def geometric_tunable(integral: bool = False) -> dict[str, tuple[TunableGain, ...]]:
    """Return the tunable gains of the geometric laws per axis (K_R, K_Omega; K_x, K_v).

    Bounds: K_R in [1e-3, 10] N m/rad, K_Omega in [1e-4, 1] N m s/rad, K_x in [0.01, 100]
    N/m and K_v in [0.01, 100] N s/m (Tables 3.7, 3.8 lie inside). With ``integral`` (the
    geometric PID) each position axis also tunes its integral gain k_i in [1e-3, 100]
    N/(m s); the attitude integral k_I and c1, c2 are shared by the axes and stay.
    """
    out: dict[str, tuple[TunableGain, ...]] = {}
    for axis, (k, kd) in GEOMETRIC_PAIRS.items():
        if axis in ("roll", "pitch", "yaw"):
            out[axis] = (
                TunableGain(k, "N m/rad", 1e-3, 10.0),
                TunableGain(kd, "N m s/rad", 1e-4, 1.0),
            )
        else:
            out[axis] = (TunableGain(k, "N/m", 0.01, 100.0), TunableGain(kd, "N s/m", 0.01, 100.0))
            if integral:
                out[axis] += (TunableGain(f"ki_{axis}", "N/(m s)", 1e-3, 100.0),)
    return out


PID_SUFFIX = {"roll": "phi", "pitch": "theta", "yaw": "psi", "x": "x", "y": "y", "z": "z"}
"""The suffix of each axis's gains in the linear baseline (``kp_phi``, ``kd_phi``, ...)."""


def pid_tunable() -> dict[str, tuple[TunableGain, ...]]:
    """Return the tunable gains of the cascaded PID per axis (kp, kd, ki per unit inertia/mass).

    Bounds: kp in [0.01, 1000] 1/s^2, kd in [0.01, 100] 1/s, ki in [1e-3, 1000] 1/s^3.
    """
    return {
        axis: (
            TunableGain(f"kp_{sfx}", "1/s^2", 0.01, 1000.0),
            TunableGain(f"kd_{sfx}", "1/s", 0.01, 100.0),
            TunableGain(f"ki_{sfx}", "1/s^3", 1e-3, 1000.0),
        )
        for axis, sfx in PID_SUFFIX.items()
    }


def backstepping_pd(a_odd: float, a_even: float) -> AxisPID:
    """PD of the backstepping law: ``K_P = 1 + a1 a2``, ``K_D = a1 + a2`` [1/s^2, 1/s] (3.44)."""
    return AxisPID(kp=1.0 + a_odd * a_even, kd=a_odd + a_even)  # (3.44), corrected sign


def integral_backstepping_pid(a_odd: float, a_even: float, lam: float) -> AxisPID:
    """PID of integral backstepping: ``K_I = lam a2``, ``K_P = 1 + lam + a1 a2``, ``K_D = a1 + a2``.

    Units: a1, a2 [1/s], lam [1/s^2]; gains per unit inertia [1/s^3, 1/s^2, 1/s].
    """
    return AxisPID(kp=1.0 + lam + a_odd * a_even, kd=a_odd + a_even, ki=lam * a_even)  # (3.56)


def linearise_backstepping(
    axis: str, gains: Mapping[str, float], vehicle: VehicleParams | None
) -> AxisPID:
    """Hover linearisation of the backstepping law on ``axis`` (3.44)."""
    del vehicle
    a_odd, a_even = (float(gains[n]) for n in LYAPUNOV_PAIRS[axis])
    return backstepping_pd(a_odd, a_even)


def linearise_integral_backstepping(
    axis: str, gains: Mapping[str, float], vehicle: VehicleParams | None
) -> AxisPID:
    """Hover linearisation of (coupled) integral backstepping on ``axis`` (3.56).

    The coupled law (3.5) linearises at hover (``E = I``, ``W = I``) to the same PID. The
    position integral actions ``lam_x/y/z`` (not in the thesis; 0 by default) linearise the
    same way as the attitude ones; with lam = 0 the position axes are the PD (3.44).
    """
    del vehicle
    a_odd, a_even = (float(gains[n]) for n in LYAPUNOV_PAIRS[axis])
    lam = float(gains.get(INTEGRAL_GAIN[axis], 0.0))
    if axis in ("x", "y", "z") and lam <= 0.0:
        return backstepping_pd(a_odd, a_even)
    return integral_backstepping_pid(a_odd, a_even, lam)


def _inertia_or_mass(axis: str, vehicle: VehicleParams | None) -> float:
    from quadctl.core.errors import QuadctlError

    if vehicle is None:
        raise QuadctlError(f"the linearisation of the {axis} axis needs a vehicle (mass, inertia)")
    if axis in ("x", "y", "z"):
        return float(vehicle.mass)
    return float(vehicle.inertia[("roll", "pitch", "yaw").index(axis)])


def jacobian_pid(
    controller: Law,
    axis: str,
    gains: Mapping[str, float],
    vehicle: VehicleParams,
    dt: float = 1e-3,
) -> AxisPID:
    """Per-axis PID of any law from ``jax.jacfwd`` of its ``update`` at hover trim.

    The vehicle hovers level at 2 m altitude, at rest, on a hover reference. With ``x`` the
    measured deviation (position, velocity, Euler angles, body rates) and ``xi`` the
    controller state, ``W = update(x, xi)`` is differentiated once:

    - attitude axis i: ``kp = -dW_i/d eta_i / I_i``, ``kd = -dW_i/d omega_i / I_i -
      D_i / I_i``, the last term the rotor damping (2.40) of the plant, which the linear
      loops of :mod:`quadctl.tuning` fold into the law (their plant has none);
    - z: ``kp = dT/dz / m``, ``kd = dT/dv_z / m`` (thrust along -z_B, NED);
    - x, y: through the tilt set-point the law returns, ``acc_x = -g theta_d``,
      ``acc_y = g phi_d`` (small angles, yaw 0);
    - integral gains from the state: ``ki = -(dW/dxi)(dxi_next/dx) / (dt I)``, i.e. the
      integrator's growth per step seen through the output.

    Parameters
    ----------
    controller
        The controller record.
    axis
        One of :data:`quadctl.controllers.axes.AXES`.
    gains
        Gain name -> value over the gains type's fields.
    vehicle
        :class:`quadctl.vehicle.VehicleParams` (mass and inertia normalise the gains).
    dt
        Control period [s] passed to ``update``.
    """
    if axis not in AXES:
        raise ValueError(f"unknown axis '{axis}'")
    g = controller.gains_type(**{k: np.float64(v) for k, v in gains.items()})
    dw_dx, de_dx, dw_int, de_int = _trim_jacobians(controller, float(dt))(g, vehicle)
    scale = _inertia_or_mass(axis, vehicle)
    if axis in ("roll", "pitch", "yaw"):
        i = ("roll", "pitch", "yaw").index(axis)
        row = 1 + i
        damping = float(vehicle.damping[i])  # dL/dp, dM/dq, dN/dr [N m s] (2.40)
        return AxisPID(
            kp=float(-dw_dx[row, 6 + i] / scale),
            kd=float((-dw_dx[row, 9 + i] - damping) / scale),
            ki=float(-dw_int[row, 6 + i] / scale),
        )
    if axis == "z":
        return AxisPID(
            kp=float(dw_dx[0, 2] / scale),
            kd=float(dw_dx[0, 5] / scale),
            ki=float(dw_int[0, 2] / scale),
        )
    # x, y: acceleration command through the tilt set-point
    j = 0 if axis == "x" else 1
    angle, sign = (1, GRAVITY) if axis == "x" else (0, -GRAVITY)  # acc_x = -g theta_d
    return AxisPID(
        kp=float(sign * de_dx[angle, j]),
        kd=float(sign * de_dx[angle, 3 + j]),
        ki=float(sign * de_int[angle, j]),
    )


@functools.lru_cache(maxsize=32)
def _trim_jacobians(controller: Law, dt: float) -> Callable[..., tuple[jax.Array, ...]]:
    """Jitted ``(gains, vehicle) -> (dW/dx, d eta_d/dx, dW/dx via the state / dt, idem)``."""

    def jacobians(g: Any, vehicle: VehicleParams) -> tuple[jax.Array, ...]:
        pos0 = jnp.array([0.0, 0.0, -2.0])
        z3 = jnp.zeros(3)
        zero = jnp.zeros(())
        ref = Reference(
            pos_E=pos0, vel_E=z3, acc_E=z3, jerk_E=z3, snap_E=z3, yaw=zero, yaw_rate=zero,
            yaw_acc=zero, euler=z3, euler_rate=z3, euler_acc=z3,
        )  # fmt: skip
        flat0, unflatten = ravel_pytree(controller.init(g, vehicle))

        def step(x: jax.Array, xi: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
            meas = Measurement(
                pos_E=pos0 + x[0:3], vel_E=x[3:6], quat_wxyz=euler_zyx_to_quat_wxyz(x[6:9]),
                omega_B=x[9:12],
            )  # fmt: skip
            out = controller.update(
                zero, meas, ref, unflatten(xi), g, vehicle, dt=dt, attitude_only=False
            )
            return out.wrench, out.euler_des, ravel_pytree(out.state)[0]

        x0 = jnp.zeros(12)
        dw_dx, de_dx, dxi_dx = jax.jacfwd(step, argnums=0)(x0, flat0)
        if flat0.size == 0:
            return dw_dx, de_dx, jnp.zeros_like(dw_dx), jnp.zeros_like(de_dx)
        dw_dxi, de_dxi, _ = jax.jacfwd(step, argnums=1)(x0, flat0)
        return dw_dx, de_dx, dw_dxi @ dxi_dx / dt, de_dxi @ dxi_dx / dt

    return jax.jit(jacobians)
