"""``quadctl`` command line: a thin layer over the Python API.

One error path: a malformed command line (:class:`quadctl.cli.options.UsageError`) and
every user error (a :class:`quadctl.core.errors.QuadctlError`) are printed as one line on
stderr with exit status 2; a plugin that calls ``sys.exit`` is reported the same way; an
unexpected exception is one ``internal error`` line with status 1 (``QUADCTL_DEBUG=1``
prints its traceback). Exit status 3 means the work ran and some of it failed (a run that
did not end OK with ``--fail-on-status``, errored campaign runs).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass

from quadctl.cli.options import Parser
from quadctl.core.errors import QuadctlError


@dataclass(frozen=True)
class Command:
    """One sub-command: where it is registered, its line in ``quadctl --help``."""

    module: str
    """The cli module whose ``add_parsers(sub)`` registers it (with ``set_defaults(func=...)``)."""
    summary: str
    """Its one line in ``quadctl --help``: the ``help=`` its module gives ``add_parser``."""
    compiles: bool = True
    """Whether it runs JAX code (the persistent compilation cache is switched on first)."""


COMMANDS: dict[str, Command] = {
    "simulate": Command(
        "quadctl.cli.simulate", "fly one scenario and write its log, plots and metrics"
    ),
    "controllers": Command(
        "quadctl.cli.controllers",
        "list the controllers, their gains and sources",
        compiles=False,
    ),
    "campaign": Command(
        "quadctl.cli.campaign",
        "run a campaign (thesis, envelope or a TOML file) and write its report",
    ),
    "montecarlo": Command(
        "quadctl.cli.montecarlo",
        "fly N perturbed flights per controller (wind, turbulence, noise, parameter draws) "
        "and report success rates",
    ),
    "replay": Command(
        "quadctl.cli.replay",
        "fly a logged flight's rotor commands open loop and measure the prediction error",
    ),
    "identify": Command(
        "quadctl.cli.replay",
        "identify a vehicle (thrust map, motor lag, inertia, drag) from logged flights",
    ),
    "tune": Command(
        "quadctl.cli.tune", "structured H-infinity tuning of the backstepping laws (thesis 3.3)"
    ),
    "analyze": Command(
        "quadctl.cli.tune",
        "margins, crossover, bandwidth and unstable poles of a controller's loop",
    ),
}
"""Every sub-command, in the order ``quadctl --help`` lists them. A command's module is
imported only when the command line names it (or by :func:`build_parser` without
``lazy``), so ``quadctl --help`` and the commands that fly nothing start without JAX
(cli/README.md: how a command joins)."""


def command_of(argv: list[str]) -> str | None:
    """Return the sub-command ``argv`` names (its first word that is not an option), if any."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(command: str | None = None, *, lazy: bool = False) -> argparse.ArgumentParser:
    """Return the argument parser.

    Parameters
    ----------
    command, lazy
        ``lazy=False`` (the default): every sub-command fully registered, importing each
        command's module. ``lazy=True``: only the module of ``command`` is imported (none if
        ``command`` is None or unknown); the other commands are registered by their summary
        alone, enough for ``quadctl --help`` and for usage errors.
    """
    __version__ = getattr(sys.modules.get("quadctl"), "__version__", "unknown")  # the package's own

    parser = Parser(
        prog="quadctl", description="Nonlinear quadrotor control: simulate, tune, compare."
    )
    parser.add_argument("--version", action="version", version=f"quadctl {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=Parser, metavar="COMMAND"
    )
    wanted = COMMANDS.get(command) if command is not None else None
    loaded: set[str] = set()
    for name, spec in COMMANDS.items():
        if not lazy or (wanted is not None and wanted.module == spec.module):
            if spec.module not in loaded:
                loaded.add(spec.module)
                importlib.import_module(spec.module).add_parsers(sub)
            if name not in sub.choices:
                raise RuntimeError(f"{spec.module}.add_parsers did not register '{name}'")
        else:
            sub.add_parser(name, help=spec.summary, add_help=False)
    return parser


def _enable_compilation_cache() -> None:
    """Turn on the persistent JAX compilation cache (``quadctl.runtime.compilation_cache``).

    A second invocation then starts fast; says so when the folder cannot be used.
    """
    from quadctl.runtime.compilation_cache import cache_problem, enable_compilation_cache

    enable_compilation_cache()
    if cache_problem():
        print(
            f"quadctl: note: no compilation cache ({cache_problem()}); every run compiles afresh",
            file=sys.stderr,
        )


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``quadctl`` console script; returns the exit status."""
    from quadctl.runtime.xla_flags import apply_on_import

    apply_on_import()  # done by `import quadctl` already: fast XLA:CPU loops, host devices

    import os

    args = None
    command = "quadctl"
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        args = build_parser(command_of(argv), lazy=True).parse_args(argv)
        command = f"quadctl {args.command}"
        if COMMANDS[args.command].compiles or "jax" in sys.modules:
            _enable_compilation_cache()  # also where JAX is loaded already (a plugin's host)
        return int(args.func(args) or 0)
    except QuadctlError as exc:
        print(f"{command}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:
        if args is None:  # --help or --version: printed already
            return int(exc.code or 0) if isinstance(exc.code, int) else 2
        print(
            f"{command}: error: the command was ended by sys.exit({exc.code!r}) (called by a "
            f"plugin?)",
            file=sys.stderr,
        )
        return 2
    except Exception as exc:
        if os.environ.get("QUADCTL_DEBUG"):
            raise
        print(
            f"{command}: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
            "(set QUADCTL_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1


def _one_line(text: str, limit: int = 1000) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit] + "..."


if __name__ == "__main__":
    sys.exit(main())
