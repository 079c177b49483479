"""The Crazyflie SD-card binary log ("usdlog", version 2), decoded from its layout.

All integers little endian, no padding::

    header   u8 magic = 0xBC, u16 version = 2, u16 number of event types E
             E times: u16 event id, NUL-terminated name, u16 number of variables V,
                      V NUL-terminated "name(T)" strings, T a type letter
    records  until the last 4 bytes: u16 event id, u64 timestamp [us], then the values of
             that event's variables in order, each of the size its type letter gives
    trailer  u32 CRC-32 (zlib's polynomial) of every byte before it

Type letters: ``b B`` (int8, uint8), ``h H`` (int16, uint16), ``i I`` (int32, uint32),
``q Q`` (int64, uint64), ``f`` (float32), ``d`` (float64). The variables read here are
``acc.x/y/z`` [g, FLU], ``gyro.x/y/z`` [deg/s, FLU] and ``motor.m1..m4`` [PWM], of one event
that holds them all (the logs' ``fixedFrequency``).
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np

from quadctl.flightlogs import frames
from quadctl.flightlogs.defects import find_defects
from quadctl.flightlogs.files import read_log_bytes
from quadctl.flightlogs.record import FlightLogError, FlightRecord

MAGIC = 0xBC
VERSION = 2
TYPE_SIZES = {"b": 1, "B": 1, "h": 2, "H": 2, "i": 4, "I": 4, "q": 8, "Q": 8, "f": 4, "d": 8}
MAX_NAME = 128
"""Longest event or variable name [bytes]."""
ACC = ("acc.x", "acc.y", "acc.z")
GYRO = ("gyro.x", "gyro.y", "gyro.z")
MOTORS = ("motor.m1", "motor.m2", "motor.m3", "motor.m4")
RECORD_HEAD = struct.Struct("<HQ")


class _Reader:
    """Cursor over the header bytes; errors name the byte offset."""

    def __init__(self, data: bytes, src: str) -> None:
        self.data, self.src, self.pos = data, src, 0

    def fail(self, what: str, at: int | None = None) -> FlightLogError:
        return FlightLogError(f"{self.src}: byte {self.pos if at is None else at}: {what}")

    def take(self, fmt: str) -> int:
        size = struct.calcsize(fmt)
        if self.pos + size > len(self.data):
            raise self.fail("the header is truncated")
        (value,) = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return value

    def string(self) -> str:
        end = self.data.find(b"\x00", self.pos, self.pos + MAX_NAME + 1)
        if end < 0:
            raise self.fail(f"no NUL-terminated name of at most {MAX_NAME} bytes")
        raw = self.data[self.pos : end]
        try:
            text = raw.decode("ascii")
        except UnicodeDecodeError:
            raise self.fail("a name that is not ASCII") from None
        if not text.isprintable():
            raise self.fail("a name with a control character")
        self.pos = end + 1
        return text


def _header(r: _Reader) -> dict[int, tuple[str, list[tuple[str, str]]]]:
    """Event id -> (event name, [(variable, type letter)])."""
    magic = r.take("<B")
    if magic != MAGIC:
        raise r.fail(f"magic byte 0x{magic:02X}, not 0x{MAGIC:02X}: not a Crazyflie SD log", 0)
    version = r.take("<H")
    if version != VERSION:
        raise r.fail(f"format version {version}; only version {VERSION} is read", 1)
    n_events = r.take("<H")
    if not 1 <= n_events <= 256:
        raise r.fail(f"{n_events} event types (1 to 256 expected)", 3)
    events: dict[int, tuple[str, list[tuple[str, str]]]] = {}
    for _ in range(n_events):
        at = r.pos
        eid = r.take("<H")
        if eid in events:
            raise r.fail(f"event id {eid} defined twice", at)
        name = r.string()
        n_vars = r.take("<H")
        if not 1 <= n_vars <= 1024:
            raise r.fail(f"event {name!r} has {n_vars} variables (1 to 1024 expected)")
        variables = []
        for _ in range(n_vars):
            at = r.pos
            spec = r.string()
            if len(spec) < 4 or spec[-3] != "(" or spec[-1] != ")" or spec[-2] not in TYPE_SIZES:
                raise r.fail(
                    f"variable {spec[:40]!r} is not 'name(T)' with T in {''.join(TYPE_SIZES)}", at
                )
            variables.append((spec[:-3], spec[-2]))
        events[eid] = (name, variables)
    return events


def read_usdlog(path: str | os.PathLike) -> FlightRecord:
    """Read a Crazyflie SD-card log into a :class:`FlightRecord` (FRD, SI; no pose).

    Raises
    ------
    FlightLogError
        If the header is malformed, the CRC does not match, a record is truncated or has an
        unknown event id (the byte offset is named), the IMU and motor variables are not
        all in one event, timestamps go backwards, or a value is not finite.
    """
    data, src = read_log_bytes(path)
    r = _Reader(data, src)
    events = _header(r)
    if len(data) - r.pos < 4:
        raise r.fail("the file ends before its CRC-32 trailer")
    body_end = len(data) - 4
    (crc,) = struct.unpack_from("<I", data, body_end)
    if zlib.crc32(data[:body_end]) != crc:
        raise FlightLogError(
            f"{src}: byte {body_end}: CRC-32 mismatch (the file is damaged or truncated)"
        )
    wanted = ACC + GYRO + MOTORS
    target = [eid for eid, (_, vs) in events.items() if set(wanted) <= {n for n, _ in vs}]
    if not target:
        raise FlightLogError(
            f"{src}: no event holds all of {', '.join(wanted)} (found: "
            + "; ".join(f"{n}: {', '.join(v for v, _ in vs)[:120]}" for n, vs in events.values())
            + ")"
        )
    fmts = {eid: "<" + "".join(t for _, t in vs) for eid, (_, vs) in events.items()}
    sizes = {eid: struct.calcsize(f) for eid, f in fmts.items()}
    structs = {eid: struct.Struct(f) for eid, f in fmts.items()}
    tid = target[0]
    names = [n for n, _ in events[tid][1]]
    cols = [names.index(w) for w in wanted]
    stamps: list[int] = []
    rows: list[tuple] = []
    pos = r.pos
    while pos < body_end:
        if pos + RECORD_HEAD.size > body_end:
            raise FlightLogError(f"{src}: byte {pos}: record truncated (no room for its head)")
        eid, stamp = RECORD_HEAD.unpack_from(data, pos)
        if eid not in fmts:
            raise FlightLogError(f"{src}: byte {pos}: unknown event id {eid}")
        start = pos + RECORD_HEAD.size
        if start + sizes[eid] > body_end:
            raise FlightLogError(f"{src}: byte {pos}: record truncated")
        if eid == tid:
            stamps.append(stamp)
            rows.append(structs[eid].unpack_from(data, start))
        pos = start + sizes[eid]
    if len(rows) < 2:
        raise FlightLogError(f"{src}: {len(rows)} record(s) of the IMU event, at least 2 needed")
    values = np.asarray(rows, dtype=float)[:, cols]
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        raise FlightLogError(f"{src}: record {bad[0][0] + 1}: {wanted[bad[0][1]]} is not finite")
    t_us = np.asarray(stamps, dtype=np.float64)
    back = np.flatnonzero(np.diff(t_us) <= 0)
    if back.size:
        raise FlightLogError(f"{src}: record {back[0] + 2}: timestamp does not increase")
    pwm = values[:, 6:10]
    if np.any((pwm < 0) | (pwm > 65535)):
        k = int(np.argwhere((pwm < 0) | (pwm > 65535))[0][0])
        raise FlightLogError(f"{src}: record {k + 1}: a motor PWM is outside 0-65535")
    import dataclasses

    record = FlightRecord(
        source=src,
        format="crazyflie-usdlog",
        time_s=(t_us - t_us[0]) * 1e-6,
        start_time_s=float(t_us[0]) * 1e-6,
        rotor_pwm=frames.crazyflie_motors_to_quadctl(pwm),
        specific_force_B=frames.accel_g_flu_to_specific_force_frd(values[:, 0:3]),
        rate_B=frames.flu_to_frd(frames.deg_to_rad_per_s(values[:, 3:6])),
    )
    return dataclasses.replace(record, defects=tuple(find_defects(record)))
