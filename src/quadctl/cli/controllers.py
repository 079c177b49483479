"""``quadctl controllers``: the registered laws, their preset gains and the shipped gain files.

Flies nothing, so it imports no JAX: the shipped laws come from the registry's static data
(:mod:`quadctl.controllers.catalogue`); a ``--plugin`` file, or laws registered in this
process already, list the live registry instead.
"""

from __future__ import annotations

import argparse
from typing import Any

from quadctl.cli.options import add_plugin


def add_parsers(sub: Any) -> None:
    """Register ``controllers`` on an argparse sub-parser set."""
    c = sub.add_parser("controllers", help="list the controllers, their gains and sources")
    add_plugin(c, "also list the controllers of FILE")
    c.set_defaults(func=run_controllers)


def run_controllers(args: argparse.Namespace) -> int:
    """Handle ``quadctl controllers``."""
    from quadctl.controllers import CONTROLLERS
    from quadctl.controllers.catalogue import registry_summaries, shipped_summaries
    from quadctl.controllers.gain_presets import list_gain_presets

    if args.plugin:
        from quadctl.controllers.plugins import load_plugins

        load_plugins(args.plugin)
    summaries = registry_summaries() if CONTROLLERS else shipped_summaries()
    for s in summaries:
        print(f"{s.name}: {s.description}")
        print(f"  preset gains ({s.gains_source}):")
        print("    " + ", ".join(f"{k}={v:.6g}" for k, v in s.preset_gains.items()))
    print("shipped gain files (--gains NAME): " + ", ".join(list_gain_presets()))
    return 0
