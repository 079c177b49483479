"""Controllers behind one interface (:mod:`quadctl.controllers.base`), picked by name."""

from __future__ import annotations

from quadctl.controllers.base import Controller as Controller
from quadctl.controllers.base import ControllerError as ControllerError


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
    """The registered controller called ``name``.

    Raises
    ------
    ControllerError
        If no controller has that name; the message lists the known ones.
    """
    if not CONTROLLERS:
        CONTROLLERS.update(_registry())
    if name not in CONTROLLERS:
        raise ControllerError(f"unknown controller '{name}'; known: {', '.join(sorted(CONTROLLERS))}")
    return CONTROLLERS[name]


def register_controller(controller: Controller) -> Controller:
    """Add a user controller to the registry (so the CLI and campaigns can fly it)."""
    if not CONTROLLERS:
        CONTROLLERS.update(_registry())
    CONTROLLERS[controller.name] = controller
    return controller
