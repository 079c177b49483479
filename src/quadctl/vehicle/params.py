"""``VehicleParams``: the vehicle as an immutable pytree, loaded from TOML.

Every derived quantity (K_T from C_T, hover rotor speed, the rotor damping derivatives
(2.40)-(2.42), the mixer (2.37) from the rotor geometry table) is computed here and only
here, as properties, so that they also work on traced (batched) parameters.
"""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import jax.numpy as jnp
import numpy as np
from jax import Array
from pydantic import Field, StringConstraints, model_validator

from quadctl.core.conventions import AIR_DENSITY, GRAVITY, ROTOR_LAYOUT
from quadctl.core.errors import QuadctlError
from quadctl.core.precision import float64
from quadctl.core.pytree import pytree_dataclass, static_field
from quadctl.core.schema import (
    FileModel,
    ShortText,
    finite,
    parse_toml,
    path_exists,
    quote,
    read_package_text,
    read_text,
    validate,
)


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
        """M g [N]."""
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
        dct_dp = (
            (self.lift_slope / 8.0) * (self.solidity / (self.prop_radius * om)) * lever
        )  # (2.41)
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


# Plausibility bounds of a vehicle file (SI units): from a 1 g micro drone to a 1 t lifter.
# Every derived quantity of a vehicle inside them is finite (checked again below).
BOUNDS: dict[str, tuple[float, float]] = {
    "mass": (1e-3, 1e3),  # kg
    "arm_length": (1e-3, 10.0),  # m
    "inertia": (1e-9, 1e3),  # kg m^2, each principal moment
    "prop_radius": (1e-3, 5.0),  # m
    "solidity": (1e-3, 1.0),  # -
    "thrust_coefficient": (1e-5, 1.0),  # C_T, -
    "thrust_coefficient_KT": (1e-12, 1e-1),  # N s^2
    "torque_coefficient_KQ": (1e-15, 1e-1),  # N m s^2
    "lift_slope": (0.1, 20.0),  # 1/rad
    "air_density": (0.01, 2.0),  # kg/m^3
    "max_rotor_speed": (1.0, 1e5),  # rad/s
    "motor_gain": (1e-3, 1e6),  # rad/s per throttle unit
    "motor_time_constant": (1e-5, 10.0),  # s
    "drag_linear": (0.0, 1e3),  # N s/m, each body axis
    "drag_quadratic": (0.0, 1e3),  # N s^2/m^2, each body axis
    "rotor_drag": (0.0, 1.0),  # N s/m per rad/s of summed rotor speed, each body axis
}


def _b(key: str) -> Any:
    return finite(*BOUNDS[key])


class PwmMapFile(FileModel):
    """Optional ``[pwm_map]`` table: a motor command (PWM) and battery voltage to thrust.

    Per rotor, ``T = c0 + c1 w + c2 w^2`` [N] with ``w = (PWM / pwm_full_scale)
    (V_bat / voltage_reference_V)^voltage_exponent``, the command reaching the rotor
    ``delay_s`` late, rotor i's thrust scaled by ``rotor_scale[i]`` (unequal motors and
    propellers, a centre of gravity off the rotors' centre), and the four commands'
    differences from their mean scaled by ``differential_gain`` before the map (the fraction
    of the logged differences that reaches the rotors: below 1 where the log samples a
    command that varies faster than its rate); the plant tracks
    ``Omega_cmd = sqrt(T / K_T)`` with its motor lag.
    Used by the tools that fly logged commands (:mod:`quadctl.sysid`); the closed loop
    ignores it.
    """

    thrust_constant_N: finite(-1.0, 1e3) = 0.0
    thrust_linear_N: finite(-1e3, 1e3)
    thrust_quadratic_N: finite(-1e3, 1e3)
    pwm_full_scale: finite(1.0, 1e9) = 65535.0
    voltage_reference_V: finite(0.1, 100.0) = 4.2
    voltage_exponent: finite(-5.0, 5.0) = 0.0
    delay_s: finite(0.0, 1.0) = 0.0
    differential_gain: finite(0.001, 10.0) = 1.0
    rotor_scale: Annotated[list[finite(0.1, 10.0)], Field(min_length=4, max_length=4)] = [
        1.0,
        1.0,
        1.0,
        1.0,
    ]


class VehicleFile(FileModel):
    """Schema of a vehicle TOML file; bounds in :data:`BOUNDS`."""

    name: Annotated[str, StringConstraints(max_length=64)] = "custom"
    description: ShortText = ""
    mass: _b("mass")
    arm_length: _b("arm_length")
    inertia: Annotated[list[_b("inertia")], Field(min_length=3, max_length=3)]
    prop_radius: _b("prop_radius")
    solidity: _b("solidity") = 0.1
    thrust_coefficient: _b("thrust_coefficient") | None = None
    thrust_coefficient_KT: _b("thrust_coefficient_KT") | None = None
    torque_coefficient_KQ: _b("torque_coefficient_KQ")
    lift_slope: _b("lift_slope") = 2.0 * math.pi
    air_density: _b("air_density") = AIR_DENSITY
    max_rotor_speed: _b("max_rotor_speed")
    motor_gain: _b("motor_gain")
    motor_time_constant: _b("motor_time_constant")
    drag_linear: Annotated[list[_b("drag_linear")], Field(min_length=3, max_length=3)] = [
        0.0,
        0.0,
        0.0,
    ]
    drag_quadratic: Annotated[list[_b("drag_quadratic")], Field(min_length=3, max_length=3)] = [
        0.0,
        0.0,
        0.0,
    ]
    rotor_drag: Annotated[list[_b("rotor_drag")], Field(min_length=3, max_length=3)] = [
        0.0,
        0.0,
        0.0,
    ]
    pwm_map: PwmMapFile | None = None

    @model_validator(mode="after")
    def _physics(self) -> VehicleFile:
        ixx, iyy, izz = self.inertia
        if ixx + iyy < izz or ixx + izz < iyy or iyy + izz < ixx:
            raise ValueError(
                f"'inertia' {self.inertia} violates the triangle inequality "
                "(each principal moment must not exceed the sum of the other two)"
            )
        if (self.thrust_coefficient is None) == (self.thrust_coefficient_KT is None):
            raise ValueError(
                "give exactly one of 'thrust_coefficient' (C_T) or 'thrust_coefficient_KT' (K_T "
                "in N s^2)"
            )
        hover = math.sqrt(self.mass * GRAVITY / (4.0 * self.k_t))
        if hover >= self.max_rotor_speed:
            raise ValueError(
                f"hover rotor speed {hover:.4g} rad/s is not below 'max_rotor_speed' = "
                f"{self.max_rotor_speed:.4g} rad/s: the vehicle cannot hover"
            )
        return self

    @property
    def k_t(self) -> float:
        """K_T [N s^2], given or from C_T (2.35)."""
        if self.thrust_coefficient_KT is not None:
            return self.thrust_coefficient_KT
        r = self.prop_radius
        return self.thrust_coefficient * self.air_density * math.pi * r**2 * r**2  # (2.35)


@float64
def vehicle_from_dict(d: dict[str, Any], source: str = "vehicle") -> VehicleParams:
    """Validate a vehicle table (TOML keys, SI units) and build ``VehicleParams``.

    Raises
    ------
    VehicleError
        On unknown or missing keys, wrong types, values outside :data:`BOUNDS`, inertia
        that violates the triangle inequality, a hover rotor speed above the maximum, or a
        non-finite derived quantity; the message names the file, the key and the rule.
    """
    m = validate(VehicleFile, d, source, VehicleError)
    f = np.float64
    vehicle = VehicleParams(
        mass=f(m.mass),
        arm_length=f(m.arm_length),
        inertia=np.array(m.inertia, dtype=np.float64),
        K_T=f(m.k_t),
        K_Q=f(m.torque_coefficient_KQ),
        prop_radius=f(m.prop_radius),
        solidity=f(m.solidity),
        lift_slope=f(m.lift_slope),
        air_density=f(m.air_density),
        max_rotor_speed=f(m.max_rotor_speed),
        motor_gain=f(m.motor_gain),
        motor_time_constant=f(m.motor_time_constant),
        drag_linear=np.array(m.drag_linear, dtype=np.float64),
        drag_quadratic=np.array(m.drag_quadratic, dtype=np.float64),
        rotor_drag=np.array(m.rotor_drag, dtype=np.float64),
        name=m.name,
    )
    _check_derived(vehicle, source)
    return vehicle


_DERIVED_CHECKED = (
    "weight",
    "disc_area",
    "thrust_coefficient",
    "hover_rotor_speed",
    "max_throttle",
    "damping",
    "mixer",
    "mixer_inv",
)


def _derived_values(vehicle: VehicleParams) -> tuple[Array, ...]:
    return tuple(getattr(vehicle, name) for name in _DERIVED_CHECKED)


_derived_compiled: list[Any] = []


def _check_derived(vehicle: VehicleParams, source: str) -> None:
    """Every derived quantity finite (a guard: the bounds already imply it).

    Evaluated as one compiled (and exported, :mod:`quadctl.runtime.export_cache`) function:
    op by op, its JAX operations would each compile once per process.
    """
    if not _derived_compiled:
        from quadctl.runtime.export_cache import ExportedFunction

        _derived_compiled.append(ExportedFunction(_derived_values, "vehicle derived", True))
    values = _derived_compiled[0](vehicle)
    for name, value in zip(_DERIVED_CHECKED, values):
        value = np.asarray(value)
        if not np.all(np.isfinite(value)):
            raise VehicleError(f"{source}: derived quantity '{name}' is not finite ({value})")


def list_presets() -> list[str]:
    """Names of the shipped vehicle presets."""
    files = resources.files("quadctl.vehicle").joinpath("presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


@float64
def load_vehicle(name_or_path: str | Path = "flyart") -> VehicleParams:
    """Load a preset by name (``flyart``, ``crazyflie``) or a user TOML file by path.

    Parameters
    ----------
    name_or_path
        A preset's name or the path of a vehicle TOML file.

    Returns
    -------
    VehicleParams
        The validated vehicle.

    Raises
    ------
    VehicleError
        If the preset is unknown, the file is missing or malformed, or a value is invalid.
    """
    doc, source = _vehicle_document(name_or_path)
    return vehicle_from_dict(doc, source)


def _vehicle_document(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """Return the parsed TOML of a preset or file, and its name for messages."""
    s = str(name_or_path)
    if s in list_presets():
        text = read_package_text("quadctl.vehicle", "presets", f"{s}.toml")
        source = f"preset '{s}'"
    else:
        if "\x00" not in s and not path_exists(s):
            raise VehicleError(
                f"vehicle {quote(s)} is neither a preset ({', '.join(list_presets())}) nor a file"
            )
        text, source = read_text(s, VehicleError, "vehicle")
    return parse_toml(text, source, VehicleError), source


def load_pwm_map(name_or_path: str | Path) -> PwmMapFile | None:
    """Return the ``[pwm_map]`` table of a vehicle preset or file (``None`` if it has none).

    Raises
    ------
    VehicleError
        As :func:`load_vehicle`.
    """
    doc, source = _vehicle_document(name_or_path)
    return validate(VehicleFile, doc, source, VehicleError).pwm_map
