"""Error types. The CLI prints any ``QuadctlError`` as one line and exits non-zero."""

from __future__ import annotations


class QuadctlError(ValueError):
    """Base class of every user-facing error (bad file, bad parameter, bad option)."""
