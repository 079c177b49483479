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
    try:
        from quadctl.cli import tune as tuning_cli
    except ImportError:  # tuning not installed in this build
        tuning_cli = None
    if tuning_cli is not None and hasattr(tuning_cli, "add_parsers"):
        tuning_cli.add_parsers(sub)
    return parser


def _enable_compilation_cache() -> None:
    """Persistent JAX compilation cache, so a second invocation starts fast.

    The folder is ``$QUADCTL_CACHE_DIR`` if set, else ``~/.cache/quadctl/jax``.
    """
    import os

    import jax

    path = os.environ.get("QUADCTL_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "quadctl", "jax")
    try:
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except OSError as exc:  # read-only home etc.: run uncached, and say so
        print(f"quadctl: note: no compilation cache ({exc}); every run compiles afresh", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``quadctl`` console script; returns the exit status."""
    import os

    from quadctl.core.xla_flags import enable_fast_cpu_loops

    # before JAX starts: whole simulation loops as one CPU function, one host device per
    # core (batches are sharded over them by simulate_batch)
    enable_fast_cpu_loops(host_devices=min(os.cpu_count() or 1, 8))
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
