"""From a logged motor command (PWM) and battery voltage to the plant's throttle.

Per rotor, the static thrust map [N] (a vehicle's ``[pwm_map]`` table, :class:`PwmMap`)::

    w = (PWM / full_scale) (V_bat / V_ref)^gamma        effective command [-]
    T_i = s_i (c0 + c1 w + c2 w^2)     (PWM > 0),   T_i = 0 (PWM = 0)

quadratic in PWM, ``w_i`` first replaced by ``w_mean + kappa (w_i - w_mean)`` (``kappa``
the differential gain, the fraction of the logged command differences that reaches the
rotors, below 1 where a log samples, at its rate, a command that varies faster), ``s_i`` a
per-rotor scale (unequal motors and propellers, or a centre of gravity off the rotors'
centre, whose moment grows with thrust), the battery entering through the motor's
effective voltage
``PWM V_bat``. The plant (:mod:`quadctl.dynamics.rigid_body`) makes thrust ``K_T Omega^2``
from rotor speeds that follow the throttle through the motor lag (4.1), so the command is
handed over as the rotor speed that would give ``T`` at steady state:
``Omega_cmd = sqrt(T / K_T)``, ``throttle = Omega_cmd / k_m``, clipped to the plant's range.

A vehicle without a map (the shipped ``crazyflie`` preset) gets :data:`FOERSTER_2015`,
Foerster's static-thrust fit of the Crazyflie 2.0 on a load cell (ASSUMED for other
airframes and batteries; it has no voltage term).

References
----------
Foerster, J. (2015). System identification of the Crazyflie 2.0 nano quadrocopter.
Bachelor thesis, ETH Zurich: ``F = 2.130295e-11 PWM^2 + 1.032633e-6 PWM + 5.484560e-4`` [N].
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax.numpy as jnp
from jax import Array

from quadctl.vehicle.params import VehicleParams, load_pwm_map


@dataclasses.dataclass(frozen=True)
class PwmMap:
    """Static PWM-to-thrust map of one rotor (module docstring)."""

    c0: float
    """Thrust at a vanishing positive command [N]."""
    c1: float
    """Linear coefficient [N per unit effective command]."""
    c2: float
    """Quadratic coefficient [N per unit effective command squared]."""
    full_scale: float = 65535.0
    """PWM at full command [counts]."""
    voltage_reference_V: float = 4.2
    """Battery voltage at which w equals the duty cycle [V]."""
    voltage_exponent: float = 0.0
    """gamma: 0 ignores the battery, 1 makes the command the motor's mean voltage."""
    delay_s: float = 0.0
    """Pure delay from the logged command to the rotor [s]."""
    differential_gain: float = 1.0
    """kappa: the commands' differences from their mean are scaled by it [-]."""
    rotor_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """s_i: thrust of rotor i relative to the map [-]."""
    source: str = ""
    """Where the map comes from (for headers and tables)."""

    def thrust(self, pwm: Array, battery_v: Array | None) -> Array:
        """Return the static thrust per rotor [N], (..., 4); 0 for a zero command, never < 0."""
        return static_thrust(
            pwm,
            battery_v,
            jnp.array([self.c0, self.c1, self.c2]),
            self.voltage_exponent,
            jnp.asarray(self.rotor_scale),
            self.full_scale,
            self.voltage_reference_V,
            self.differential_gain,
        )

    def throttle(self, pwm: Array, battery_v: Array | None, vehicle: VehicleParams) -> Array:
        """Plant throttle (..., 4) whose steady rotor speed gives :meth:`thrust`."""
        omega = jnp.sqrt(self.thrust(pwm, battery_v) / vehicle.K_T)
        return jnp.clip(omega / vehicle.motor_gain, 0.0, vehicle.max_throttle)


def static_thrust(
    pwm: Array,
    battery_v: Array | None,
    coefficients: Array,
    voltage_exponent: Array | float,
    rotor_scale: Array,
    full_scale: float = 65535.0,
    voltage_reference_V: float = 4.2,
    differential_gain: Array | float = 1.0,
) -> Array:
    """``T_i = s_i (c0 + c1 w + c2 w^2)`` [N] (..., 4) of the module docstring; traceable.

    ``coefficients`` is (c0, c1, c2) [N]; ``battery_v`` (...,) [V] or ``None`` (then
    ``w`` is the duty cycle).
    """
    w = jnp.asarray(pwm) / full_scale
    if battery_v is not None:
        ratio = jnp.clip(jnp.asarray(battery_v) / voltage_reference_V, 0.1, 10.0)
        w = w * ratio[..., None] ** voltage_exponent
    w_mean = jnp.mean(w, axis=-1, keepdims=True)
    w = w_mean + differential_gain * (w - w_mean)
    c0, c1, c2 = coefficients[0], coefficients[1], coefficients[2]
    t = (c0 + c1 * w + c2 * w**2) * rotor_scale
    return jnp.where(jnp.asarray(pwm) > 0.0, jnp.maximum(t, 0.0), 0.0)


FOERSTER_2015 = PwmMap(
    c0=5.484560e-4,
    c1=1.032633e-6 * 65535.0,
    c2=2.130295e-11 * 65535.0**2,
    source="Foerster (2015) load-cell fit of the Crazyflie 2.0, no voltage term (ASSUMED)",
)


def pwm_map_of(vehicle_name_or_path: str | Path) -> PwmMap:
    """Return the vehicle's ``[pwm_map]``, or :data:`FOERSTER_2015` when it has none."""
    table = load_pwm_map(vehicle_name_or_path)
    if table is None:
        return FOERSTER_2015
    return PwmMap(
        c0=table.thrust_constant_N,
        c1=table.thrust_linear_N,
        c2=table.thrust_quadratic_N,
        full_scale=table.pwm_full_scale,
        voltage_reference_V=table.voltage_reference_V,
        voltage_exponent=table.voltage_exponent,
        delay_s=table.delay_s,
        differential_gain=table.differential_gain,
        rotor_scale=tuple(table.rotor_scale),
        source=f"[pwm_map] of {vehicle_name_or_path}",
    )
