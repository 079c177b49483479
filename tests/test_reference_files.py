"""References from files: minimum snap through waypoints, smoothing splines of samples."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.references.files import ReferenceFileError, load_reference
from quadctl.references.piecewise import evaluate, minimum_snap, smoothing_spline, snap_cost

T = np.array([0.0, 2.0, 3.5, 6.0, 7.0])
P = np.array([[0, 0, -1], [1, 0, -1.5], [1, 1, -2], [0, 1, -1], [0.5, 0.5, -1.2]], float)
YAW = np.array([0.0, 0.5, 1.0, 0.0, -0.3])


@pytest.fixture(scope="module")
def snap_ref():
    return minimum_snap(T, P, yaw=YAW)


def _left_right(ref, k):
    """Return derivatives 0..4 at joint k from the left segment's end and the right one's start."""
    b, c = np.asarray(ref.breaks), np.asarray(ref.coeffs)
    h = b[k] - b[k - 1]
    left = np.einsum("rjd,j->rd", c[:, k - 1], h ** np.arange(c.shape[2]))
    return left, c[:, k, 0]


def test_passes_through_every_waypoint_with_rest_ends(snap_ref):
    d = evaluate(snap_ref, T)
    np.testing.assert_allclose(d[:, 0, :3], P, rtol=0, atol=1e-13)
    np.testing.assert_allclose(d[:, 0, 3], YAW, rtol=0, atol=1e-13)
    for end in (0, -1):  # rest: velocity, acceleration, jerk zero at both ends
        np.testing.assert_allclose(d[end, 1:4], 0.0, atol=1e-12)


def test_continuous_to_snap_at_the_joints(snap_ref):
    for k in range(1, T.size - 1):
        left, right = _left_right(snap_ref, k)
        scale = np.max(np.abs(right), axis=1, keepdims=True) + 1.0
        np.testing.assert_allclose(left / scale, right / scale, rtol=0, atol=1e-11)


def test_derivatives_are_jvp_of_the_evaluation(snap_ref):
    f = jax.jit(snap_ref.derivatives)
    for t in (0.1, 1.99, 2.0, 3.0, 5.5, 6.9):
        d = f(jnp.float64(t))
        _, dd = jax.jvp(f, (jnp.float64(t),), (jnp.float64(1.0),))
        np.testing.assert_allclose(dd[:4], d[1:], rtol=1e-12, atol=1e-12)
    ref = jax.jit(snap_ref.at)(jnp.float64(2.7))
    d = f(jnp.float64(2.7))
    np.testing.assert_array_equal(ref.snap_E, d[4, :3])
    assert float(ref.yaw_acc) == float(d[2, 3]) and float(ref.euler[2]) == float(d[0, 3])


def test_holds_the_end_points_outside_the_interval(snap_ref):
    d = evaluate(snap_ref, np.array([-1.0, 9.0]))
    np.testing.assert_allclose(d[0, 0, :3], P[0], atol=1e-14)
    np.testing.assert_allclose(d[1, 0, :3], P[-1], atol=1e-13)
    assert np.all(d[:, 1:] == 0.0)


def test_single_segment_is_the_closed_form_rest_to_rest_septic():
    # rest-to-rest minimum snap over [0, T]: x = D (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7), s = t / T
    dur, dist = 2.5, 3.0
    ref = minimum_snap(np.array([0.0, dur]), np.array([[0.0, 0, -1], [dist, 0, -1]]))
    s = np.linspace(0.0, 1.0, 11)
    closed = dist * (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7)
    np.testing.assert_allclose(
        evaluate(ref, s * dur)[:, 0, 0], closed, rtol=0, atol=1e-12
    )  # power basis: ~100 ulp
    c = np.asarray(ref.coeffs)[0, 0, :, 0] * dur ** np.arange(8)
    np.testing.assert_allclose(c, dist * np.array([0, 0, 0, 0, 35, -84, 70, -20.0]), atol=1e-12)


def test_multi_segment_is_the_minimum_of_the_snap_cost():
    # Independent reference: the quadratic program min int snap^2 over degree-7 segments with
    # only interpolation, rest ends and C^3 joints as constraints (KKT system, dense solve).
    t, x = T, P[:, 0]
    n, K = 8, T.size - 1
    h = np.diff(t)
    Q = np.zeros((n * K, n * K))
    A, b = [], []
    for k in range(K):
        for i in range(4, n):
            for j in range(4, n):
                fi = math.prod(range(i - 3, i + 1))
                fj = math.prod(range(j - 3, j + 1))
                Q[n * k + i, n * k + j] = fi * fj * h[k] ** (i + j - 7) / (i + j - 7)

    def row(k, tau, r):
        v = np.zeros(n * K)
        for j in range(r, n):
            v[n * k + j] = math.prod(range(j - r + 1, j + 1)) * tau ** (j - r)
        return v

    for k in range(K):
        A += [row(k, 0.0, 0), row(k, h[k], 0)]
        b += [x[k], x[k + 1]]
    for r in (1, 2, 3):
        A += [row(0, 0.0, r), row(K - 1, h[-1], r)]
        b += [0.0, 0.0]
    for k in range(1, K):
        for r in (1, 2, 3):
            A.append(row(k - 1, h[k - 1], r) - row(k, 0.0, r))
            b.append(0.0)
    A, b = np.array(A), np.array(b)
    kkt = np.block([[2 * Q, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
    sol = np.linalg.solve(kkt, np.concatenate([np.zeros(n * K), b]))[: n * K].reshape(K, n)
    ref = minimum_snap(t, P)
    ours = np.asarray(ref.coeffs)[0, :, :, 0]
    np.testing.assert_allclose(ours, sol, rtol=1e-7, atol=1e-8)
    # and any feasible perturbation costs more
    cost = snap_cost(ref, slice(0, 1))
    assert cost == pytest.approx(float(sol.ravel() @ Q @ sol.ravel()), rel=1e-9)


def test_fixed_waypoint_velocity_is_met_and_snap_stays_continuous():
    vel = np.full_like(P, np.nan)
    vel[2] = [0.5, -0.25, 0.0]
    ref = minimum_snap(T, P, velocities=vel)
    d = evaluate(ref, T)
    np.testing.assert_allclose(d[2, 1, :3], vel[2], atol=1e-12)
    np.testing.assert_allclose(d[:, 0, :3], P, atol=1e-13)
    left, right = _left_right(ref, 2)
    np.testing.assert_allclose(left, right, rtol=0, atol=1e-10)


def test_smoothing_spline_of_noisy_samples_reports_its_fit():
    t = np.linspace(0.0, 10.0, 1001)
    truth = np.stack([np.sin(t), np.cos(t), -2.0 + 0.1 * t], axis=1)
    noisy = truth + 1e-3 * np.random.default_rng(0).normal(size=truth.shape)
    ref, fit = smoothing_spline(t, noisy, yaw=0.2 * t, tolerance_m=1e-3)
    assert fit.n_samples == t.size
    for a in range(3):
        assert fit.rms[a] <= 1e-3 * (1 + 1e-3)  # FITPACK's bound: sum of squares <= N tol^2
        assert fit.max[a] < 6e-3
    d = evaluate(ref, t)
    inner = slice(100, 900)  # ends of a smoothing spline are less constrained
    np.testing.assert_allclose(d[inner, 0, 0], truth[inner, 0], atol=2e-3)
    np.testing.assert_allclose(d[inner, 1, 0], np.cos(t[inner]), atol=5e-3)
    np.testing.assert_allclose(d[inner, 2, 0], -np.sin(t[inner]), atol=2e-2)
    np.testing.assert_allclose(d[inner, 1, 3], 0.2, atol=1e-6)
    b = np.asarray(ref.breaks)
    for k in range(1, b.size - 1):  # quintic: continuous to snap at the knots
        left, right = _left_right(ref, k)
        np.testing.assert_allclose(left, right, rtol=0, atol=1e-6 * (1 + np.abs(right).max()))


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_and_toml_waypoints_give_the_same_trajectory(tmp_path):
    csv = _write(
        tmp_path,
        "wp.csv",
        "# four waypoints\nt [s],x [m],y [m],z [m],yaw_deg\n"
        "0,0,0,-1,0\n3,2,0,-1.5,45\n6,2,2,-2,90\n8,0,2,-1,90\n",
    )
    toml = _write(
        tmp_path,
        "wp.toml",
        "".join(
            f"[[waypoint]]\nt = {t}\nposition = [{x}, {y}, {z}]\nyaw_deg = {w}\n\n"
            for t, x, y, z, w in (
                (0, 0, 0, -1, 0),
                (3, 2, 0, -1.5, 45),
                (6, 2, 2, -2, 90),
                (8, 0, 2, -1, 90),
            )
        ),
    )
    a, b = load_reference(csv), load_reference(toml)
    np.testing.assert_array_equal(np.asarray(a.reference.coeffs), np.asarray(b.reference.coeffs))
    np.testing.assert_allclose(
        evaluate(a.reference, np.array([3.0]))[0, 0], [2, 0, -1.5, math.pi / 4], atol=1e-13
    )
    assert a.describe()["segments"] == 3


@pytest.mark.parametrize(
    "name, text, kind, match",
    [
        (
            "a.csv",
            "t,x,y,z\n0,0,0,-1\n2,1,0,-1\n1,2,0,-1\n",
            "waypoints",
            r"a\.csv:4: time 1 s is not after",
        ),
        (
            "b.csv",
            "t,x,y,z\n0,0,0,-1\n1,nan,0,-1\n",
            "waypoints",
            r"b\.csv:3: column 'x': nan is not a finite",
        ),
        ("c.csv", "t,x,y,z\n0,0,0,-1\n", "waypoints", r"c\.csv:2: 1 waypoints given, at least 2"),
        ("d.csv", "t,x,z\n0,0,-1\n1,1,-1\n", "waypoints", r"d\.csv:1: missing column\(s\) y"),
        ("e.csv", "t,x,y,z,speed\n0,0,0,-1,1\n", "waypoints", r"e\.csv:1: unknown column 'speed'"),
        (
            "f.csv",
            "t,x,y,z\n0,0,0,-1\n1,1,0,2\n",
            "waypoints",
            r"f\.csv:3: z = 2 m is below the ground",
        ),
        (
            "g.csv",
            "t,x,y,z,vx,vy,vz\n0,0,0,-1,,,\n1,1,0,-1,1,,\n",
            "waypoints",
            r"g\.csv:3: give all three",
        ),
        ("h.csv", "t,x,y,z\n0,0,0,-1\n1,1,0\n", "waypoints", r"h\.csv:3: 3 values for 4 columns"),
        (
            "i.csv",
            "t,x,y,z\n" + "".join(f"{i},0,0,-1\n" for i in range(5)),
            "samples",
            r"i\.csv:6: 5 samples given",
        ),
        (
            "j.toml",
            "[[waypoint]]\nt = 0\nposition = [0, 0, -1]\n\n"
            "[[waypoint]]\nt = 1\nposition = [0, 0]\n",
            "waypoints",
            r"j\.toml:5: key 'position': List should have at least 3 items",
        ),
        (
            "j2.toml",
            "[[waypoint]]\nt = nan\nposition = [0, 0, -1]\n",
            "waypoints",
            r"j2\.toml:1: key 't': Input should be a finite number",
        ),
        (
            "j3.toml",
            "[[waypoint]]\nt = 0\nposition = [0, 0, -1]\nyaw = 0\nyaw_deg = 0\nspeed = 1\n",
            "waypoints",
            r"j3\.toml:1: key 'speed': unknown key",
        ),
        (
            "j4.toml",
            "[[waypoint]]\nt = 0\nposition = [0, 0, -1]\nyaw = 0\nyaw_deg = 0\n",
            "waypoints",
            r"j4\.toml:1: key '\(document\)': give yaw \[rad\] or yaw_deg \[deg\], not both",
        ),
        ("j5.toml", "waypoint = [1, 2]\n", "waypoints", r"j5\.toml: key 'waypoint\[0\]'"),
        (
            "k.toml",
            "[[waypoint]]\nt = 0\nposition = [0, 0, -1]\n"
            "[[waypoint]]\nt = 0\nposition = [1, 0, -1]\n",
            "waypoints",
            r"k\.toml:4: time 0 s is not after",
        ),
        ("l.toml", "[[waypoint]\nt = 0\n", "waypoints", r"l\.toml:1: not valid TOML"),
        ("m.json", "{}", "waypoints", r"unknown reference file type '\.json'"),
    ],
)
def test_bad_files_get_one_error_naming_file_and_line(tmp_path, name, text, kind, match):
    with pytest.raises(ReferenceFileError, match=match):
        load_reference(_write(tmp_path, name, text), kind)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ReferenceFileError, match=r"reference file .*nope\.csv not found"):
        load_reference(tmp_path / "nope.csv")


def test_a_byte_order_mark_is_accepted_as_the_toml_loaders_accept_it(tmp_path):
    body = "t,x,y,z,yaw_deg\n0,0,0,-1,0\n2,1,0,-1.5,30\n"
    plain = load_reference(_write(tmp_path, "plain.csv", body))
    marked = tmp_path / "marked.csv"
    marked.write_bytes(b"\xef\xbb\xbf" + body.encode())
    with_bom = load_reference(marked)
    np.testing.assert_array_equal(
        np.asarray(with_bom.reference.coeffs), np.asarray(plain.reference.coeffs)
    )
    toml = tmp_path / "marked.toml"
    toml.write_bytes(b"\xef\xbb\xbf" + b"[[waypoint]]\nt = 0\nposition = [0, 0, -1]\n" * 2)
    with pytest.raises(ReferenceFileError, match=r"marked\.toml:4: time 0 s is not after"):
        load_reference(toml)  # read past the mark: the defect is the second waypoint's time


@pytest.mark.parametrize(
    "text, kind, match",
    [
        # the csv module's own limit (131072 characters) would give a foreign csv.Error
        (
            "t,x,y,z\n0,0,0,-1\n1," + "1" * 131_072 + ",0,-1\n",
            "waypoints",
            r"big\.csv:3: 131079 characters, more than the 1000",
        ),
        # one point 1e-300 s after the other: the septic's coefficients overflow at t = 0
        (
            "t,x,y,z\n0,0,0,-1\n1e-300,1,0,-1\n",
            "waypoints",
            r"big\.csv:2: the trajectory is not finite at t = 0 s",
        ),
        # a denormal segment makes the minimum-snap system singular
        (
            "t,x,y,z\n0,0,0,-1\n1e-310,1,0,-1\n2,1,0,-1\n",
            "waypoints",
            r"big\.csv: no trajectory fits these waypoints",
        ),
        # samples 1e-3 s apart swinging by 1e300 m: beyond the spline and the distance bound
        (
            "t,x,y,z\n" + "".join(f"{i * 1e-3},{(-1) ** i * 1e300},0,-1\n" for i in range(10)),
            "samples",
            r"big\.csv:2: point \[1e\+300, 0.0, -1.0\] m is farther than 100000 m",
        ),
        (
            "t,x,y,z\n" + "".join(f"{i},0,0,-1\n" for i in range(10_001)),
            "waypoints",
            r"big\.csv: 10001 waypoints, more than the 10000 allowed",
        ),
    ],
)
def test_hostile_csvs_are_one_error_not_a_foreign_exception(tmp_path, text, kind, match):
    with pytest.raises(ReferenceFileError, match=match):
        load_reference(_write(tmp_path, "big.csv", text), kind)


def test_a_million_waypoints_are_refused_at_once(tmp_path):
    import time

    rows = "".join(f"{i},0,0,-1\n" for i in range(1_000_000))
    for name, text in (
        ("m.csv", "t,x,y,z\n" + rows),  # 11 MB: over the size bound
        ("m.txt", "t,x,y,z\n" + rows[:7_000_000]),  # under it: over the point bound
    ):
        start = time.perf_counter()
        with pytest.raises(ReferenceFileError, match="more than the"):
            load_reference(_write(tmp_path, name, text))
        assert time.perf_counter() - start < 5.0  # refused before any solve
    toml = "".join(f"[[waypoint]]\nt = {i}\nposition = [0, 0, -1]\n" for i in range(10_001))
    with pytest.raises(ReferenceFileError, match="10001 waypoints, more than the 10000"):
        load_reference(_write(tmp_path, "m.toml", toml))
