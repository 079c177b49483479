"""The one controller interface.

A controller is a pure function of (time, measurement, reference, controller state, gains,
vehicle) that returns its new state and the wrench ``(T, L, M, N)``: total thrust T [N]
along -z_B and body moments (L, M, N) [N m] about x_B, y_B, z_B. Its memory (integrators)
is explicit: it goes in and comes out, so the step stays pure and jit/vmap/grad-able::

    out = controller.update(t, meas, ref, state, gains, vehicle, dt=dt, attitude_only=False)
    out.state, out.wrench, out.status, out.euler_des

``attitude_only`` (static) flies the attitude loop alone with thrust equal to the weight and
the attitude set-point ``ref.euler`` (thesis 4.2.1); otherwise the position loop tracks
``ref.pos_E`` and computes T and the roll/pitch set-points, yaw following ``ref.yaw``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from quadctl.core.errors import QuadctlError
from quadctl.core.signals import ControlOutput


class ControllerError(QuadctlError):
    """Unknown controller name or an invalid controller configuration."""


@dataclass(frozen=True)
class Controller:
    """A registered controller: its name, gains and pure functions."""

    name: str
    """Registry name used by the CLI, e.g. ``"backstepping"``."""
    description: str
    """One line for ``quadctl controllers``."""
    gains_type: type
    """Pytree dataclass of its gains; the defaults are the preset."""
    gains_source: str
    """Where the preset comes from (thesis table)."""
    init: Callable[[Any, Any], Any]
    """``init(gains, vehicle) -> state``: the initial (reset) controller state."""
    update: Callable[..., ControlOutput]
    """``update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only) -> ControlOutput``."""

    def default_gains(self) -> Any:
        """The shipped preset gains."""
        return self.gains_type()
