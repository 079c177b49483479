"""``quadctl simulate --reference FILE``: four waypoints flown, logged, viewed; bad files."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from quadctl.cli import main
from quadctl.sim.mcap_log import read_mcap
from quadctl.sim.result import SimResult

FOUR = """\
[[waypoint]]
t = 0.0
position = [0.0, 0.0, -2.0]

[[waypoint]]
t = 1.0
position = [0.5, 0.0, -2.2]
yaw_deg = 20

[[waypoint]]
t = 2.0
position = [0.5, 0.5, -2.4]
yaw_deg = 40

[[waypoint]]
t = 3.0
position = [0.0, 0.5, -2.0]
yaw_deg = 40
"""


def test_simulate_flies_four_waypoints_and_writes_mcap_and_view(tmp_path, capsys):
    wp = tmp_path / "four.toml"
    wp.write_text(FOUR)
    out = tmp_path / "run"
    argv = ["simulate", "--controller", "geometric", "--reference", str(wp), "--log-rate", "200"]
    rc = main([*argv, "--mcap", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "geometric on file:four.toml" in text and "status ok" in text
    for name in ("log.npz", "log.csv", "metrics.json", "view3d.html", "log.mcap"):
        assert (out / name).stat().st_size > 0, name
    res = SimResult.load_npz(out / "log.npz")
    assert res.t[-1] == pytest.approx(5.0 - 0.005)  # 3 s of reference + 2 s to settle
    # the reference passes through the waypoints; the vehicle follows it closely
    for t, p in ((1.0, [0.5, 0.0, -2.2]), (2.0, [0.5, 0.5, -2.4]), (3.0, [0.0, 0.5, -2.0])):
        i = int(np.argmin(np.abs(res.t - t)))
        np.testing.assert_allclose(res.ref_pos_E[i], p, atol=1e-12)
        assert np.linalg.norm(res.pos_E[i] - res.ref_pos_E[i]) < 0.1  # Table 3.8 gains: ~7 cm lag
    assert np.degrees(res.euler[-1, 2]) == pytest.approx(40.0, abs=1.0)
    m = json.loads((out / "metrics.json").read_text())
    assert m["reference"]["kind"] == "waypoints" and m["reference"]["segments"] == 3
    back = read_mcap(out / "log.mcap")
    np.testing.assert_array_equal(back.pos_E, res.pos_E)
    assert "four.toml" in (out / "view3d.html").read_text()


@pytest.mark.parametrize(
    "text, kind, match",
    [
        (
            "t,x,y,z\n0,0,0,-1\n1,1,0,-1\n1,2,0,-1\n",
            "waypoints",
            r"bad\.csv:4: time 1 s is not after",
        ),
        ("t,x,y\n0,0,0\n", "waypoints", r"bad\.csv:1: missing column\(s\) z"),
        ("t,x,y,z\n0,0,0,-1\n0.1,inf,0,-1\n", "samples", r"bad\.csv:3: column 'x': inf"),
        (  # a 128 KiB field: over the csv module's limit, once an internal error (exit 1)
            "t,x,y,z\n0,0,0,-1\n1," + "0" * 128 * 1024 + ",0,-1\n",
            "waypoints",
            r"bad\.csv:3: 131079 characters, more than the 1000",
        ),
        (  # finite numbers, but the trajectory through them is not, from its first time
            "t,x,y,z\n0,0,0,-1\n1e-300,1,0,-1\n",
            "waypoints",
            r"bad\.csv:2: the trajectory is not finite at t = 0 s",
        ),
    ],
)
def test_bad_reference_file_is_one_line_error(tmp_path, capsys, text, kind, match):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    argv = [
        "simulate",
        "--reference",
        str(bad),
        "--reference-kind",
        kind,
        "--out",
        str(tmp_path / "o"),
    ]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert re.search(match, err)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow  # two compiled flights: about 15 s on a shared 2-core machine
def test_a_second_simulate_into_the_same_folder_leaves_none_of_the_first_runs_files(
    tmp_path, capsys
):
    """A waypoint run with --mcap, then a pitch step into the same --out: only the step's files.

    The user's own files there (and what a link points to) are left alone.
    """
    from quadctl.cli.simulate import SIMULATE_FILES

    wp = tmp_path / "four.toml"
    wp.write_text(FOUR)
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    elsewhere = tmp_path / "elsewhere.png"
    elsewhere.write_text("not quadctl's")
    (out / "trajectory.png").symlink_to(elsewhere)  # a link named like a plot: only it goes
    common = ["--log-rate", "100", "--rate", "500", "--delay", "0", "--out", str(out)]
    argv = ["simulate", "--reference", str(wp), "--duration", "1", "--mcap", *common]
    assert main(argv) == 0
    first = {p.name for p in out.iterdir()}
    assert {"log.mcap", "position.png", "trajectory.png", "notes.txt"} <= first
    capsys.readouterr()
    argv = ["simulate", "--scenario", "pitch-step", "--duration", "0.5", *common]
    assert main(argv) == 0
    text = capsys.readouterr().out
    written = re.search(r"^wrote (.*)$", text, re.M).group(1).split(", ")
    names = {written[0].rsplit("/", 1)[-1], *written[1:]}
    assert names <= set(SIMULATE_FILES)
    assert {p.name for p in out.iterdir()} == names | {"notes.txt"}  # no log.mcap, no position
    assert "log.mcap" not in names and "position.png" not in names
    assert "removed the previous run's log.mcap, trajectory.png, position.png" in text
    assert (out / "notes.txt").read_text() == "mine" and elsewhere.read_text() == "not quadctl's"
    assert SimResult.load_npz(out / "log.npz").meta["scenario"] == "pitch-step"


def test_a_reference_csv_with_a_byte_order_mark_flies(tmp_path, capsys):
    marked = tmp_path / "marked.csv"
    marked.write_bytes(b"\xef\xbb\xbft,x,y,z\n0,0,0,-2\n0.3,0.1,0,-2\n")
    out = tmp_path / "o"
    rc = main(["simulate", "--reference", str(marked), "--duration", "0.3", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert json.loads((out / "metrics.json").read_text())["reference"]["n_points"] == 2
