"""Controllers behind one interface, each one record (:class:`Controller`) in one registry.

The registry is the one place that knows the controllers: the CLI, gains files, campaigns,
``analyze``, ``tune``, plots and the report ask it (:func:`get_controller`,
:func:`controller_names`). A user's law joins it with :func:`register_controller`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quadctl.controllers.base import (
        AXES as AXES,
        AxisPID as AxisPID,
        Controller as Controller,
        ControllerError as ControllerError,
        TunableGain as TunableGain,
    )

_BASE_NAMES = ("AXES", "AxisPID", "Controller", "ControllerError", "TunableGain")
"""The record's names, loaded from :mod:`quadctl.controllers.base` on first use (PEP 562), so
that the registry's static listing (:mod:`quadctl.controllers.catalogue`) needs no JAX."""


def __getattr__(name: str) -> Any:
    """Load one of :data:`_BASE_NAMES` from :mod:`quadctl.controllers.base` on first use."""
    if name not in _BASE_NAMES:
        raise AttributeError(f"module 'quadctl.controllers' has no attribute '{name}'")
    value = getattr(importlib.import_module("quadctl.controllers.base"), name)
    globals()[name] = value
    return value


def _registry() -> dict[str, Controller]:
    from quadctl.controllers import (
        backstepping,
        coupled_integral_backstepping,
        geometric,
        geometric_pid,
        integral_backstepping,
        pid,
    )

    return {
        c.name: c
        for c in (
            backstepping.CONTROLLER,
            integral_backstepping.CONTROLLER,
            coupled_integral_backstepping.CONTROLLER,
            geometric.CONTROLLER,
            geometric_pid.CONTROLLER,
            pid.CONTROLLER,
        )
    }


CONTROLLERS: dict[str, Controller] = {}


def get_controller(name: str) -> Controller:
    """Return the registered controller called ``name``.

    Parameters
    ----------
    name
        Registry name, e.g. ``"backstepping"``.

    Returns
    -------
    Controller
        Its record.

    Raises
    ------
    ControllerError
        If no controller has that name; the message lists the known ones.
    """
    if not CONTROLLERS:
        CONTROLLERS.update(_registry())
    if name not in CONTROLLERS:
        from quadctl.controllers.base import ControllerError

        raise ControllerError(
            f"unknown controller '{name}'; known: {', '.join(sorted(CONTROLLERS))}"
        )
    return CONTROLLERS[name]


def register_controller(controller: Controller) -> Controller:
    """Add a user controller to the registry (so the CLI and campaigns can fly it).

    Parameters
    ----------
    controller
        Its record; a controller of the same name is replaced.

    Returns
    -------
    Controller
        ``controller``.
    """
    from quadctl.controllers.base import Controller, ControllerError

    if not isinstance(controller, Controller):
        raise ControllerError(
            f"register_controller expects a Controller, got {type(controller).__name__}"
        )
    if not CONTROLLERS:
        CONTROLLERS.update(_registry())
    CONTROLLERS[controller.name] = controller
    return controller


def controller_names() -> list[str]:
    """Return the names of every registered controller, sorted."""
    if not CONTROLLERS:
        CONTROLLERS.update(_registry())
    return sorted(CONTROLLERS)


def shipped_controller_names() -> list[str]:
    """Return the names of the controllers quadctl ships (plugins excluded), sorted."""
    return sorted(_registry())


def tunable_controller_names() -> list[str]:
    """Names of the registered controllers that declare tunable gains."""
    return [n for n in controller_names() if CONTROLLERS[n].tunable]
