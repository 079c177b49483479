"""The axes a law is linearised and tuned on, its per-axis PID and its tunable gains.

The leaf of ``controllers``: the record (:mod:`quadctl.controllers.base`) and the
linearisations (:mod:`quadctl.controllers.linearisation`) both read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple


class AxisPID(NamedTuple):
    """Linearised gains of one axis at hover, per unit inertia (attitude) or mass (position).

    The law acts on the error proportionally and integrally and on the measured rate
    derivatively (the 2-DOF PID of thesis 3.3): ``kp`` [1/s^2], ``kd`` [1/s], ``ki`` [1/s^3].
    """

    kp: float
    kd: float
    ki: float = 0.0


AXES = ("roll", "pitch", "yaw", "x", "y", "z")
"""The axes a law is linearised and tuned on: attitude (roll, pitch, yaw), position (x, y, z)."""


@dataclass(frozen=True)
class TunableGain:
    """A gain the tuner may change: its name in the gains type, its unit and its bounds."""

    name: str
    """Field name in the controller's gains type."""
    unit: str = "1/s"
    """Unit of the gain, e.g. ``"1/s"`` or ``"1/s^2"``."""
    lower: float = 0.01
    """Smallest value the tuner may pick."""
    upper: float = 100.0
    """Largest value the tuner may pick."""
