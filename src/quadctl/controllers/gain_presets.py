"""Shipped gain files (``presets/*.toml``) that ``--gains NAME`` and campaigns can name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def list_gain_presets() -> list[str]:
    """Names of the shipped gain files."""
    files = resources.files("quadctl.controllers").joinpath("presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


def resolve_gains_path(name_or_path: str | Path) -> Path:
    """Return the path of a shipped gain preset called ``name_or_path``, or the path itself."""
    s = str(name_or_path)
    if s in list_gain_presets():
        return Path(str(resources.files("quadctl.controllers").joinpath("presets", f"{s}.toml")))
    return Path(s)


TUNED_VEHICLE = "flyart"
"""The vehicle the shipped ``<controller>-tuned`` sets were tuned for (their headers say how)."""


def default_gains_name(controller: str, vehicle: str, given: str | None = None) -> str | None:
    """Return the gains a run flies by default (CLI ``simulate`` and ``quadctl.simulate`` alike).

    ``given`` if named; else the shipped tuned set ``<controller>-tuned`` on the vehicle it
    was tuned for (``flyart``); ``"thesis"`` (or no tuned set for this controller and
    vehicle) means the controller's preset, the thesis tables: None.

    Parameters
    ----------
    controller
        Registry name.
    vehicle
        Vehicle name (``VehicleParams.name``).
    given
        What the user named: a preset name, a gains file, ``"thesis"`` or None.
    """
    if given == "thesis":
        return None
    if given is not None:
        return given
    tuned = f"{controller}-tuned"
    return tuned if vehicle == TUNED_VEHICLE and tuned in list_gain_presets() else None
