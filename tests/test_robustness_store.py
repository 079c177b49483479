"""The robustness stages' store: keys from contents, checksums, the lock, hostile specs.

A changed Monte Carlo spec flies into new keys (the old flights are never mixed in), two
writers into one folder cannot both run, a spec cannot name a path outside ``--out``, bad
paths and options give one line (exit 2), ``metrics.json`` is covered by its own checksum,
and an edit to quadctl's own source (the loop) makes a campaign fly again.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from fuzz_inputs import to_toml
from test_montecarlo import _tiny, tiny_document

from quadctl.campaigns.montecarlo import FLIGHTS_DIR, run_montecarlo, stored_flights
from quadctl.campaigns.store import read_record, write_record
from quadctl.cli import main
from quadctl.runtime.outdir import LOCK_NAME

ROOT = Path(__file__).resolve().parent.parent


def _cli(argv: list[str]) -> tuple[int, list[str], str]:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(argv)
    return rc, err.getvalue().strip().splitlines(), out.getvalue()


def test_changed_spec_flies_into_new_keys_never_mixed(tmp_path: Path) -> None:
    """Another wind range: new flights, the old ones unread (and still the old spec's)."""
    calm = _tiny(flights=2)
    first = run_montecarlo(calm, tmp_path)["geometric-pid"]
    windy = _tiny(
        flights=2,
        uncertainty={
            "wind_speed": {"dist": "uniform", "low": 1.0, "high": 1.5},
            "mass": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
            "sensor_delay": {"dist": "uniform", "low": 0.005, "high": 0.02},
        },
    )
    said: list[str] = []
    second = run_montecarlo(windy, tmp_path, progress=said.append)["geometric-pid"]
    assert [f["index"] for f in second] == [0, 1]
    assert all(1.0 <= f["params"]["wind_speed"] <= 1.5 for f in second)
    assert [f["params"]["wind_speed"] for f in first] != [f["params"]["wind_speed"] for f in second]
    assert any("flown with other inputs" in line and "not reused" in line for line in said), said
    # each spec reads its own flights only; no spec file is rewritten behind either
    assert stored_flights(tmp_path, calm, "geometric-pid") == (first, 1)
    assert stored_flights(tmp_path, windy, "geometric-pid") == (second, 1)
    assert not (tmp_path / "spec.json").exists()
    assert len(list((tmp_path / FLIGHTS_DIR / "geometric-pid").iterdir())) == 2


def test_metrics_json_is_covered_by_its_checksum(tmp_path: Path) -> None:
    m = write_record(tmp_path / "r", {"status": "ok", "rms_error": 0.25, "axes": {}}, "k" * 32)
    assert read_record(tmp_path / "r") == (m, None) and m["settings_key"] == "k" * 32
    p = tmp_path / "r" / "metrics.json"
    p.write_text(p.read_text().replace("0.25", "0.125"))  # an edited value, still valid JSON
    assert read_record(tmp_path / "r") == (None, "metrics.json does not match its checksum")
    p.write_text(p.read_text()[:-5])
    assert read_record(tmp_path / "r") == (None, "metrics.json unreadable")


def _spec_file(tmp_path: Path, name: str = "tiny", file: str = "spec.toml") -> Path:
    """Write the tiny campaign of tests/test_montecarlo.py (two flights) as a TOML file."""
    p = tmp_path / file
    p.write_text(to_toml({**tiny_document(flights=2), "name": name}))
    return p


def test_two_writers_into_one_out_do_not_both_run(tmp_path: Path) -> None:
    """While another process holds ``--out``'s lock, a second writer stops at once."""
    spec, out = _spec_file(tmp_path), tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time\n"
            f"fd = os.open({str(out / LOCK_NAME)!r}, os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('held', flush=True)\ntime.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        rc, err, _ = _cli(["montecarlo", str(spec), "--out", str(out)])
    finally:
        holder.kill()
        holder.wait()
    assert rc == 2 and len(err) == 1 and "another quadctl command is writing" in err[0], err
    assert not (out / FLIGHTS_DIR).exists()  # nothing flown, nothing duplicated


def test_hostile_spec_paths_and_options_give_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "latin.toml").write_bytes(b'name = "x"\n\xe9\xff\n')
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "a-file").write_text("")
    escape = _spec_file(tmp_path, "x/../../../ESCAPE", "escape.toml")
    nomc = tmp_path / "nomc.toml"
    nomc.write_text(
        'name = "n"\n[[controllers]]\nname = "pid"\n[[scenarios]]\nscenario = "hover"\n'
    )
    good = str(_spec_file(tmp_path, file="good.toml"))
    out = ["--out", str(tmp_path / "out")]
    cases = [
        (["latin.toml", *out], "not UTF-8"),
        (["folder.toml", *out], "is a folder"),
        (["x" * 300 + ".toml", *out], "File name too long"),
        (["missing.toml", *out], "neither a shipped campaign"),
        ([str(escape), *out], "must be a safe name"),
        ([str(nomc), *out], "has no [montecarlo] section"),
        ([good, "--out", "a-file"], "exists and is not a folder"),
        ([good, "--out", "a-file/x"], "cannot write there"),
        ([good, "--flights", "0", *out], "argument --flights"),
        ([good, "--flights", "10000001", *out], "argument --flights"),
        ([good, "--max-work", "100", *out], "over the limit 100"),
        ([good, "--replay", "../x:1", *out], "--replay takes LABEL:INDEX"),
        ([good, "--replay", "nope:1", *out], "no controller labelled"),
    ]
    before = {str(p) for p in tmp_path.parent.rglob("*")}
    for argv, match in cases:
        rc, err, _ = _cli(["montecarlo", *argv])
        assert rc == 2 and len(err) == 1 and match in err[0], (argv[:3], rc, err)
        assert "internal error" not in err[0] and "Traceback" not in err[0]
    new = {str(p) for p in tmp_path.parent.rglob("*")} - before
    assert all(p.startswith(str(tmp_path / "out")) for p in new), sorted(new)[:4]
    assert not (tmp_path / "out" / FLIGHTS_DIR).exists()


CAMPAIGN = """
name = "edit"
[settings]
log_rate_hz = 50.0
[[controllers]]
name = "pid"
[[scenarios]]
scenario = "hover"
duration_s = 0.2
"""


@pytest.mark.slow
def test_an_edit_to_the_loop_source_flies_the_campaign_again(tmp_path: Path) -> None:
    """The store key holds quadctl's source hash: a changed ``sim/loop.py`` is not reused."""
    copy = tmp_path / "pkg"
    shutil.copytree(
        ROOT / "src" / "quadctl", copy / "quadctl", ignore=shutil.ignore_patterns("__pycache__")
    )
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    env = {**os.environ, "PYTHONPATH": str(copy)}

    def fly() -> dict:
        subprocess.run(
            [sys.executable, "-c", textwrap.dedent(f"""
                import quadctl
                assert quadctl.__file__.startswith({str(copy)!r}), quadctl.__file__
                from quadctl.campaigns import load_campaign, run_campaign
                run_campaign(load_campaign({str(tmp_path / "c.toml")!r}),
                             {str(tmp_path / "out")!r}, progress=False)
                """)],
            env=env,
            check=True,
            timeout=300,
        )  # fmt: skip
        return json.loads((tmp_path / "out" / "last_call.json").read_text())

    assert fly()["flown"] == {"hover__pid": "no stored result"}
    assert fly()["reused"] == ["hover__pid"]  # nothing changed: reused
    loop = copy / "quadctl" / "sim" / "loop.py"
    loop.write_text(loop.read_text() + "\n# an edit\n")
    assert fly()["flown"] == {"hover__pid": "inputs changed"}
