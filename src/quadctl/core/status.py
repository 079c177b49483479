"""Run status: an enumeration carried through the jitted loop instead of silent NaN."""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """Outcome of a run. The first event that is not OK freezes the state and is kept."""

    OK = 0
    DIVERGED = 1
    SINGULAR = 2
    HIT_GROUND = 3

    @property
    def message(self) -> str:
        """An actionable description of the status."""
        return MESSAGES[self]


MESSAGES = {
    Status.OK: "The run completed; the state stayed finite and bounded.",
    Status.DIVERGED: (
        "The state left the physical envelope (non-finite, |omega_B| or |vel_E| or |pos_E| "
        "beyond the divergence limits); the state was frozen at the last good step. "
        "Check the gains, the reference's aggressiveness or the vehicle parameters."
    ),
    Status.SINGULAR: (
        "An Euler-angle controller approached theta = ±90 deg, where its law is "
        "undefined; the run was stopped there. Use the geometric controller for such "
        "attitudes."
    ),
    Status.HIT_GROUND: (
        "The vehicle struck the ground (z = 0) faster than the impact-speed limit; the "
        "run was stopped there."
    ),
}
