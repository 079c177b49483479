"""``VehicleParams``: the vehicle as an immutable pytree, loaded from TOML.

Every derived quantity (K_T from C_T, hover rotor speed, the rotor damping derivatives
(2.40)-(2.42), the mixer (2.37) from the rotor geometry table) is computed here and only
here, as properties, so that they also work on traced (batched) parameters.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.core.precision import float64
from quadctl.core.conventions import AIR_DENSITY, GRAVITY, ROTOR_LAYOUT
from quadctl.core.errors import QuadctlError
from quadctl.core.pytree import pytree_dataclass, static_field


class VehicleError(QuadctlError):
    """A vehicle file or parameter set is invalid; the message names the field."""


@pytree_dataclass
class VehicleParams:
    """Physical parameters of an X quadrotor (SI units, body frame FRD)."""

    mass: Array
    """Mass m [kg], scalar."""
    arm_length: Array
    """Arm b [m], scalar: centre of gravity to rotor axis."""
    inertia: Array
    """Principal inertia diag(Ixx, Iyy, Izz) [kg m^2], shape (3,)."""
    K_T: Array
    """Rotor thrust coefficient [N s^2]: T_i = K_T Omega_i^2 (2.35)."""
    K_Q: Array
    """Rotor drag-torque coefficient [N m s^2]: Q_i = K_Q Omega_i^2 (2.35)."""
    prop_radius: Array
    """Propeller radius R [m]."""
    solidity: Array
    """Solidity sigma = A_b / A [-] (2.42)."""
    lift_slope: Array
    """Blade lift-curve slope C_L_alpha [1/rad]."""
    air_density: Array
    """Air density rho [kg/m^3]."""
    max_rotor_speed: Array
    """Largest rotor speed [rad/s]."""
    motor_gain: Array
    """Static gain of the motor model Omega/Th [rad/s per throttle unit] (4.1)."""
    motor_time_constant: Array
    """Motor time constant tau [s] (4.1)."""
    drag_linear: Array = dataclasses.field(default_factory=lambda: np.zeros(3))
    """Linear body drag per body axis [N s/m], (3,) (:mod:`quadctl.dynamics.aero`)."""
    drag_quadratic: Array = dataclasses.field(default_factory=lambda: np.zeros(3))
    """Quadratic body drag rho C_D A / 2 per body axis [N s^2/m^2], (3,)."""
    rotor_drag: Array = dataclasses.field(default_factory=lambda: np.zeros(3))
    """Rotor (induced) drag per body axis [N s/m per rad/s of summed rotor speed], (3,)."""
    name: str = static_field("custom")
    """Preset or file name (static)."""

    # ----- derived quantities (one place) -------------------------------------------------
    @property
    def weight(self) -> Array:
        """m g [N]."""
        return self.mass * GRAVITY

    @property
    def disc_area(self) -> Array:
        """Rotor disc area A = pi R^2 [m^2]."""
        return jnp.pi * self.prop_radius**2

    @property
    def thrust_coefficient(self) -> Array:
        """C_T = K_T / (rho A R^2) [-] (2.35)."""
        return self.K_T / (self.air_density * self.disc_area * self.prop_radius**2)

    @property
    def hover_rotor_speed(self) -> Array:
        """Omega_h [rad/s] with 4 K_T Omega_h^2 = m g."""
        return jnp.sqrt(self.weight / (4.0 * self.K_T))

    @property
    def max_throttle(self) -> Array:
        """Throttle upper limit Omega_max / motor_gain [-]; the lower limit is 0."""
        return self.max_rotor_speed / self.motor_gain

    @property
    def damping(self) -> Array:
        """Stability derivatives (dL/dp, dM/dq, dN/dr) [N m s] (2.39)-(2.42), at hover.

        ``dL/dp = dM/dq = -4 rho A R^2 Omega_h^2 (dC_T/dp) (b/sqrt 2)`` with
        ``dC_T/dp = (C_La / 8)(sigma / (R Omega_h))(b / sqrt 2)``, and ``dN/dr = 0``.
        Negative: the moment opposes the rate.
        """
        om = self.hover_rotor_speed
        lever = self.arm_length / math.sqrt(2.0)
        dct_dp = (self.lift_slope / 8.0) * (self.solidity / (self.prop_radius * om)) * lever  # (2.41)
        dl_dp = (
            -4.0 * self.air_density * self.disc_area * self.prop_radius**2 * om**2 * dct_dp * lever
        )  # (2.40)
        return jnp.stack([dl_dp, dl_dp, jnp.zeros_like(dl_dp)])

    @property
    def mixer(self) -> Array:
        """Mixer chi (4, 4) of (2.37): ``(T, L, M, N) = chi @ Omega^2``, built from ROTOR_LAYOUT.

        A rotor at (x, y, 0) in B with thrust K_T Omega^2 along -z_B gives the moment
        ``r x F = (-y T, x T, 0)``; its drag reaction is ``-spin K_Q Omega^2`` about z_B.
        """
        lever = self.arm_length / math.sqrt(2.0)
        rows = []
        for sx, sy, spin in ROTOR_LAYOUT:
            rows.append(
                jnp.stack(
                    [
                        self.K_T,
                        -(sy * lever) * self.K_T,
                        (sx * lever) * self.K_T,
                        -spin * self.K_Q,
                    ]
                )
            )
        return jnp.stack(rows, axis=1)

    @property
    def mixer_inv(self) -> Array:
        """chi^-1 (4, 4): ``Omega^2 = chi^-1 @ (T, L, M, N)``, in closed form."""
        lever = self.arm_length / math.sqrt(2.0)
        cols = []
        for sx, sy, spin in ROTOR_LAYOUT:
            cols.append(
                jnp.stack(
                    [
                        1.0 / (4.0 * self.K_T),
                        -sy / (4.0 * lever * self.K_T),
                        sx / (4.0 * lever * self.K_T),
                        -spin / (4.0 * self.K_Q),
                    ]
                )
            )
        return jnp.stack(cols, axis=0)


_FLOAT_FIELDS = (
    "mass",
    "arm_length",
    "prop_radius",
    "solidity",
    "lift_slope",
    "air_density",
    "max_rotor_speed",
    "motor_gain",
    "motor_time_constant",
    "torque_coefficient_KQ",
)
_DRAG_FIELDS = ("drag_linear", "drag_quadratic", "rotor_drag")
"""Optional per-axis drag coefficients (3 numbers >= 0 each); zero when absent."""
_ALLOWED = set(_FLOAT_FIELDS) | set(_DRAG_FIELDS) | {
    "name",
    "description",
    "inertia",
    "thrust_coefficient",
    "thrust_coefficient_KT",
}
_DEFAULTS = {"lift_slope": 2.0 * math.pi, "air_density": AIR_DENSITY, "solidity": 0.1}


def _number(d: dict[str, Any], key: str, src: str) -> float:
    if key not in d:
        raise VehicleError(f"{src}: missing key '{key}'")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise VehicleError(f"{src}: '{key}' must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise VehicleError(f"{src}: '{key}' must be finite, got {v}")
    if v <= 0.0:
        raise VehicleError(f"{src}: '{key}' must be positive, got {v}")
    return v


@float64
def vehicle_from_dict(d: dict[str, Any], source: str = "vehicle") -> VehicleParams:
    """Validate a vehicle table (TOML keys, SI units) and build ``VehicleParams``.

    Raises
    ------
    VehicleError
        On unknown or missing keys, non-numeric, NaN or non-positive values, inertia that
        violates the triangle inequality, or a hover rotor speed above the maximum.
    """
    unknown = sorted(set(d) - _ALLOWED)
    if unknown:
        raise VehicleError(f"{source}: unknown key(s) {unknown}; allowed: {sorted(_ALLOWED)}")
    d = {**_DEFAULTS, **d}
    vals = {k: _number(d, k, source) for k in _FLOAT_FIELDS}

    inertia = d.get("inertia")
    if inertia is None:
        raise VehicleError(f"{source}: missing key 'inertia' ([Ixx, Iyy, Izz] in kg m^2)")
    if not isinstance(inertia, list) or len(inertia) != 3:
        raise VehicleError(f"{source}: 'inertia' must be a list [Ixx, Iyy, Izz], got {inertia!r}")
    inertia_vals = [_number({"inertia": x}, "inertia", source) for x in inertia]
    ixx, iyy, izz = inertia_vals
    if ixx + iyy < izz or ixx + izz < iyy or iyy + izz < ixx:
        raise VehicleError(
            f"{source}: 'inertia' {inertia_vals} violates the triangle inequality "
            "(each principal moment must not exceed the sum of the other two)"
        )

    drag = {}
    for key in _DRAG_FIELDS:
        vec = d.get(key, [0.0, 0.0, 0.0])
        if not isinstance(vec, list) or len(vec) != 3:
            raise VehicleError(f"{source}: '{key}' must be a list of 3 numbers (x, y, z body axes), got {vec!r}")
        for x in vec:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0:
                raise VehicleError(f"{source}: '{key}' entries must be finite numbers >= 0, got {vec!r}")
        drag[key] = np.array(vec, dtype=np.float64)

    has_ct, has_kt = "thrust_coefficient" in d, "thrust_coefficient_KT" in d
    if has_ct == has_kt:
        raise VehicleError(
            f"{source}: give exactly one of 'thrust_coefficient' (C_T) or "
            "'thrust_coefficient_KT' (K_T in N s^2)"
        )
    R = vals["prop_radius"]
    if has_ct:
        ct = _number(d, "thrust_coefficient", source)
        k_t = ct * vals["air_density"] * math.pi * R**2 * R**2  # (2.35)
    else:
        k_t = _number(d, "thrust_coefficient_KT", source)

    hover = math.sqrt(vals["mass"] * GRAVITY / (4.0 * k_t))
    if hover >= vals["max_rotor_speed"]:
        raise VehicleError(
            f"{source}: hover rotor speed {hover:.1f} rad/s is not below "
            f"'max_rotor_speed' = {vals['max_rotor_speed']:.1f} rad/s: the vehicle cannot hover"
        )
    name = d.get("name", "custom")
    if not isinstance(name, str):
        raise VehicleError(f"{source}: 'name' must be a string")
    f = np.float64
    return VehicleParams(
        mass=f(vals["mass"]),
        arm_length=f(vals["arm_length"]),
        inertia=np.array(inertia_vals, dtype=np.float64),
        K_T=f(k_t),
        K_Q=f(vals["torque_coefficient_KQ"]),
        prop_radius=f(R),
        solidity=f(vals["solidity"]),
        lift_slope=f(vals["lift_slope"]),
        air_density=f(vals["air_density"]),
        max_rotor_speed=f(vals["max_rotor_speed"]),
        motor_gain=f(vals["motor_gain"]),
        motor_time_constant=f(vals["motor_time_constant"]),
        **drag,
        name=name,
    )


def list_presets() -> list[str]:
    """Names of the shipped vehicle presets."""
    files = resources.files("quadctl.vehicle").joinpath("presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


@float64
def load_vehicle(name_or_path: str | Path = "flyart") -> VehicleParams:
    """Load a preset by name (``flyart``, ``crazyflie``) or a user TOML file by path.

    Raises
    ------
    VehicleError
        If the preset is unknown, the file is missing or malformed, or a value is invalid.
    """
    s = str(name_or_path)
    if s in list_presets():
        text = resources.files("quadctl.vehicle").joinpath("presets", f"{s}.toml").read_text()
        source = f"preset '{s}'"
    else:
        p = Path(s)
        if not p.is_file():
            raise VehicleError(
                f"vehicle '{s}' is neither a preset ({', '.join(list_presets())}) nor a file"
            )
        text = p.read_text()
        source = str(p)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleError(f"{source}: not valid TOML ({exc})") from None
    return vehicle_from_dict(d, source)
