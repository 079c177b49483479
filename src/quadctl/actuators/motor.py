"""Motor model (thesis 4.1.2): Omega(s) / Th(s) = k_m / (1 + tau s), k_m = 5.2, tau = 0.092 s.

The pole is at 1/tau = 10.9 rad/s; the "55.5 rad/s bandwidth" the thesis reads off its
Fig. 4.3 is where |G(jw)| crosses 0 dB because of the gain 5.2 (docs/design.md, section 3).
The flight controller inverts the static gain: ``Th = Omega_cmd / k_m``, clipped to
``[0, Omega_max / k_m]``.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from quadctl.vehicle.params import VehicleParams


def throttle_command(rotor_speed_cmd: Array, vehicle: VehicleParams) -> Array:
    """Throttle (4,) for commanded rotor speeds [rad/s], static-gain inverse, clipped."""
    return jnp.clip(rotor_speed_cmd / vehicle.motor_gain, 0.0, vehicle.max_throttle)


def motor_derivative(rotor_speed: Array, throttle: Array, vehicle: VehicleParams) -> Array:
    """dΩ/dt [rad/s^2] of the first-order lag (4.1) driven by ``throttle`` (4,)."""
    return (vehicle.motor_gain * throttle - rotor_speed) / vehicle.motor_time_constant
