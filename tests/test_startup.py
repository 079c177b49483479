"""Commands that fly nothing start without JAX; the lazy command line equals the full one.

``quadctl --help``, ``--version``, ``quadctl <command> --help`` of a light command and
``quadctl controllers`` import no JAX (checked in a fresh process, not timed; the times
are in ``benchmarks/bench_startup.py``). The listing of the controllers comes from
``catalogue.json``, which must equal what the registry says.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest

from quadctl.cli.main import COMMANDS, build_parser, main

SRC = Path(__file__).resolve().parent.parent / "src"

PROBE = (
    "import sys\n"
    "from quadctl.cli import main\n"
    "rc = main(sys.argv[1:])\n"
    "print('JAX LOADED' if 'jax' in sys.modules else 'no jax', rc)\n"
)


def _fresh(*argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC), "QUADCTL_CACHE_DIR": "off"}
    return subprocess.run(
        [sys.executable, "-c", PROBE, *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["--version"], ["controllers"], ["controllers", "--help"], ["nonsense"]],
)
def test_commands_that_fly_nothing_import_no_jax(argv):
    out = _fresh(*argv)
    assert out.returncode == 0, out.stderr
    last = out.stdout.strip().splitlines()[-1]
    assert last == f"no jax {2 if argv == ['nonsense'] else 0}", out.stdout + out.stderr


def test_controllers_lists_every_shipped_law_without_jax():
    out = _fresh("controllers")
    from quadctl.controllers import shipped_controller_names

    for name in shipped_controller_names():
        assert f"\n{name}: " in "\n" + out.stdout, name
    assert "shipped gain files (--gains NAME): " in out.stdout


def test_catalogue_is_the_registry():
    from quadctl.controllers import shipped_controller_names
    from quadctl.controllers.catalogue import (
        catalogue_text,
        registry_summaries,
        shipped_summaries,
    )

    shipped = set(shipped_controller_names())
    live = [s for s in registry_summaries() if s.name in shipped]
    assert catalogue_text(shipped_summaries()) == catalogue_text(live), (
        "src/quadctl/controllers/catalogue.json is out of date: "
        "python -m quadctl.controllers.catalogue"
    )


def test_controllers_lists_a_law_registered_in_this_process(monkeypatch, capsys):
    from quadctl.controllers import CONTROLLERS, controller_names, get_controller

    controller_names()  # the registry filled
    mine = dataclasses.replace(get_controller("pid"), name="my-law", description="mine")
    monkeypatch.setitem(CONTROLLERS, "my-law", mine)
    assert main(["controllers"]) == 0
    shown = capsys.readouterr().out
    assert "my-law: mine\n" in shown and "backstepping: " in shown


def _commands(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def test_lazy_help_lists_what_the_full_parser_registers():
    full, lazy = build_parser(), build_parser(None, lazy=True)
    assert list(_commands(full).choices) == list(COMMANDS)  # the table names every command
    assert lazy.format_help() == full.format_help()  # the same summaries, in the same order


@pytest.mark.parametrize("command", list(COMMANDS))
def test_each_command_lazily_is_the_full_command(command):
    full = _commands(build_parser()).choices[command]
    lazy = _commands(build_parser(command, lazy=True)).choices[command]
    assert lazy.format_help() == full.format_help()
    assert lazy.get_default("func") is full.get_default("func") is not None
