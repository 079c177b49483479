"""Flight-log readers: frames against hand-computed rotations, the logs against physics.

The slices in ``tests/data/real-flights`` are real Crazyflie 2.1 flights (README there).
"""

from __future__ import annotations

import gzip
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from quadctl.core.conventions import GRAVITY
from quadctl.core.errors import QuadctlError
from quadctl.core.lie import quat_wxyz_to_R, quats_to_euler_zyx
from quadctl.flightlogs import frames
from quadctl.flightlogs.defects import find_defects
from quadctl.flightlogs.read import read_flight_log
from quadctl.flightlogs.record import FlightLogError, FlightRecord

DATA = Path(__file__).parent / "data" / "real-flights"
NB_GROUND = DATA / "nanobench" / "B3_figure8_medium_rep2_rows1-50_ground.csv.gz"
NB_FLYING = DATA / "nanobench" / "B3_figure8_medium_rep2_rows1501-1700_flying.csv.gz"
CF_GROUND = DATA / "eschmann-crazyflie" / "log10_records1-200_ground.bin"
CF_FLYING = DATA / "eschmann-crazyflie" / "log10_records10159-11158.bin"
P = np.diag([1.0, -1.0, -1.0])


def test_zup_to_ned_and_flu_to_frd_flip_y_and_z() -> None:
    v = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(frames.zup_world_to_ned(v), [[1.0, -2.0, -3.0]])
    np.testing.assert_array_equal(frames.flu_to_frd(v), [[1.0, -2.0, -3.0]])


def _R_xyzw(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_quaternion_conversion_is_P_R_P_for_random_rotations() -> None:
    rng = np.random.default_rng(0)
    for q in rng.normal(size=(20, 4)):
        got = np.asarray(quat_wxyz_to_R(frames.quat_xyzw_flu_zup_to_wxyz_frd_ned(q)))
        np.testing.assert_allclose(got, P @ _R_xyzw(q) @ P, atol=1e-12)


def test_a_left_yaw_in_zup_is_a_negative_yaw_in_ned() -> None:
    """+90 deg about z up (nose from x towards y, i.e. to the left) is yaw -90 deg in NED."""
    q_xyzw = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    euler = quats_to_euler_zyx(frames.quat_xyzw_flu_zup_to_wxyz_frd_ned(q_xyzw)[None])[0]
    np.testing.assert_allclose(euler, [0.0, 0.0, -np.pi / 2], atol=1e-12)


def test_accelerometer_at_rest_is_minus_g_in_frd() -> None:
    np.testing.assert_allclose(
        frames.accel_g_flu_to_specific_force_frd(np.array([0.0, 0.0, 1.0])), [0, 0, -GRAVITY]
    )
    np.testing.assert_allclose(frames.deg_to_rad_per_s(np.array([180.0])), [np.pi])


@pytest.mark.parametrize("path", [NB_GROUND, CF_GROUND], ids=["nanobench", "usdlog"])
def test_on_the_ground_specific_force_is_minus_g(path: Path) -> None:
    """At rest the accelerometer reads (0, 0, -g) in FRD within 0.25 m/s^2 (bias, tilt)."""
    r = read_flight_log(path)
    assert np.all(r.rotor_pwm == 0.0)
    np.testing.assert_allclose(r.specific_force_B.mean(axis=0), [0, 0, -GRAVITY], atol=0.25)
    assert np.all(np.abs(r.rate_B.mean(axis=0)) < np.deg2rad(1.0))  # still: gyro bias only


def test_nanobench_record_is_ned_and_consistent() -> None:
    r = read_flight_log(NB_FLYING)
    assert r.format == "nanobench-csv" and r.has_pose and r.n == 200
    assert abs(r.dt - 0.01) < 1e-4 and r.time_s[0] == 0.0
    # flying about 1 m up: NED z negative
    assert np.all(r.pos_E[:, 2] < -0.5)
    # Vicon velocity is the derivative of Vicon position (central differences)
    dpos = (r.pos_E[2:] - r.pos_E[:-2]) / (r.time_s[2:] - r.time_s[:-2])[:, None]
    rms = np.sqrt(np.mean((dpos - r.vel_E[1:-1]) ** 2, axis=0))
    assert np.all(rms < 0.02), rms
    assert np.all(np.std(r.vel_E[:, :2], axis=0) > 0.2)  # and the slice does move
    np.testing.assert_allclose(np.linalg.norm(r.quat_wxyz, axis=1), 1.0, atol=1e-12)


def test_gyro_agrees_with_the_derivative_of_vicon_attitude() -> None:
    """Body rates 2 (q* dq/dt) from Vicon against the gyro (FRD both): same sign, same size."""
    r = read_flight_log(NB_FLYING)
    q, dt = r.quat_wxyz, r.dt
    dq = (q[2:] - q[:-2]) / (2 * dt)
    w, x, y, z = q[1:-1].T
    a, b, c, d = dq.T
    # vector part of conj(q) (x) dq
    rate = 2 * np.stack(
        [
            w * b - x * a - y * d + z * c,
            w * c + x * d - y * a - z * b,
            w * d - x * c + y * b - z * a,
        ],
        axis=1,
    )
    gyro = r.rate_B[1:-1]
    for axis in (0, 1):  # roll and pitch move in the figure-8; yaw barely
        # Vicon on gyro: the differentiated attitude is the noisier one, so it is the response
        slope = np.dot(rate[:, axis], gyro[:, axis]) / np.dot(gyro[:, axis], gyro[:, axis])
        corr = np.corrcoef(rate[:, axis], gyro[:, axis])[0, 1]
        assert 0.7 < slope < 1.3 and corr > 0.5, (axis, slope, corr)


def test_usdlog_flying_slice() -> None:
    r = read_flight_log(CF_FLYING)
    assert r.format == "crazyflie-usdlog" and not r.has_pose and r.n == 1000
    assert 0.0009 < r.dt < 0.0011  # 1 kHz
    assert np.all(r.rotor_pwm > 0) and r.battery_v is None
    # hovering on average: the specific force along z is near -g, thrust up
    assert -13.0 < r.specific_force_B[:, 2].mean() < -7.0


def _usdlog_bytes(records: list[tuple[int, int, tuple]], crc: bool = True) -> bytes:
    """Write a two-event SD log from the format description, for the decoder test."""
    head = struct.pack("<BHH", 0xBC, 2, 2)
    names = ["acc.x(f)", "acc.y(f)", "acc.z(f)", "gyro.x(f)", "gyro.y(f)", "gyro.z(f)"]
    names += [f"motor.m{i}(H)" for i in range(1, 5)]
    head += struct.pack("<H", 7) + b"imu\x00" + struct.pack("<H", len(names))
    head += b"".join(n.encode() + b"\x00" for n in names)
    head += struct.pack("<H", 9) + b"other\x00" + struct.pack("<H", 1) + b"v(d)\x00"
    body = b""
    for eid, stamp, values in records:
        fmt = "<HQ6f4H" if eid == 7 else "<HQd"
        body += struct.pack(fmt, eid, stamp, *values)
    data = head + body
    return data + struct.pack("<I", zlib.crc32(data) if crc else 0)


def test_usdlog_decoder_on_a_file_written_from_the_format(tmp_path: Path) -> None:
    imu = [
        (7, 1000 + 1000 * k, (0.0, 0.0, 1.0, 90.0, -180.0, 0.0, 100 * k, 2, 3, 4)) for k in range(3)
    ]
    path = tmp_path / "log"
    path.write_bytes(_usdlog_bytes([imu[0], (9, 1500, (3.5,)), imu[1], imu[2]]))
    r = read_flight_log(path)
    np.testing.assert_allclose(r.time_s, [0.0, 0.001, 0.002])
    np.testing.assert_allclose(r.specific_force_B[0], [0, 0, -GRAVITY])
    np.testing.assert_allclose(r.rate_B[0], [np.pi / 2, np.pi, 0.0])  # FLU -> FRD flips y
    np.testing.assert_array_equal(r.rotor_pwm[:, 1], [0, 100, 200])  # M1 is rotor 2


def test_usdlog_errors_name_the_byte(tmp_path: Path) -> None:
    good = _usdlog_bytes([(7, 1000 * k, (0.0,) * 6 + (1, 2, 3, 4)) for k in range(1, 4)])
    path = tmp_path / "log"
    path.write_bytes(good[:-10] + struct.pack("<I", zlib.crc32(good[:-10])))
    with pytest.raises(FlightLogError, match=r"byte \d+: record truncated"):
        read_flight_log(path)
    path.write_bytes(good[:-1] + b"\x00")
    with pytest.raises(FlightLogError, match="CRC-32 mismatch"):
        read_flight_log(path)
    path.write_bytes(good[:20])
    with pytest.raises(FlightLogError, match=r"byte \d+"):
        read_flight_log(path)
    path.write_bytes(_usdlog_bytes([(7, 5, (0.0,) * 6 + (1, 2, 3, 4))] * 2))
    with pytest.raises(FlightLogError, match="timestamp does not increase"):
        read_flight_log(path)


def _csv_lines() -> list[str]:
    return gzip.open(NB_GROUND, "rt").read().splitlines()


def test_csv_errors_name_the_row(tmp_path: Path) -> None:
    lines = _csv_lines()
    path = tmp_path / "f.csv"
    path.write_text("\n".join(lines[:10]) + "\n" + lines[10][:40] + "\n")
    with pytest.raises(FlightLogError, match=r"f.csv: row 11: \d+ fields"):
        read_flight_log(path)
    cells = lines[5].split(",")
    cells[1] = "abc"
    path.write_text("\n".join(lines[:5] + [",".join(cells)] + lines[6:]))
    with pytest.raises(FlightLogError, match="row 6, column px: 'abc' is not a finite number"):
        read_flight_log(path)
    path.write_text(lines[0].replace(",pz,", ",zz,") + "\n" + "\n".join(lines[1:]))
    with pytest.raises(FlightLogError, match="missing column.*pz"):
        read_flight_log(path)
    gz = tmp_path / "f.csv.gz"
    gz.write_bytes(NB_GROUND.read_bytes()[:3000])
    with pytest.raises(FlightLogError, match="broken gzip"):
        read_flight_log(gz)
    assert issubclass(FlightLogError, QuadctlError)


def test_plain_and_gzip_csv_read_alike(tmp_path: Path) -> None:
    plain = tmp_path / "g.csv"
    plain.write_text("\n".join(_csv_lines()) + "\n")
    a, b = read_flight_log(plain), read_flight_log(NB_GROUND)
    np.testing.assert_array_equal(a.quat_wxyz, b.quat_wxyz)
    np.testing.assert_array_equal(a.rotor_pwm, b.rotor_pwm)


def _synthetic(n: int = 100, **kw: np.ndarray) -> FlightRecord:
    rng = np.random.default_rng(1)
    fields = dict(
        source="synthetic",
        format="test",
        time_s=np.arange(n) * 0.01,
        rotor_pwm=40000 + 1000 * rng.random((n, 4)),
        rate_B=0.1 * rng.normal(size=(n, 3)),
        specific_force_B=rng.normal(size=(n, 3)),
        battery_v=np.linspace(4.1, 3.9, n),
    )
    fields.update(kw)
    return FlightRecord(**fields)


def test_defects_clean_data_has_none() -> None:
    assert find_defects(_synthetic()) == []


def test_defects_found() -> None:
    n = 100
    rate = 0.1 * np.random.default_rng(2).normal(size=(n, 3))
    rate[40:45, 0] = np.deg2rad(2000.0)
    pwm = 40000 + 1000 * np.random.default_rng(3).random((n, 4))
    pwm[10:30, 2] = 65535.0
    held = np.repeat(np.random.default_rng(4).normal(size=(n // 4, 3)), 4, axis=0)
    kinds = {
        (d.kind, d.channel)
        for d in find_defects(
            _synthetic(
                rate_B=rate,
                rotor_pwm=pwm,
                specific_force_B=held,
                battery_v=np.linspace(4.1, 3.0, n),
            )
        )
    }
    assert kinds == {
        ("gyro_saturated", "gyro"),
        ("motor_saturated", "rotor 3"),
        ("held", "accelerometer"),
        ("battery_sag", "battery"),
    }


def test_real_log_defects_are_reported() -> None:
    kinds = {d.kind for d in read_flight_log(NB_FLYING).defects}
    assert "battery_sag" in kinds  # about 3.1 V in this part of the flight


def test_crazyflie_motors_land_on_quadctl_rotors_of_the_same_place_and_spin() -> None:
    """Crazyflie M1..M4: front right CCW, rear right CW, rear left CCW, front left CW."""
    from quadctl.core.conventions import ROTOR_LAYOUT

    # (sign of x forward, sign of y right, spin: +1 clockwise seen from above), FRD
    crazyflie = {1: (1, 1, -1), 2: (-1, 1, 1), 3: (-1, -1, -1), 4: (1, -1, 1)}
    order = frames.crazyflie_motors_to_quadctl(np.array([1, 2, 3, 4]))
    for rotor, motor in enumerate(order):
        sx, sy, spin = ROTOR_LAYOUT[rotor]
        assert (np.sign(sx), np.sign(sy), np.sign(spin)) == crazyflie[int(motor)]
