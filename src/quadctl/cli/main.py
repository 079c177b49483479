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
import sys

from quadctl.cli.options import Parser
from quadctl.core.errors import QuadctlError


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every sub-command registered."""
    __version__ = getattr(sys.modules.get("quadctl"), "__version__", "unknown")  # the package's own

    parser = Parser(
        prog="quadctl", description="Nonlinear quadrotor control: simulate, tune, compare."
    )
    parser.add_argument("--version", action="version", version=f"quadctl {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=Parser, metavar="COMMAND"
    )
    from quadctl.cli import simulate as simulate_cli

    simulate_cli.add_parsers(sub)
    from quadctl.cli import campaign as campaign_cli

    campaign_cli.add_parsers(sub)
    from quadctl.cli import montecarlo as montecarlo_cli

    montecarlo_cli.add_parsers(sub)
    from quadctl.cli import replay as replay_cli

    replay_cli.add_parsers(sub)
    try:
        from quadctl.cli import tune as tuning_cli
    except ImportError:  # tuning not installed in this build
        tuning_cli = None
    if tuning_cli is not None and hasattr(tuning_cli, "add_parsers"):
        tuning_cli.add_parsers(sub)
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
        args = build_parser().parse_args(argv)
        command = f"quadctl {args.command}"
        _enable_compilation_cache()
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
    except Exception as exc:  # a bug: one line, the traceback on request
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
