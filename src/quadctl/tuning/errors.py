"""The tuning package's error type."""

from __future__ import annotations

from quadctl.core.errors import QuadctlError


class TuningError(QuadctlError):
    """A bad tuning input: weights file, option value, controller or axis name.

    The message is one line and names the offending item; the ``quadctl`` CLI prints it
    and exits with status 2.
    """


class WeightsError(TuningError):
    """A weights file is invalid; the message names the file, the key and the rule."""
