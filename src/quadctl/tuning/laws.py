"""Linearisations of the control laws as per-axis 2-DOF PID gains (docs/design.md, section 4).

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

(per unit inertia or mass; a1, a2 stand for the axis's pair, e.g. a3, a4 on pitch).  The
thesis prints the sign typos ``K_P = 1 - a1^2`` (from (3.43)) and ``K_P = 1 + lam - a1 a2``
in (3.56); :func:`backstepping_pd_as_printed` and :func:`integral_backstepping_pid_as_printed`
reproduce them so the tests can show that they destabilise the loop.

The coupled integral backstepping (3.5) linearises at hover (``E = I``, ``W = I``) to the
same PID as integral backstepping.  The position integral actions ``lam_x/y/z`` of the
integral-backstepping gain sets (not in the thesis; 0 by default) are linearised the same
way as the attitude ones (``K_I = lam a_even``, ``K_P = 1 + lam + a_odd a_even``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from quadctl.tuning.errors import TuningError
from quadctl.tuning.loops import ATTITUDE_AXES, POSITION_AXES, PIDGains

if TYPE_CHECKING:
    from quadctl.vehicle import VehicleParams


def backstepping_pd(a_odd: float, a_even: float) -> PIDGains:
    """PD of the backstepping law: ``K_P = 1 + a1 a2``, ``K_D = a1 + a2`` [1/s^2, 1/s] (3.44)."""
    return PIDGains(kp=1.0 + a_odd * a_even, kd=a_odd + a_even)  # (3.44), corrected sign


def backstepping_pd_as_printed(a_odd: float, a_even: float) -> PIDGains:
    """Reproduce the sign typo of (3.43): ``K_P = 1 - a1^2``, ``K_D = a1 + a2`` (unstable)."""
    return PIDGains(kp=1.0 - a_odd**2, kd=a_odd + a_even)  # (3.43) as printed


def integral_backstepping_pid(a_odd: float, a_even: float, lam: float) -> PIDGains:
    """PID of integral backstepping: ``K_I = lam a2``, ``K_P = 1 + lam + a1 a2``, ``K_D = a1 + a2``.

    Units: a1, a2 [1/s], lam [1/s^2]; gains per unit inertia [1/s^3, 1/s^2, 1/s].
    """
    return PIDGains(kp=1.0 + lam + a_odd * a_even, kd=a_odd + a_even, ki=lam * a_even)  # (3.56)


def integral_backstepping_pid_as_printed(a_odd: float, a_even: float, lam: float) -> PIDGains:
    """Reproduce the sign typo of (3.56): ``K_P = 1 + lam - a1 a2`` (unstable)."""
    return PIDGains(kp=1.0 + lam - a_odd * a_even, kd=a_odd + a_even, ki=lam * a_even)


TUNABLE = {
    "backstepping": {
        "roll": ("a1", "a2"),
        "pitch": ("a3", "a4"),
        "yaw": ("a5", "a6"),
        "z": ("a7", "a8"),
        "x": ("a9", "a10"),
        "y": ("a11", "a12"),
    },
    "integral-backstepping": {
        "roll": ("a1", "a2", "lam_phi"),
        "pitch": ("a3", "a4", "lam_theta"),
        "yaw": ("a5", "a6", "lam_psi"),
        "z": ("a7", "a8"),
        "x": ("a9", "a10"),
        "y": ("a11", "a12"),
    },
}
"""Gains tuned per axis (the names of quadctl.controllers.gains), Tables 3.2, 3.3, 3.5."""

TUNABLE["coupled-integral-backstepping"] = TUNABLE["integral-backstepping"]

_POS_LAM = {"z": "lam_z", "x": "lam_x", "y": "lam_y"}
_GEOM = {
    "roll": ("kR1", "kw1", 0),
    "pitch": ("kR2", "kw2", 1),
    "yaw": ("kR3", "kw3", 2),
    "x": ("kx", "kvx", None),
    "y": ("ky", "kvy", None),
    "z": ("kz", "kvz", None),
}

CONTROLLERS = (
    "backstepping",
    "integral-backstepping",
    "coupled-integral-backstepping",
    "geometric",
)


def structure_of(controller: str, axis: str) -> tuple[str, ...]:
    """Return the tunable gain names of ``controller`` on ``axis`` (TuningError if none)."""
    if controller not in TUNABLE:
        raise TuningError(
            f"controller '{controller}' has no structured tuning; "
            f"tunable: {sorted(set(TUNABLE) - {'coupled-integral-backstepping'})}"
        )
    if axis not in TUNABLE[controller]:
        raise TuningError(f"unknown axis '{axis}'; use one of {ATTITUDE_AXES + POSITION_AXES}")
    return TUNABLE[controller][axis]


def pid_from_params(controller: str, axis: str, params: dict[str, float]) -> PIDGains:
    """Per-axis PID gains of the tunable structure from its parameters (by name)."""
    names = structure_of(controller, axis)
    vals = [float(params[n]) for n in names]
    if len(vals) == 3:
        return integral_backstepping_pid(*vals)
    if controller != "backstepping" and axis in _POS_LAM and params.get(_POS_LAM[axis], 0.0) > 0:
        return integral_backstepping_pid(vals[0], vals[1], float(params[_POS_LAM[axis]]))
    return backstepping_pd(*vals)


def axis_pid(
    controller: str, axis: str, gains: dict[str, float], vehicle: VehicleParams | None = None
) -> PIDGains:
    """Linearised per-axis PID of any controller's gain set (``gains_to_dict`` form).

    Parameters
    ----------
    controller
        One of :data:`CONTROLLERS`.
    axis
        ``roll``, ``pitch``, ``yaw``, ``x``, ``y`` or ``z``.
    gains
        Gain name -> value, as :func:`quadctl.controllers.gains.gains_to_dict` returns.
    vehicle
        :class:`quadctl.vehicle.VehicleParams`; needed by the geometric law only (its gains
        are in N m/rad and N/m, so K_P = kR/I, kx/m).
    """
    if axis not in ATTITUDE_AXES + POSITION_AXES:
        raise TuningError(f"unknown axis '{axis}'; use one of {ATTITUDE_AXES + POSITION_AXES}")
    if controller == "geometric":
        if vehicle is None:
            raise TuningError("the geometric law's linearisation needs a vehicle (mass, inertia)")
        kp_name, kd_name, idx = _GEOM[axis]
        scale = float(vehicle.mass) if idx is None else float(vehicle.inertia[idx])
        return PIDGains(kp=gains[kp_name] / scale, kd=gains[kd_name] / scale)  # (3.73), (3.79)
    if controller not in TUNABLE:
        raise TuningError(f"unknown controller '{controller}'; use one of {list(CONTROLLERS)}")
    return pid_from_params(controller, axis, gains)
