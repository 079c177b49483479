"""Typed command-line options: each value is parsed and bounded by argparse itself.

The bounds are the library's own (``quadctl.sim.config``, ``quadctl.sim.scenarios``): one
rule for the command line, the Python API and campaign files. A bad value becomes a
:class:`UsageError`, which the one error path of :func:`quadctl.cli.main.main` prints as
one line with exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Callable, NoReturn

from quadctl.core.errors import QuadctlError


def quote(value: str) -> str:
    """Quote a bad value as error messages do (:func:`quadctl.core.schema.quote`).

    Imported on use: the schema module loads pydantic, which ``quadctl --help`` does not need.
    """
    from quadctl.core.schema import quote as schema_quote

    return schema_quote(value)


MESSAGE_LIMIT = 400
"""Longest usage-error message [characters]; argparse quotes the bad value in full."""


class UsageError(QuadctlError):
    """A malformed command line (unknown option, bad value, missing argument)."""


class DefaultsFormatter(argparse.HelpFormatter):
    """Help formatter that shows each option's default once.

    ``(default: X)`` is added to an option's help unless the help already speaks of its
    default, or there is none to show (``None``, an off flag, an empty list).
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text.lower()
            or default is None
            or default is argparse.SUPPRESS
            or isinstance(default, bool)
            or default == []
            or not action.option_strings
        ):
            return text
        shown = f"{default:g}" if isinstance(default, float) else str(default)
        return f"{text} (default: {shown.replace('%', '%%')})"


class Parser(argparse.ArgumentParser):
    """``ArgumentParser`` that raises :class:`UsageError` and shows defaults in ``--help``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """As ``argparse.ArgumentParser``, with :class:`DefaultsFormatter`."""
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage and exiting."""
        message = " ".join(message.split())
        if len(message) > MESSAGE_LIMIT:
            message = message[:MESSAGE_LIMIT] + "..."
        raise UsageError(f"{message} (see {self.prog} --help)")

    def exit(self, status: int = 0, message: str | None = None) -> NoReturn:
        """``--help`` and ``--version`` print to stdout and end with ``status``."""
        if message:
            print(message, file=sys.stdout if status == 0 else sys.stderr, end="")
        raise SystemExit(status)


def number(
    lo: float | None = None, hi: float | None = None, *, low_open: bool = False, unit: str = ""
) -> Callable[[str], float]:
    """Return an argparse ``type``: a finite float in ``[lo, hi]`` (``(lo, hi]`` if low_open)."""
    left = "(" if low_open else "["
    span = f"{left}{lo:g}, {hi:g}]" if lo is not None and hi is not None else ""
    what = f"a number in {span}{' ' + unit if unit else ''}" if span else "a finite number"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {quote(text)}") from None
        ok = math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if low_open else v >= lo
        if ok and hi is not None:
            ok = v <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {what}, got {quote(text)}")
        return v

    parse.__name__ = "number"
    return parse


def integer(lo: int, hi: int) -> Callable[[str], int]:
    """Return an argparse ``type``: an integer in ``[lo, hi]``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be an integer in [{lo}, {hi}], got {quote(text)}"
            ) from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(
                f"must be an integer in [{lo}, {hi}], got {quote(text)}"
            )
        return v

    parse.__name__ = "integer"
    return parse


def text(max_length: int = 4096) -> Callable[[str], str]:
    """Return an argparse ``type``: a non-empty string, no NUL, at most ``max_length`` chars."""

    def parse(value: str) -> str:
        if not value or "\x00" in value or len(value) > max_length:
            raise argparse.ArgumentTypeError(
                f"must be a non-empty name or path of at most {max_length} characters without "
                f"NUL, got {quote(value)}"
            )
        return value

    parse.__name__ = "text"
    return parse


def add_max_work(p: argparse.ArgumentParser) -> None:
    """Add the ``--max-work`` option (limit of physics steps x vehicles)."""
    from quadctl.sim.config import DEFAULT_MAX_WORK

    p.add_argument(
        "--max-work",
        type=number(0.0, 1e15, low_open=True),
        default=DEFAULT_MAX_WORK,
        metavar="STEPS",
        help="refuse to start when the estimated physics steps x vehicles exceed STEPS",
    )


def add_plugin(p: argparse.ArgumentParser, help_text: str) -> None:
    """Add the repeatable ``--plugin FILE`` option (a Python file defining a Controller)."""
    p.add_argument(
        "--plugin", action="append", default=[], metavar="FILE", type=text(), help=help_text
    )


def add_precision(p: argparse.ArgumentParser, what: str) -> None:
    """Add the ``--precision`` option (float64 or float32) of ``what`` (e.g. "the runs")."""
    from quadctl.sim.config import PRECISIONS

    p.add_argument(
        "--precision",
        default=PRECISIONS[0],
        choices=PRECISIONS,
        help=f"floating-point precision of {what} (float32 is faster, see docs/benchmarks.md)",
    )
