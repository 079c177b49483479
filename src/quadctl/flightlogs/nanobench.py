"""The NanoBench CSV (Ullah & Baca 2026): Crazyflie 2.1 flights under Vicon, 100 Hz.

One header row of column names, then one row per sample, comma separated, plain or gzip
(``.csv.gz``, recognised by its magic bytes). Units as the source states them: ``t`` [s,
host clock]; Vicon ``px py pz`` [m] and ``vx vy vz`` [m/s] in the Vicon world frame (z up),
``qx qy qz qw`` (scalar last, body FLU to world); ``imu_acc_*`` [g] and ``imu_gyro_*``
[rad/s] in the body frame FLU; ``motor_motor_m1..m4`` [PWM 0-65535]; ``pwr_pm_vbat`` [V];
setpoints ``sp_ctrltarget_x/y/z`` [m, world] and ``sp_ctrltarget_yaw`` [deg]. Frames are
converted by :mod:`quadctl.flightlogs.frames`; the other columns are not read.
"""

from __future__ import annotations

import os

import numpy as np

from quadctl.core.schema import quote
from quadctl.flightlogs import frames
from quadctl.flightlogs.defects import find_defects
from quadctl.flightlogs.files import read_log_bytes
from quadctl.flightlogs.record import FlightLogError, FlightRecord

REQUIRED = (
    "t",
    "px",
    "py",
    "pz",
    "qx",
    "qy",
    "qz",
    "qw",
    "vx",
    "vy",
    "vz",
    "imu_acc_x",
    "imu_acc_y",
    "imu_acc_z",
    "imu_gyro_x",
    "imu_gyro_y",
    "imu_gyro_z",
    "motor_motor_m1",
    "motor_motor_m2",
    "motor_motor_m3",
    "motor_motor_m4",
)
OPTIONAL = (
    "pwr_pm_vbat",
    "sp_ctrltarget_x",
    "sp_ctrltarget_y",
    "sp_ctrltarget_z",
    "sp_ctrltarget_yaw",
)
MIN_ROWS = 2


def read_nanobench_csv(path: str | os.PathLike) -> FlightRecord:
    """Read a NanoBench CSV (plain or gzip) into a :class:`FlightRecord` (NED/FRD, SI).

    Raises
    ------
    FlightLogError
        If the file cannot be read, a required column is missing, a row has the wrong
        number of fields or a value that is not a finite number (the row and column are
        named; rows count from 1, the header is row 1), times do not increase, a
        quaternion is far from unit norm, or a PWM is outside 0-65535.
    """
    data, src = read_log_bytes(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FlightLogError(f"{src}: not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise FlightLogError(f"{src}: empty file (no header row)")
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise FlightLogError(f"{src}: row 1 (header): missing column(s) {', '.join(missing)}")
    if len(set(header)) != len(header):
        raise FlightLogError(f"{src}: row 1 (header): a column name is repeated")
    rows = [line.split(",") for line in lines[1:]]
    if len(rows) < MIN_ROWS:
        raise FlightLogError(f"{src}: {len(rows)} data row(s), at least {MIN_ROWS} needed")
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise FlightLogError(
                f"{src}: row {i + 2}: {len(r)} fields, the header has {len(header)}"
            )
    wanted = [c for c in REQUIRED + OPTIONAL if c in header]
    col = {c: header.index(c) for c in wanted}
    values = _numbers(rows, [col[c] for c in wanted], wanted, src)
    v = {c: values[:, k] for k, c in enumerate(wanted)}

    t = v["t"]
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        raise FlightLogError(f"{src}: row {bad[0] + 3}: time {t[bad[0] + 1]!r} does not increase")
    q_xyzw = np.stack([v["qx"], v["qy"], v["qz"], v["qw"]], axis=1)
    norm = np.linalg.norm(q_xyzw, axis=1)
    off = np.flatnonzero(np.abs(norm - 1.0) > 0.05)
    if off.size:
        raise FlightLogError(
            f"{src}: row {off[0] + 2}: quaternion norm {norm[off[0]]:.4g} is not 1 (+-0.05)"
        )
    pwm = np.stack([v[f"motor_motor_m{i}"] for i in range(1, 5)], axis=1)
    out = np.argwhere((pwm < 0.0) | (pwm > 65535.0))
    if out.size:
        r, c = out[0]
        raise FlightLogError(
            f"{src}: row {r + 2}: motor_motor_m{c + 1} = {pwm[r, c]:.6g} outside 0-65535"
        )

    def vec(*names: str) -> np.ndarray:
        return np.stack([v[n] for n in names], axis=1)

    has_sp = all(f"sp_ctrltarget_{a}" in v for a in "xyz")
    record = FlightRecord(
        source=src,
        format="nanobench-csv",
        time_s=t - t[0],
        start_time_s=float(t[0]),
        rotor_pwm=frames.crazyflie_motors_to_quadctl(pwm),
        rate_B=frames.flu_to_frd(vec("imu_gyro_x", "imu_gyro_y", "imu_gyro_z")),
        specific_force_B=frames.accel_g_flu_to_specific_force_frd(
            vec("imu_acc_x", "imu_acc_y", "imu_acc_z")
        ),
        pos_E=frames.zup_world_to_ned(vec("px", "py", "pz")),
        vel_E=frames.zup_world_to_ned(vec("vx", "vy", "vz")),
        quat_wxyz=frames.quat_xyzw_flu_zup_to_wxyz_frd_ned(q_xyzw),
        battery_v=v.get("pwr_pm_vbat"),
        setpoint_pos_E=(
            frames.zup_world_to_ned(vec("sp_ctrltarget_x", "sp_ctrltarget_y", "sp_ctrltarget_z"))
            if has_sp
            else None
        ),
        setpoint_yaw=(
            -np.deg2rad(v["sp_ctrltarget_yaw"]) if "sp_ctrltarget_yaw" in v else None
        ),  # about z up -> about z down
    )
    return _with_defects(record)


def _with_defects(record: FlightRecord) -> FlightRecord:
    import dataclasses

    return dataclasses.replace(record, defects=tuple(find_defects(record)))


def _numbers(rows: list[list[str]], idx: list[int], names: list[str], src: str) -> np.ndarray:
    """Return the columns ``idx`` of every row as finite floats; name the first bad cell."""
    cells = [[r[i] for i in idx] for r in rows]
    try:
        values = np.array(cells, dtype=float)
    except ValueError:
        values = None
    if values is not None and np.all(np.isfinite(values)):
        return values
    for i, r in enumerate(cells):
        for k, cell in enumerate(r):
            try:
                x = float(cell)
            except ValueError:
                x = None
            if x is None or not np.isfinite(x):
                raise FlightLogError(
                    f"{src}: row {i + 2}, column {names[k]}: {quote(cell.strip())} "
                    "is not a finite number"
                ) from None
    raise FlightLogError(f"{src}: a value is not a finite number")  # unreachable in practice
