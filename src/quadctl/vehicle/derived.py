"""Derived vehicle quantities computed once per rollout instead of once per step.

:class:`VehicleParams` derives the mixer, its inverse, the rotor damping, the hover speed
and the throttle limit on every access (properties, one place for each formula). Inside a
compiled loop those few dozen operations would run at every step and RK4 stage;
:func:`prepare_vehicle` evaluates them once, and :class:`PreparedVehicle` answers the same
attribute names (the rest is delegated to the parameters), so every consumer takes either.
"""

from __future__ import annotations

from typing import Any

from jax import Array

from quadctl.core.pytree import pytree_dataclass
from quadctl.vehicle.params import VehicleParams

DERIVED = ("weight", "hover_rotor_speed", "max_throttle", "damping", "mixer", "mixer_inv")
"""The :class:`VehicleParams` properties that :func:`prepare_vehicle` evaluates once."""


@pytree_dataclass
class PreparedVehicle:
    """A vehicle with its derived quantities evaluated (a pytree, like ``VehicleParams``)."""

    params: VehicleParams
    """The parameters."""
    weight: Array
    """m g [N]."""
    hover_rotor_speed: Array
    """Omega_h [rad/s]."""
    max_throttle: Array
    """Throttle upper limit [-]."""
    damping: Array
    """Rotor damping (dL/dp, dM/dq, dN/dr) [N m s], (3,)."""
    mixer: Array
    """chi (4, 4) of (2.37)."""
    mixer_inv: Array
    """chi^-1 (4, 4)."""

    def __getattr__(self, name: str) -> Any:  # delegates any attribute
        """Every other attribute is the parameters' (mass, inertia, K_T, name, ...)."""
        if name == "params":  # not yet set (during construction or unpickling)
            raise AttributeError(name)
        return getattr(self.params, name)


def prepare_vehicle(vehicle: VehicleParams | PreparedVehicle) -> PreparedVehicle:
    """Return a :class:`PreparedVehicle` of ``vehicle`` (unchanged if already prepared)."""
    if isinstance(vehicle, PreparedVehicle):
        return vehicle
    return PreparedVehicle(params=vehicle, **{k: getattr(vehicle, k) for k in DERIVED})
