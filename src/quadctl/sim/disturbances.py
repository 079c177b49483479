"""The disturbance channel: what the environment does to the vehicle, one stage per kind.

A disturbance is a pytree record of its parameters (possibly batched, like any input) and
a registered :class:`DisturbanceStage` that says how it acts on the plant:

- ``init(record, key) -> state``: its state at t = 0 (``()`` for a stateless one); ``key``
  is the run's PRNG key, from which a stochastic stage folds in a constant of its own;
- ``hold(record, state, t) -> held``: what it holds over one physics step, taken at the
  step's start (a wind velocity), or None;
- ``advance(record, state, step) -> state``: its state after physics step ``step``;
- ``loads(record, held, t, x, vehicle, to_body) -> Loads``: the force and moment it puts
  on the plant at time ``t`` [s] and state ``x``, evaluated at each RK4 stage.
  ``to_body(v_E)`` rotates an Earth vector into body axes (the loop's own rotation, so a
  stage's numbers agree with the plant's to the bit).

The loop's environment stage is the tuple of the run's disturbance records, in order: the
``disturbance`` input of :func:`quadctl.simulate` (one record or a tuple of them) and then
the perturbation's (:meth:`quadctl.sim.perturbation.Perturbation.disturbances`: its wind).
Which stages a run has is read from the records' types when the loop is traced: a kind a
run does not have is absent from the compiled program. Two kinds ship:

- :class:`quadctl.dynamics.rigid_body.Disturbance`: a step force (NED and body) and moment;
- :class:`WindField`: steady wind, gust and Dryden turbulence, acting through the
  aerodynamic drag of :mod:`quadctl.dynamics.aero`.

A new kind is one module: its record and its stage, then
``register_disturbance(Record, DisturbanceStage(...))`` (``tests/test_disturbance_stage.py``
flies one).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
from jax import Array

from quadctl.core.errors import QuadctlError
from quadctl.core.pytree import pytree_dataclass
from quadctl.dynamics.aero import aero_force_B
from quadctl.dynamics.rigid_body import Disturbance
from quadctl.dynamics.state import PlantState
from quadctl.dynamics.wind import DrydenDiscrete, Wind, wind_init, wind_step, wind_velocity
from quadctl.vehicle.params import VehicleParams


class DisturbanceError(QuadctlError):
    """A disturbance record of an unregistered kind."""


@pytree_dataclass
class Loads:
    """External force and moment on the plant; a component left None is absent (not zero)."""

    force_E: Array | None = None
    """Force in NED [N], (3,)."""
    force_B: Array | None = None
    """Force in body axes FRD [N], (3,)."""
    torque_B: Array | None = None
    """Moment in body axes [N m], (3,)."""

    def __add__(self, other: Loads) -> Loads:
        """Return the sum, component by component (``self`` first; an absent one adds nothing)."""
        return Loads(
            force_E=_add(self.force_E, other.force_E),
            force_B=_add(self.force_B, other.force_B),
            torque_B=_add(self.torque_B, other.torque_B),
        )


def _add(a: Array | None, b: Array | None) -> Array | None:
    if a is None:
        return b
    return a if b is None else a + b


ToBody = Callable[[Array], Array]
"""Rotation of an Earth (NED) vector into body axes: ``v_B = R_EB^T v_E``."""


def _stateless(record: Any, key: Array) -> tuple[()]:
    del record, key
    return ()


def _nothing_held(record: Any, state: Any, t: Array) -> None:
    del record, state, t


def _unchanged(record: Any, state: Any, step: Array) -> Any:
    del record, step
    return state


@dataclasses.dataclass(frozen=True)
class DisturbanceStage:
    """How one kind of disturbance acts on the loop (see the module docstring)."""

    name: str
    """Short name (shown in errors)."""
    loads: Callable[[Any, Any, Array, PlantState, VehicleParams, ToBody], Loads]
    """``(record, held, t, x, vehicle, to_body) -> Loads``."""
    init: Callable[[Any, Array], Any] = _stateless
    """``(record, key) -> state`` at t = 0."""
    hold: Callable[[Any, Any, Array], Any] = _nothing_held
    """``(record, state, t) -> held`` at the start of a physics step."""
    advance: Callable[[Any, Any, Array], Any] = _unchanged
    """``(record, state, step) -> state`` after physics step ``step``."""


_REGISTRY: dict[type, DisturbanceStage] = {}


def register_disturbance(record_type: type, stage: DisturbanceStage) -> None:
    """Make records of ``record_type`` a disturbance the loop flies with ``stage``.

    Registering a type again replaces its stage (a module reloaded in a session).
    """
    _REGISTRY[record_type] = stage


def disturbance_stage(record: Any) -> DisturbanceStage:
    """Return the stage of a disturbance record.

    Raises
    ------
    DisturbanceError
        If the record's type is not registered.
    """
    stage = _REGISTRY.get(type(record))
    if stage is None:
        known = ", ".join(sorted(t.__name__ for t in _REGISTRY))
        raise DisturbanceError(
            f"{type(record).__name__} is not a registered disturbance (known: {known}); "
            "register it with quadctl.sim.disturbances.register_disturbance"
        )
    return stage


def as_records(channel: Any) -> tuple[Any, ...]:
    """Return the disturbance records of ``channel``: None, one record or a tuple of them."""
    if channel is None:
        return ()
    return tuple(channel) if isinstance(channel, (tuple, list)) else (channel,)


# ----- the step force and moment ------------------------------------------------------------
def _step_loads(
    d: Disturbance, held: None, t: Array, x: PlantState, vehicle: VehicleParams, to_body: ToBody
) -> Loads:
    del held, x, vehicle, to_body
    force_E, force_B, torque_B = d.at(t)
    return Loads(force_E=force_E, force_B=force_B, torque_B=torque_B)


register_disturbance(Disturbance, DisturbanceStage(name="step wrench", loads=_step_loads))


# ----- wind and the drag it brings ----------------------------------------------------------
@pytree_dataclass
class WindField:
    """A wind acting through the aerodynamic drag (:mod:`quadctl.dynamics.aero`)."""

    wind: Wind
    """Steady wind, gust and turbulence parameters."""
    dryden: DrydenDiscrete | None = None
    """Its Dryden filters discretised at the physics step (None: no turbulence)."""


@pytree_dataclass
class WindState:
    """State of the wind stage."""

    filter: Array
    """Dryden filter state, (5,) (zero without turbulence)."""
    key: Array
    """PRNG key of the turbulence noise, folded with the physics step."""


def _wind_init(w: WindField, key: Array) -> WindState:
    return WindState(
        filter=wind_init(w.dryden, jax.random.fold_in(key, 0x57494E45)),
        key=jax.random.fold_in(key, 0x57494E44),
    )


def _wind_hold(w: WindField, s: WindState, t: Array) -> Array:
    """Return the wind velocity in NED [m/s], (3,), held over the physics step."""
    return wind_velocity(t, s.filter, w.wind, w.dryden)


def _wind_advance(w: WindField, s: WindState, step: Array) -> WindState:
    filt = wind_step(s.filter, w.dryden, jax.random.fold_in(s.key, step))
    return WindState(filter=filt, key=s.key)


def _wind_loads(
    w: WindField, wind_E: Array, t: Array, x: PlantState, vehicle: VehicleParams, to_body: ToBody
) -> Loads:
    del w, t
    return Loads(force_B=aero_force_B(to_body(x.vel_E - wind_E), x.rotor_speed, vehicle))


register_disturbance(
    WindField,
    DisturbanceStage(
        name="wind", loads=_wind_loads, init=_wind_init, hold=_wind_hold, advance=_wind_advance
    ),
)
