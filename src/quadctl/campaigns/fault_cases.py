"""The fault cases of the fault-survival table: each kind of fault with its size, as data.

A case switches on at :data:`FAULT_ONSET` x the flight's duration (2 s of a 10 s flight) and
stays (a delay spike lasts :data:`SPIKE_LENGTH` x the duration). A campaign's ``[faults]``
section picks cases by name (default: all of :data:`FAULT_CASES`);
:mod:`quadctl.campaigns.faults_table` flies them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from quadctl.actuators.faults import Faults, no_faults
from quadctl.vehicle.params import VehicleParams

FAULT_ONSET = 0.2
"""Time the faults switch on, as a fraction of the flight's duration."""
SPIKE_LENGTH = 0.1
"""Length of a delay spike, as a fraction of the flight's duration."""


@dataclass(frozen=True)
class FaultCase:
    """One fault kind with its size."""

    name: str
    """Short id (a column of the table)."""
    description: str
    """What happens, in words."""
    loe: tuple[float, float, float, float] | None = None
    """Thrust fraction per rotor after the onset (0: dead)."""
    speed_cap: float | None = None
    """Rotor-speed cap of every rotor after the onset [rad/s]."""
    stuck_rotor1_at_hover: bool = False
    """Rotor 1 held at the hover speed after the onset."""
    spike_delay: float | None = None
    """Sensor delay during the spike [s]."""

    def faults(self, vehicle: VehicleParams, dt: float, duration: float) -> Faults:
        """Build the ``Faults`` pytree of this case.

        For ``vehicle``, physics step ``dt`` [s] and a flight of ``duration`` [s].
        """
        f = no_faults()
        t0 = np.float64(FAULT_ONSET * duration)
        if self.loe is not None:
            f = dataclasses.replace(f, effectiveness=np.array(self.loe), loe_start=t0)
        if self.speed_cap is not None:
            f = dataclasses.replace(f, speed_cap=np.full(4, self.speed_cap), cap_start=t0)
        if self.stuck_rotor1_at_hover:
            hover = float(np.sqrt(float(vehicle.weight) / (4.0 * float(vehicle.K_T))))
            f = dataclasses.replace(
                f,
                stuck=np.array([1.0, 0.0, 0.0, 0.0]),
                stuck_speed=np.full(4, hover),
                stuck_start=t0,
            )
        if self.spike_delay is not None:
            f = dataclasses.replace(
                f,
                spike_delay_steps=np.int32(round(self.spike_delay / dt)),
                spike_start=t0,
                spike_end=np.float64((FAULT_ONSET + SPIKE_LENGTH) * duration),
            )
        return f


FAULT_CASES = (
    FaultCase("none", "no fault: the nominal flight, for reference"),
    FaultCase("loe1-10%", "rotor 1 loses 10 % of its thrust", loe=(0.9, 1.0, 1.0, 1.0)),
    FaultCase("loe1-25%", "rotor 1 loses 25 % of its thrust", loe=(0.75, 1.0, 1.0, 1.0)),
    FaultCase("loe1-50%", "rotor 1 loses 50 % of its thrust", loe=(0.5, 1.0, 1.0, 1.0)),
    FaultCase("loe-all-20%", "every rotor loses 20 % of its thrust", loe=(0.8, 0.8, 0.8, 0.8)),
    FaultCase("cap-600", "rotor speeds capped at 600 rad/s (battery sag)", speed_cap=600.0),
    FaultCase("cap-520", "rotor speeds capped at 520 rad/s (battery sag)", speed_cap=520.0),
    FaultCase(
        "delay-50ms",
        f"sensor delay 50 ms for {SPIKE_LENGTH:.0%} of the flight (a late packet stream)",
        spike_delay=0.05,
    ),
    FaultCase("stuck1", "rotor 1 stuck at the hover speed", stuck_rotor1_at_hover=True),
    FaultCase("dead1", "rotor 1 dead (no thrust, no torque)", loe=(0.0, 1.0, 1.0, 1.0)),
)
"""The faults of the table (onset at :data:`FAULT_ONSET` x the duration)."""

CASE_NAMES = tuple(c.name for c in FAULT_CASES)
"""Names of the fault cases, in table order."""
