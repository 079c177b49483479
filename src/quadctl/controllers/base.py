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

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Callable

from quadctl.controllers.axes import AXES, AxisPID, TunableGain
from quadctl.controllers.linearisation import jacobian_pid
from quadctl.core.errors import QuadctlError
from quadctl.core.signals import ControlOutput
from quadctl.vehicle.params import VehicleParams


class ControllerError(QuadctlError):
    """Unknown controller name or an invalid controller configuration."""


Linearise = Callable[[str, Mapping[str, float], Any], AxisPID]
"""``linearise(axis, gains, vehicle) -> AxisPID``: a law's hover linearisation on one axis
(``gains`` as :func:`quadctl.controllers.gains.gains_to_dict` gives them)."""


def _meta(default: Any = None, factory: Any = None) -> Any:
    """Declare a descriptive field of the record: not part of its identity (hash, equality)."""
    if factory is not None:
        return field(default_factory=factory, compare=False)
    return field(default=default, compare=False)


@dataclass(frozen=True)
class Controller:
    """A controller's one record: what it is, its gains, its pure functions, how to show it.

    Everything quadctl knows about a law is asked of this record (through the registry,
    :func:`quadctl.controllers.get_controller`): gains files and campaigns take its
    ``gains_type``; ``analyze`` and ``tune`` its ``linearise``, ``tunable`` and
    ``tuning_weights``; plots and reports its ``label`` and ``colour``.
    """

    name: str
    """Registry name used by the CLI, e.g. ``"backstepping"``."""
    description: str
    """One line for ``quadctl controllers``."""
    gains_type: type
    """Pytree dataclass of its gains; the defaults are the preset."""
    gains_source: str
    """Where the preset comes from (thesis tables), one line."""
    init: Callable[[Any, Any], Any]
    """``init(gains, vehicle) -> state``: the initial (reset) controller state."""
    update: Callable[..., ControlOutput]
    """``update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only) -> ControlOutput``."""
    label: str = _meta("")
    """Display label in plots and reports (default: ``name``)."""
    colour: str | None = _meta(None)
    """Matplotlib colour of its curves; None: one from a palette, by campaign order."""
    tables: Mapping[str, str] = _meta(factory=dict)
    """Loop (``"attitude"``, ``"position"``) -> the thesis table its preset comes from."""
    tunable: Mapping[str, tuple[TunableGain, ...]] = _meta(factory=dict)
    """Axis (:data:`AXES`) -> the gains ``quadctl tune`` tunes on it; empty: not tunable."""
    linearise: Linearise | None = _meta(None)
    """Its hover linearisation per axis; None: :func:`quadctl.controllers.linearisation.
    jacobian_pid`, i.e. ``jax.jacfwd`` of ``update`` at hover trim."""
    tuning_weights: Mapping[str, tuple[float, float, float, str]] = _meta(factory=dict)
    """Loop -> shaping frequencies (w_B, w_BT, w_BK) [rad/s] of its H-infinity tuning and
    where they come from; loops left out use the thesis's backstepping ones (3.3.1)."""

    def default_gains(self) -> Any:
        """Return the shipped preset gains."""
        return self.gains_type()

    def axis_pid(self, axis: str, gains: Mapping[str, float], vehicle: VehicleParams) -> AxisPID:
        """Hover linearisation of ``axis`` for the gain set ``gains`` (name -> value).

        Parameters
        ----------
        axis
            One of :data:`AXES`.
        gains
            Gain name -> value [SI units of each gain].
        vehicle
            ``VehicleParams`` of the hover trim.
        """
        if axis not in AXES:
            raise ControllerError(f"unknown axis '{axis}'; use one of {list(AXES)}")
        if self.linearise is not None:
            return self.linearise(axis, gains, vehicle)
        return jacobian_pid(self, axis, gains, vehicle)

    def tunable_names(self) -> tuple[str, ...]:
        """Every tunable gain name, in axis order, once each."""
        seen: dict[str, None] = {}
        for gains in self.tunable.values():
            seen.update({g.name: None for g in gains})
        return tuple(seen)
