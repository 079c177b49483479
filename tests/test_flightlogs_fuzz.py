"""Fuzzing the flight-log readers: 1,000 mutated files each, no exception but quadctl's own.

Each file starts from a real slice (``tests/data/real-flights``) and is damaged: bytes
flipped, cut, inserted or deleted, CSV cells replaced by hostile text (NaN, inf, huge,
empty, non-ASCII), rows dropped or duplicated; for the binary log the CRC-32 trailer is
recomputed in half the cases, so the damage reaches the decoder behind the checksum.
Every file is either read (then its record is sound: finite, increasing time) or refused
with a ``FlightLogError`` of one line.
"""

from __future__ import annotations

import collections
import gzip
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings, strategies as st

from quadctl.flightlogs.read import read_flight_log
from quadctl.flightlogs.record import FlightLogError

DATA = Path(__file__).parent / "data" / "real-flights"
CSV_LINES = (
    gzip.open(DATA / "nanobench" / "B3_figure8_medium_rep2_rows1-50_ground.csv.gz", "rt")
    .read()
    .splitlines()[:10]
)
USD = (DATA / "eschmann-crazyflie" / "log10_records1-200_ground.bin").read_bytes()
USD = USD[: 129 + 40 * 50]  # header and 40 records
USD = USD + struct.pack("<I", zlib.crc32(USD))
FILES = 1000
HOSTILE_CELLS = [
    "",
    "nan",
    "inf",
    "-inf",
    "1e309",
    "abc",
    "1,2",
    "é",
    "\x00",
    "0x10",
    " ",
    "1e-320",
    "65536",
    "-1",
]


@st.composite
def csv_files(draw: st.DrawFn) -> bytes:
    lines = list(CSV_LINES)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["cell", "drop", "dup", "cut", "header", "bytes"]))
        i = draw(st.integers(0, len(lines) - 1)) if lines else 0
        if op == "cell" and lines:
            cells = lines[i].split(",")
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = draw(st.one_of(st.sampled_from(HOSTILE_CELLS), st.text(max_size=5)))
            lines[i] = ",".join(cells)
        elif op == "drop" and lines:
            del lines[i]
        elif op == "dup" and lines:
            lines.insert(i, lines[i])
        elif op == "cut" and lines:
            lines[i] = lines[i][: draw(st.integers(0, len(lines[i])))]
        elif op == "header" and lines:
            lines[0] = lines[0].replace(draw(st.sampled_from(["px", "qw", "t,", "motor"])), "x")
    data = ("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")
    if draw(st.booleans()):
        data = _damage(draw, data)
    if draw(st.booleans()):
        data = gzip.compress(data, mtime=0)
        if draw(st.integers(0, 3)) == 0:
            data = _damage(draw, data)
    return data


def _damage(draw: st.DrawFn, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete"]))
        k = draw(st.integers(0, max(len(b) - 1, 0)))
        if op == "flip" and b:
            b[k] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del b[k:]
        elif op == "insert":
            b[k:k] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del b[k : k + draw(st.integers(1, 8))]
    return bytes(b)


@st.composite
def usdlog_files(draw: st.DrawFn) -> bytes:
    data = _damage(draw, USD)
    if draw(st.booleans()) and len(data) >= 4:  # re-sign, so the damage passes the CRC
        data = data[:-4] + struct.pack("<I", zlib.crc32(data[:-4]))
    return data


def _classify(data: bytes, path: Path) -> str:
    path.write_bytes(data)
    try:
        r = read_flight_log(path)
    except FlightLogError as exc:
        assert "\n" not in str(exc) and str(path.name) in str(exc), str(exc)
        return "refused"
    arrays = [
        a for a in (r.time_s, r.rotor_pwm, r.rate_B, r.specific_force_B, r.pos_E) if a is not None
    ]
    assert all(np.all(np.isfinite(a)) for a in arrays)
    assert np.all(np.diff(r.time_s) > 0)
    return "read"


@pytest.mark.parametrize("kind", ["csv", "usdlog"])
def test_flightlog_fuzz_only_quadctl_errors(kind: str, tmp_path: Path) -> None:
    outcomes: collections.Counter = collections.Counter()
    strategy = csv_files() if kind == "csv" else usdlog_files()
    path = tmp_path / ("log.csv" if kind == "csv" else "log")

    @seed(20261222)
    @settings(
        max_examples=FILES,
        database=None,
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(data=strategy)
    def run(data: bytes) -> None:
        outcomes[_classify(data, path)] += 1

    run()
    assert sum(outcomes.values()) >= FILES
    assert outcomes["refused"] > FILES // 4 and outcomes["read"] > 0, dict(outcomes)
