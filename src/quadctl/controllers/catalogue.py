"""The shipped controllers as data: name, description, gains source, preset gains.

Listing the controllers (``quadctl controllers``) needs no law: building the registry
imports every law and JAX, seconds of start-up for a command that flies nothing. The
listing of the shipped laws therefore reads ``catalogue.json`` beside this module, the
registry's own values written by ``python -m quadctl.controllers.catalogue``; a test checks
that the file equals what the registry says (``tests/test_startup.py``). This module and
reading the file import no JAX; :func:`registry_summaries` (a registry with a user's laws)
does.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from quadctl.core.schema import read_package_text

CATALOGUE_FILE = "catalogue.json"
"""The data file, in the ``quadctl.controllers`` package."""


@dataclasses.dataclass(frozen=True)
class ControllerSummary:
    """What ``quadctl controllers`` prints of one law."""

    name: str
    """Registry name."""
    description: str
    """One line: what the law is."""
    gains_source: str
    """Where the preset gains come from (the thesis tables)."""
    preset_gains: dict[str, float]
    """Gain name -> preset value, in the units of the law's gains type (1/s, rad, m s ...)."""


def shipped_summaries() -> list[ControllerSummary]:
    """Return the shipped laws, sorted by name, from ``catalogue.json`` (no JAX)."""
    text = read_package_text("quadctl.controllers", CATALOGUE_FILE)
    return [ControllerSummary(**entry) for entry in json.loads(text)]


def registry_summaries() -> list[ControllerSummary]:
    """Return every registered law (plugins included), sorted by name; imports the laws."""
    from quadctl.controllers import controller_names, get_controller
    from quadctl.controllers.gains import gains_to_dict

    summaries = []
    for name in controller_names():
        c = get_controller(name)
        summaries.append(
            ControllerSummary(
                c.name, c.description, c.gains_source, gains_to_dict(c.default_gains())
            )
        )
    return summaries


def catalogue_text(summaries: list[ControllerSummary]) -> str:
    """Return ``catalogue.json``'s text for ``summaries`` (floats kept exactly)."""
    return json.dumps([dataclasses.asdict(s) for s in summaries], indent=2) + "\n"


def write_catalogue() -> Path:
    """Write ``catalogue.json`` from the shipped laws of the registry; return its path."""
    from quadctl.controllers import shipped_controller_names

    shipped = set(shipped_controller_names())
    summaries = [s for s in registry_summaries() if s.name in shipped]
    path = Path(__file__).with_name(CATALOGUE_FILE)
    path.write_text(catalogue_text(summaries))
    return path


if __name__ == "__main__":
    print(f"wrote {write_catalogue()}")
