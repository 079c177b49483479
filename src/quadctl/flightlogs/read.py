"""``read_flight_log``: one entry point; the reader is chosen from the file's content."""

from __future__ import annotations

import os

from quadctl.flightlogs.files import GZIP_MAGIC
from quadctl.flightlogs.nanobench import read_nanobench_csv
from quadctl.flightlogs.record import FlightLogError, FlightRecord
from quadctl.flightlogs.usdlog import MAGIC, read_usdlog


def read_flight_log(path: str | os.PathLike) -> FlightRecord:
    """Read a NanoBench CSV (plain or gzip) or a Crazyflie SD-card log.

    A file starting with 0xBC is an SD-card log; anything else is read as CSV.

    Raises
    ------
    FlightLogError
        If the file cannot be read by either reader (one line naming file and row or byte).
    """
    try:
        with open(path, "rb") as f:
            head = f.read(2)
    except (OSError, ValueError):
        head = b""  # the reader reports it in its own words
    if head[:1] == bytes([MAGIC]) and head != GZIP_MAGIC:
        return read_usdlog(path)
    return read_nanobench_csv(path)


__all__ = ["FlightLogError", "FlightRecord", "read_flight_log"]
