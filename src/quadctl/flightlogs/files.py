"""Reading a log file's bytes safely: size limits, gzip, one-line errors."""

from __future__ import annotations

import gzip
import io
import os
import zlib

from quadctl.core.schema import read_user_bytes
from quadctl.flightlogs.record import FlightLogError

MAX_LOG_BYTES = 256 * 1024 * 1024
"""Largest log quadctl reads, after decompression [bytes]."""
GZIP_MAGIC = b"\x1f\x8b"


def read_log_bytes(path: str | os.PathLike) -> tuple[bytes, str]:
    """Return ``(content, name for messages)``; a gzip file is decompressed.

    Raises
    ------
    FlightLogError
        If the path is missing, not a regular file, too large, unreadable, or a broken gzip
        (:func:`quadctl.core.schema.read_user_bytes`).
    """
    data, src = read_user_bytes(path, FlightLogError, "log", MAX_LOG_BYTES)
    if data[:2] == GZIP_MAGIC:
        data = _gunzip(data, src)
    return data, src


def _gunzip(data: bytes, src: str) -> bytes:
    out = bytearray()
    try:
        with gzip.GzipFile(fileobj=io.BytesIO(data)) as f:
            while chunk := f.read(1 << 20):
                out += chunk
                if len(out) > MAX_LOG_BYTES:
                    raise FlightLogError(f"{src}: decompresses to more than {MAX_LOG_BYTES} bytes")
    except (OSError, EOFError, zlib.error) as exc:
        raise FlightLogError(f"{src}: broken gzip stream ({exc})") from None
    return bytes(out)
