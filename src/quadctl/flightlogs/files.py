"""Reading a log file's bytes safely: size limits, gzip, one-line errors."""

from __future__ import annotations

import gzip
import io
import os
import stat
import zlib
from pathlib import Path

from quadctl.core.schema import display_path
from quadctl.flightlogs.record import FlightLogError

MAX_LOG_BYTES = 256 * 1024 * 1024
"""Largest log quadctl reads, after decompression [bytes]."""
GZIP_MAGIC = b"\x1f\x8b"


def read_log_bytes(path: str | os.PathLike) -> tuple[bytes, str]:
    """Return ``(content, name for messages)``; a gzip file is decompressed.

    Raises
    ------
    FlightLogError
        If the path is missing, not a regular file, too large, unreadable, or a broken gzip.
    """
    src = display_path(path)
    try:
        info = os.stat(path)
    except ValueError:
        raise FlightLogError(f"log file {src}: the path contains a NUL byte") from None
    except FileNotFoundError:
        raise FlightLogError(f"log file {src} not found") from None
    except OSError as exc:
        raise FlightLogError(f"log file {src}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise FlightLogError(f"log file {src}: is not a regular file")
    if info.st_size > MAX_LOG_BYTES:
        raise FlightLogError(f"log file {src}: {info.st_size} bytes, more than {MAX_LOG_BYTES}")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FlightLogError(f"log file {src}: cannot read it ({exc.strerror or exc})") from None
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
