"""Actuator and timing faults, each switching on at its own time.

- **Loss of effectiveness** (a damaged propeller): from ``loe_start`` on, rotor i produces
  the fraction ``effectiveness_i`` of its nominal thrust and drag torque at the same speed
  (``T_i = e_i K_T Omega_i^2``). ``effectiveness_i = 0`` is a dead rotor.
- **Stuck rotor** (a jammed speed controller): from ``stuck_start`` on, the rotors with
  ``stuck_i = 1`` receive the throttle of ``stuck_speed_i`` [rad/s] whatever is commanded
  (``stuck_speed_i = 0``: the motor is off).
- **Rotor-speed cap** (battery sag): from ``cap_start`` on, the throttle of rotor i is
  clipped to ``speed_cap_i / k_m``.
- **Delay spike** (a late sensor packet stream): during ``[spike_start, spike_end)`` the
  sensor delay is ``spike_delay_steps`` physics steps (at most the delay buffer of the run,
  ``SimConfig.max_sensor_delay``).

All fields are arrays, so a population of faults is batched with ``vmap``; the default
(:func:`no_faults`) is a healthy vehicle.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.core.pytree import pytree_dataclass
from quadctl.vehicle.params import VehicleParams


@pytree_dataclass
class Faults:
    """Fault parameters (see the module docstring); times in seconds."""

    effectiveness: Array
    """Thrust fraction per rotor after the fault, (4,) in [0, 1]."""
    loe_start: Array
    """Onset of the loss of effectiveness [s]."""
    stuck: Array
    """1 for a stuck rotor, 0 otherwise, (4,)."""
    stuck_speed: Array
    """Speed a stuck rotor is held at [rad/s], (4,)."""
    stuck_start: Array
    """Onset of the stuck rotors [s]."""
    speed_cap: Array
    """Rotor-speed cap per rotor [rad/s], (4,)."""
    cap_start: Array
    """Onset of the cap [s]."""
    spike_delay_steps: Array
    """Sensor delay during the spike [physics steps], int."""
    spike_start: Array
    """Start of the delay spike [s]."""
    spike_end: Array
    """End of the delay spike [s]."""


def no_faults() -> Faults:
    """Return a healthy vehicle's faults (every onset at t = inf)."""
    inf = np.float64(np.inf)
    return Faults(
        effectiveness=np.ones(4),
        loe_start=inf,
        stuck=np.zeros(4),
        stuck_speed=np.zeros(4),
        stuck_start=inf,
        speed_cap=np.full(4, np.inf),
        cap_start=inf,
        spike_delay_steps=np.int32(0),
        spike_start=inf,
        spike_end=inf,
    )


def rotor_effectiveness(t: Array, faults: Faults) -> Array:
    """Thrust fraction per rotor at time ``t``, (4,)."""
    return jnp.where(t >= faults.loe_start, faults.effectiveness, 1.0)


def faulty_throttle(t: Array, throttle: Array, faults: Faults, vehicle: VehicleParams) -> Array:
    """Apply stuck rotors and the speed cap: the throttle the motors receive at ``t``."""
    stuck = (t >= faults.stuck_start) & (faults.stuck > 0.5)
    thr = jnp.where(stuck, faults.stuck_speed / vehicle.motor_gain, throttle)
    cap = jnp.where(t >= faults.cap_start, faults.speed_cap / vehicle.motor_gain, jnp.inf)
    return jnp.minimum(thr, cap)


def sensor_delay_steps(t: Array, base_steps: Array, faults: Faults) -> Array:
    """Sensor delay at time ``t`` [physics steps]: the spike's inside its window."""
    spike = (t >= faults.spike_start) & (t < faults.spike_end)
    return jnp.where(spike, faults.spike_delay_steps, base_steps)
