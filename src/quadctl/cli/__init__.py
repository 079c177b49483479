"""The ``quadctl`` command line: one sub-module per command group, one entry point.

``main`` (in :mod:`quadctl.cli.main`) is the console script and holds the table of commands
(:data:`quadctl.cli.main.COMMANDS`); ``simulate`` lives in :mod:`quadctl.cli.simulate`,
``controllers`` in :mod:`quadctl.cli.controllers`, ``campaign`` in
:mod:`quadctl.cli.campaign`, ``montecarlo`` in :mod:`quadctl.cli.montecarlo`,
``tune``/``analyze`` in :mod:`quadctl.cli.tune`. A command's module is imported only when
the command line names it.
"""

from quadctl.cli.main import build_parser as build_parser, main as main
