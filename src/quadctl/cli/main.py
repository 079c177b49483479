"""``quadctl`` command line: a thin layer over the Python API.

Every user error (a :class:`quadctl.core.errors.QuadctlError`) is printed as one line on stderr
with exit status 2; no traceback reaches the user.
"""

from __future__ import annotations

import argparse
import sys

from quadctl.core.errors import QuadctlError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="quadctl", description="Nonlinear quadrotor control: simulate, tune, compare."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    from quadctl.cli import simulate as simulate_cli

    simulate_cli.add_parsers(sub)
    from quadctl.cli import campaign as campaign_cli

    campaign_cli.add_parsers(sub)
    from quadctl.cli import montecarlo as montecarlo_cli

    montecarlo_cli.add_parsers(sub)
    try:
        from quadctl.cli import tune as tuning_cli
    except ImportError:  # tuning not installed in this build
        tuning_cli = None
    if tuning_cli is not None and hasattr(tuning_cli, "add_parsers"):
        tuning_cli.add_parsers(sub)
    return parser


def _enable_compilation_cache() -> None:
    """Persistent JAX compilation cache (``quadctl.core.compilation_cache``), so a second
    invocation starts fast; says so when the folder cannot be used."""
    from quadctl.core.compilation_cache import cache_problem, enable_compilation_cache

    enable_compilation_cache()
    if cache_problem():
        print(f"quadctl: note: no compilation cache ({cache_problem()}); every run compiles afresh", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``quadctl`` console script; returns the exit status."""
    from quadctl.core.xla_flags import apply_on_import

    apply_on_import()  # done by `import quadctl` already: fast XLA:CPU loops, host devices

    parser = build_parser()
    args = parser.parse_args(argv)
    _enable_compilation_cache()
    try:
        return int(args.func(args) or 0)
    except QuadctlError as exc:
        print(f"quadctl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"quadctl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
