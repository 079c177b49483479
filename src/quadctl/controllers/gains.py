"""Gain sets of every controller, their thesis presets, and gains files (TOML).

A gains file is TOML with an optional ``controller`` name and a ``[gains]`` table whose
keys are the field names below; keys it leaves out keep the preset's value::

    controller = "backstepping"
    [gains]
    a1 = 6.271
    a2 = 6.271

Gains are pytrees of float leaves, so a batch of gain sets can be ``vmap``-ed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, Field, StringConstraints, create_model

from quadctl.core.errors import QuadctlError
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.schema import FileModel, ShortText, quote, read_toml, validate
from quadctl.runtime.outdir import atomic_write_text


class GainsError(QuadctlError):
    """A gain set or gains file is invalid; the message names the gain."""


def _f(x: float, may_be_zero: bool = False) -> Any:
    """Return a gain field of default ``x``; ``may_be_zero`` for gains that 0 switches off."""
    return dataclasses.field(
        default_factory=lambda: np.float64(x), metadata={MAY_BE_ZERO: True} if may_be_zero else {}
    )


MAY_BE_ZERO = "may_be_zero"
"""Field metadata key of a gain that may be zero (an integral action or a switch, 0 = off);
every other gain must be strictly positive. A plugin's gains type sets it the same way:
``dataclasses.field(default=..., metadata={MAY_BE_ZERO: True})``."""


def _may_be_zero(f: dataclasses.Field) -> bool:
    return bool(f.metadata.get(MAY_BE_ZERO, False))


TABLE_3_3 = {"a7": 6.983, "a8": 0.010, "a9": 0.014, "a10": 7.88, "a11": 0.014, "a12": 7.88}
"""Position-loop Lyapunov parameters of thesis Table 3.3 [1/s] (a7, a8 z; a9, a10 x; a11, a12 y),
the preset of every backstepping law's position loop."""


@pytree_dataclass
class BacksteppingGains:
    """Backstepping (thesis 3.2): Lyapunov parameters alpha_1..alpha_12 [1/s].

    Attitude (Table 3.2): a1, a2 roll; a3, a4 pitch; a5, a6 yaw.
    Position (Table 3.3): a7, a8 z; a9, a10 x; a11, a12 y.
    """

    a1: Any = _f(6.271)  # Table 3.2
    a2: Any = _f(6.271)
    a3: Any = _f(6.271)
    a4: Any = _f(6.271)
    a5: Any = _f(5.716)
    a6: Any = _f(5.716)
    a7: Any = _f(TABLE_3_3["a7"])  # Table 3.3
    a8: Any = _f(TABLE_3_3["a8"])
    a9: Any = _f(TABLE_3_3["a9"])
    a10: Any = _f(TABLE_3_3["a10"])
    a11: Any = _f(TABLE_3_3["a11"])
    a12: Any = _f(TABLE_3_3["a12"])
    tilt_max: Any = _f(math.radians(60.0))
    """Largest roll/pitch set-point the position loop may command [rad]."""


@pytree_dataclass
class IntegralBacksteppingGains:
    """Integral backstepping (thesis 3.4): alpha_i [1/s] and lambda [1/s^2].

    Attitude (Table 3.5): a1, a2, lam_phi roll; a3, a4, lam_theta pitch; a5, a6, lam_psi yaw.
    Position: a7..a12 as backstepping (Table 3.3), with optional integral action
    lam_x, lam_y, lam_z (0 disables it; the thesis has none).
    The integrators' limits are derived from the vehicle's authority
    (:mod:`quadctl.controllers.integrators`); ``xi_max`` [rad s] and ``xi_pos_max`` [m s]
    are optional caps on top (0: none).
    """

    a1: Any = _f(7.3033)  # Table 3.5
    a2: Any = _f(7.3007)
    lam_phi: Any = _f(0.010)
    a3: Any = _f(7.3033)
    a4: Any = _f(7.3007)
    lam_theta: Any = _f(0.010)
    a5: Any = _f(2.0960)
    a6: Any = _f(6.3184)
    lam_psi: Any = _f(20.613)
    a7: Any = _f(TABLE_3_3["a7"])  # Table 3.3
    a8: Any = _f(TABLE_3_3["a8"])
    a9: Any = _f(TABLE_3_3["a9"])
    a10: Any = _f(TABLE_3_3["a10"])
    a11: Any = _f(TABLE_3_3["a11"])
    a12: Any = _f(TABLE_3_3["a12"])
    lam_x: Any = _f(0.0, may_be_zero=True)
    lam_y: Any = _f(0.0, may_be_zero=True)
    lam_z: Any = _f(0.0, may_be_zero=True)
    xi_max: Any = _f(0.0, may_be_zero=True)
    """Optional cap of each attitude integrator [rad s] on top of the limit derived from the
    moment authority (:mod:`quadctl.controllers.integrators`); 0: the derived limit alone."""
    xi_pos_max: Any = _f(0.0, may_be_zero=True)
    """Optional cap of each position integrator [m s] on top of the limit derived from the
    acceleration authority; 0: the derived limit alone."""
    tilt_max: Any = _f(math.radians(60.0))


@pytree_dataclass
class CoupledIntegralBacksteppingGains:
    """Coupled integral backstepping, "second formulation" (thesis 3.5), Table 3.6."""

    a1: Any = _f(7.0)  # Table 3.6
    a2: Any = _f(12.0)
    lam_phi: Any = _f(8.0)
    a3: Any = _f(7.0)
    a4: Any = _f(12.0)
    lam_theta: Any = _f(8.0)
    a5: Any = _f(10.0)
    a6: Any = _f(13.0)
    lam_psi: Any = _f(5.0)
    a7: Any = _f(TABLE_3_3["a7"])  # position loop: Table 3.3
    a8: Any = _f(TABLE_3_3["a8"])
    a9: Any = _f(TABLE_3_3["a9"])
    a10: Any = _f(TABLE_3_3["a10"])
    a11: Any = _f(TABLE_3_3["a11"])
    a12: Any = _f(TABLE_3_3["a12"])
    lam_x: Any = _f(0.0, may_be_zero=True)
    lam_y: Any = _f(0.0, may_be_zero=True)
    lam_z: Any = _f(0.0, may_be_zero=True)
    xi_max: Any = _f(0.0, may_be_zero=True)  # caps on the derived limits (0: none)
    xi_pos_max: Any = _f(0.0, may_be_zero=True)
    tilt_max: Any = _f(math.radians(60.0))
    theta_max: Any = _f(math.radians(85.0))
    """|theta| beyond which the law reports the Euler singularity [rad]."""


@pytree_dataclass
class GeometricGains:
    """Geometric control on SO(3) (thesis 3.6): Tables 3.7 and 3.8, Psi_max = 20.

    The attitude error defaults to the large-angle one (``attitude_error = 1``); the thesis's
    own is ``attitude_error = 0``.
    """

    kx: Any = _f(3.0)  # Table 3.7 [N/m]
    ky: Any = _f(3.0)
    kz: Any = _f(3.0)
    kvx: Any = _f(2.0)  # [N s/m]
    kvy: Any = _f(2.0)
    kvz: Any = _f(2.0)
    kR1: Any = _f(1.0)  # Table 3.8 [N m/rad]
    kR2: Any = _f(1.0)
    kR3: Any = _f(1.0)
    kw1: Any = _f(0.1)  # [N m s/rad]
    kw2: Any = _f(0.1)
    kw3: Any = _f(0.1)
    psi_max: Any = _f(20.0)
    """Psi_max of the thrust scaling c(Psi) (thesis 3.6)."""
    thrust_mode: Any = _f(0.0, may_be_zero=True)
    """Thrust law: 0 the thesis's f = c(Psi) ||A|| (3.73); 1 the projection f = -A . R e3
    of Lee et al. (2010). A float so that gain sets stay pytrees of numbers."""
    attitude_error: Any = _f(1.0, may_be_zero=True)
    """Attitude error: 1 (the default) the large-angle form of Lee (2012),
    e_R / sqrt(1 + tr(R_c^T R)), which recovers from near-inverted upsets (Lee 2010's
    178 deg example from 20 m); 0 the thesis's/Lee 2010 e_R (3.72), whose restoring moment
    vanishes near 180 deg and which, with Table 3.8 behind the motor lag, leaves the yaw
    loop unstable on flyart. Near zero the large-angle e_R is half the thesis's: the same
    loop needs twice the K_R."""
    feedforward: Any = _f(0.0, may_be_zero=True)
    """Acceleration behind ``Omega_c``, ``dOmega_c/dt``: 0 the drag-free model prediction
    ``g e3 - (f/m) R e3`` (the thesis's D_f); 1 the acceleration the law commands, the
    reference's (disturbance-consistent: under a constant force the vehicle rests while the
    model predicts an acceleration, which turns the commanded frame and softens the law to
    1.2-1.4 F/k_x; with 1 the steady offset is F/k_x, 0 with integral action)."""
    damping_compensation: Any = _f(0.0, may_be_zero=True)
    """Rotor-damping compensation: 0 the law as printed in (3.79), whose model (3.65) has no
    damping; 1 adds ``- D_stab Omega`` to the moment (cancels the rotor damping (2.40), as
    the Euler laws' printed laws do). Off by default: through the lagged, delayed
    actuators that term destabilises the figure-8 at 0.5 rad/s."""


@pytree_dataclass
class GeometricPIDGains(GeometricGains):
    """Geometric PID on SE(3) (Goodarzi, Lee & Leok 2013).

    The geometric gains (Tables 3.7, 3.8) plus integral terms ``e_i = int (e_v + c1 e_x) dt``
    (position) and ``e_I = int (e_Omega + c2 e_R) dt`` (attitude), each limited from the
    vehicle's authority with conditional integration (anti-windup).

    Defaults (an assumption, not from the thesis): per axis the position loop becomes
    ``m s^3 + k_v s^2 + (k_x + k_i) s + k_i c1``, Routh-stable with margin for k_i c1 = 3
    against k_v (k_x + k_i) = 10; the attitude term adds 5 % stiffness (a larger k_I,
    0.1-0.2, speeds up the rejection of a moment but leaves cm-level offsets in wind behind
    the law's drag-free acceleration prediction), and
    ``c2 = 2`` keeps the Lyapunov function of Goodarzi et al. decreasing
    (``c2 < 4 k_R k_Omega / (k_Omega^2 + 4 k_R lambda_max(J))`` on flyart).
    """

    ki_x: Any = _f(2.0, may_be_zero=True)  # [N/(m s)] position integral gain k_i (x, y, z)
    ki_y: Any = _f(2.0, may_be_zero=True)
    ki_z: Any = _f(2.0, may_be_zero=True)
    c1: Any = _f(1.5)  # [1/s] e_i = int (e_v + c1 e_x)
    ki_R: Any = _f(0.05, may_be_zero=True)  # [N m/(rad s)] attitude integral gain k_I
    c2: Any = _f(2.0)  # [1/s] e_I = int (e_Omega + c2 e_R)
    ei_max: Any = _f(0.0, may_be_zero=True)
    """Optional cap of each position integrator [m] on top of the limit derived from the
    force authority (:mod:`quadctl.controllers.integrators`); 0: the derived limit alone."""
    eI_max: Any = _f(0.0, may_be_zero=True)
    """Optional cap of each attitude integrator [rad] on top of the limit derived from the
    moment authority; 0: the derived limit alone."""


@pytree_dataclass
class PIDGains:
    """Cascaded PID on the linearised model (the lab's linear baseline, docs/design.md, section 4).

    Gains are per unit inertia (attitude) and per unit mass (position): the moment is
    ``I (ki xi + kp e + kd de/dt)`` and the acceleration command ``acc_d + ki xi + kp e +
    kd de/dt``. Attitude: the hover linearisation of the backstepping preset (Table 3.2,
    the PD (3.44)): kp = 1 + a1 a2, kd = a1 + a2 + (dL/dp)/Ixx, the last term because the
    PID leaves the rotor damping (2.40) in the plant where backstepping cancels it (0 for
    yaw), plus a small integral ki = 0.05 kp. Position: crossovers placed well below the
    attitude loop's bandwidth. The design and its measured margins: docs/controllers.md
    (``quadctl analyze --controller pid --delay 0.01`` regenerates the position ones).
    """

    kp_phi: Any = _f(1.0 + 6.271 * 6.271)  # [1/s^2] = 1 + a1 a2 (Table 3.2)
    kd_phi: Any = _f(6.271 + 6.271 - 3.0435)  # [1/s] = a1 + a2 + (dL/dp)/Ixx (flyart)
    ki_phi: Any = _f(0.05 * (1.0 + 6.271 * 6.271), may_be_zero=True)  # [1/s^3]
    kp_theta: Any = _f(1.0 + 6.271 * 6.271)
    kd_theta: Any = _f(6.271 + 6.271 - 3.0435)
    ki_theta: Any = _f(0.05 * (1.0 + 6.271 * 6.271), may_be_zero=True)
    kp_psi: Any = _f(1.0 + 5.716 * 5.716)
    kd_psi: Any = _f(5.716 + 5.716)  # dN/dr = 0
    ki_psi: Any = _f(0.05 * (1.0 + 5.716 * 5.716), may_be_zero=True)
    kp_x: Any = _f(1.0)  # [1/s^2]
    kd_x: Any = _f(1.5)  # [1/s]
    ki_x: Any = _f(0.15, may_be_zero=True)  # [1/s^3]
    kp_y: Any = _f(1.0)
    kd_y: Any = _f(1.5)
    ki_y: Any = _f(0.15, may_be_zero=True)
    kp_z: Any = _f(4.0)
    kd_z: Any = _f(4.0)
    ki_z: Any = _f(1.0, may_be_zero=True)
    xi_max: Any = _f(0.0, may_be_zero=True)
    """Optional cap of each attitude integrator [rad s] on top of the limit derived from the
    moment authority (:mod:`quadctl.controllers.integrators`); 0: the derived limit alone."""
    xi_pos_max: Any = _f(0.0, may_be_zero=True)
    """Optional cap of each position integrator [m s] on top of the limit derived from the
    acceleration authority; 0: the derived limit alone."""
    tilt_max: Any = _f(math.radians(35.0))
    """Largest roll/pitch set-point [rad]; the small-angle mapping is meant for small tilt."""


def gains_to_dict(gains: Any) -> dict[str, float]:
    """Field name -> float of a gain set.

    Parameters
    ----------
    gains
        A gain set (a pytree dataclass of float leaves).

    Returns
    -------
    dict
        Gain name -> value.
    """
    return {f.name: float(getattr(gains, f.name)) for f in dataclasses.fields(gains)}


def validate_gains(gains: Any, source: str = "gains") -> Any:
    """Check that every gain is a finite number, positive where the law needs it.

    Works on one gain set and on a batch (leaves with a leading batch axis): every member
    of the batch is checked.
    """
    for f in dataclasses.fields(gains):
        name = f.name
        v = np.asarray(getattr(gains, name), dtype=float)
        bad = ~np.isfinite(v)
        if bad.any():
            raise GainsError(
                f"{source}: gain '{name}' must be finite, got {quote(float(v[bad].flat[0]))}"
            )
        zero_ok = _may_be_zero(f)
        low = (v < 0.0) | ((v == 0.0) & (not zero_ok))
        if low.any():
            rule = "positive or zero" if zero_ok else "positive"
            raise GainsError(f"{source}: gain '{name}' must be {rule}, got {float(v[low].flat[0])}")
        if (np.abs(v) > GAIN_LIMIT).any():
            raise GainsError(f"{source}: gain '{name}' must be at most {GAIN_LIMIT:g}")
    return gains


GAIN_LIMIT = 1e6
"""Largest magnitude of any gain (all presets are below 100)."""


@functools.lru_cache(maxsize=None)
def gains_schema(gains_type: type) -> type[BaseModel]:
    """Return the pydantic schema of a table of ``gains_type``'s gains (each key optional).

    Each gain is a finite number in ``[0, GAIN_LIMIT]``; those without the
    :data:`MAY_BE_ZERO` field metadata must be strictly positive.
    """
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(gains_type):
        lo = {"ge": 0.0} if _may_be_zero(f) else {"gt": 0.0}
        typ = Annotated[float, Field(le=GAIN_LIMIT, allow_inf_nan=False, strict=True, **lo)]
        fields[f.name] = (typ | None, None)
    return create_model(f"{gains_type.__name__}Table", __base__=FileModel, **fields)


class GainsFile(FileModel):
    """Schema of a gains file: the gains table is checked against the controller's schema."""

    controller: Annotated[str, StringConstraints(max_length=64)] | None = None
    source: ShortText = ""
    notes: ShortText = ""
    gains: dict[str, Any]


def gains_from_dict(gains_type: type, d: Any, source: str = "gains") -> Any:
    """Build a gain set from a {name: value} table over the preset defaults.

    Raises
    ------
    GainsError
        On a key that is not a gain of ``gains_type``, a non-numeric, non-finite,
        negative (zero where the law divides by it) or huge value; the message names
        ``source``, the gain and the rule.
    """
    table = validate(gains_schema(gains_type), d, source, GainsError)
    vals = {k: np.float64(v) for k, v in table.model_dump(exclude_none=True).items()}
    return validate_gains(gains_type(**vals), source)


def load_gains(controller: str, path: str | Path) -> Any:
    """Read a gains file for the registered ``controller``; keys it omits keep its preset.

    The gains type is the controller record's (:func:`quadctl.controllers.get_controller`),
    so a plugin controller reads gains files as the shipped ones do.

    Parameters
    ----------
    controller
        Registry name of the controller.
    path
        The gains file (TOML).

    Returns
    -------
    Any
        A gain set of the controller's gains type.

    Raises
    ------
    GainsError
        If the file is missing, unreadable or malformed, names another controller, or holds
        an unknown, non-numeric, NaN or non-positive gain.
    ControllerError
        If no controller is registered as ``controller``.
    """
    from quadctl.controllers import get_controller

    gains_type = get_controller(controller).gains_type  # the record's: plugins' too
    doc, src = read_toml(path, GainsError, "gains")
    m = validate(GainsFile, doc, src, GainsError)
    if m.controller is not None and m.controller != controller:
        raise GainsError(
            f"{src}: gains are for controller {quote(m.controller)}, not '{controller}'"
        )
    return gains_from_dict(gains_type, m.gains, f"{src} [gains]")


def write_gains(
    path: str | Path,
    controller: str,
    gains: dict[str, float],
    source: str,
    header: list[str] | None = None,
) -> None:
    """Write a gains file that :func:`load_gains` (and ``quadctl simulate --gains``) reads.

    ``header`` lines become TOML comments at the top (how the gains were made).
    """
    lines = [f"# {h}".rstrip() for h in header or []]
    lines += [f'controller = "{controller}"', f'source = "{source}"', "", "[gains]"]
    lines += [f"{k} = {float(v)!r}" for k, v in gains.items()]
    atomic_write_text(Path(path), "\n".join(lines) + "\n")  # never through a planted link
