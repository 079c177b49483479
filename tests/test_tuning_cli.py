"""CLI tests of ``quadctl tune`` and ``quadctl analyze``.

``quadctl tune`` / ``quadctl analyze`` through ``quadctl.cli.main``, weights files and
error handling (every bad input is a one-line TuningError, exit status 2).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from quadctl.cli import main
from quadctl.controllers import shipped_controller_names
from quadctl.controllers.gains import gains_to_dict, load_gains
from quadctl.tuning import TuningError, load_weights_file, thesis_weights, tune_loop

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_tune_writes_report_plot_and_a_loadable_gains_file(tmp_path: Path, capsys) -> None:
    """Tune writes report plot and a loadable gains file.

    Tuning the pitch axis writes pitch_sigma.png, report.txt and gains.toml; the gains
    file loads with load_gains and holds the tuned a3, a4 (as printed, 4 significant
    digits) and the thesis's values elsewhere (exactly: copied from the preset).
    """
    out = tmp_path / "bs"
    rc = main(["tune", "--controller", "backstepping", "--loop", "attitude", "--axis", "pitch",
               "--out", str(out)])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert "Table 3.2" in text and "PM[deg]" in text
    assert (out / "pitch_sigma.png").read_bytes()[:8] == PNG_MAGIC
    assert (out / "report.txt").read_text().startswith("quadctl tune")
    g = gains_to_dict(load_gains("backstepping", out / "gains.toml"))
    assert g["a1"] == 6.271 and g["a10"] == 7.88  # untouched: thesis preset
    row = next(line for line in text.splitlines() if line.startswith("a3 "))
    assert f"{g['a3']:.4g}" in row
    assert g["a3"] != 6.271


@pytest.mark.slow
def test_tune_position_cascade_with_user_weights(tmp_path: Path, capsys) -> None:
    """Tune position cascade with user weights.

    A weights file with a transfer-function KS weight and a per-axis override is used
    (its source is printed) and the position loop is tuned on the real cascade.
    """
    wf = tmp_path / "w.toml"
    wf.write_text(
        "[S]\nwB = 0.1\n[KS]\nnum = [1.0, 18.09]\nden = [3.0, 180.9]\n"
        "[axis.x.T]\nwB = 0.3\nM = 1.5\n"
    )
    out = tmp_path / "pos"
    rc = main(["tune", "--controller", "backstepping", "--loop", "position", "--axis", "x",
               "--inner", "cascade", "--weights", str(wf), "--out", str(out)])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert str(wf) in text and "inner attitude loop = real attitude loop" in text
    assert "wBT = 0.3 rad/s, M = 1.5" in text  # the per-axis override reached the report
    assert "cascade" in text
    g = gains_to_dict(load_gains("backstepping", out / "gains.toml"))
    assert 0.01 <= g["a9"] <= 100 and 0.01 <= g["a10"] <= 100


@pytest.mark.parametrize("controller", shipped_controller_names())
def test_analyze_every_controller(controller: str, capsys) -> None:
    """Analyze prints one row per axis (plus the unit-gain rows of x and y)."""
    assert main(["analyze", "--controller", controller, "--model", "thesis"]) == 0
    text = capsys.readouterr().out
    for ax in ("roll", "pitch", "yaw", "x", "y", "z"):
        assert any(line.startswith(ax + " ") for line in text.splitlines()), ax


def test_analyze_reads_a_gains_file(tmp_path: Path, capsys) -> None:
    """A gains file's values reach the linearisation: a1 = a2 = 2 gives K_P = 5, K_D = 4."""
    f = tmp_path / "g.toml"
    f.write_text('controller = "backstepping"\n[gains]\na1 = 2.0\na2 = 2.0\n')
    assert (
        main(
            [
                "analyze",
                "--controller",
                "backstepping",
                "--gains",
                str(f),
                "--axis",
                "roll",
                "--model",
                "thesis",
            ]
        )
        == 0
    )
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("roll"))
    assert row.split()[2:4] == ["5", "4"]


@pytest.mark.parametrize(
    "argv",
    [
        ["tune", "--controller", "backstepping", "--delay", "-0.01"],
        ["tune", "--controller", "backstepping", "--delay", "abc"],
        ["tune", "--controller", "no-such-law"],
        ["tune", "--controller", "backstepping", "--loop", "altitude"],
        ["tune", "--controller", "backstepping", "--loop", "attitude", "--axis", "x"],
        ["tune", "--controller", "backstepping", "--loop", "position", "--inner", "none"],
        ["tune", "--controller", "backstepping", "--weights", "/nonexistent/w.toml"],
        ["analyze", "--controller", "pid-of-doom"],
        ["analyze", "--controller", "backstepping", "--gains", "/nonexistent/g.toml"],
        ["analyze", "--controller", "backstepping", "--delay", "nan"],
        ["analyze", "--controller", "geometric", "--vehicle", "no-such-vehicle"],
        ["analyze", "--controller", "backstepping", "--delay", "0.0105"],
        ["analyze", "--controller", "backstepping", "--model", "exact"],
        ["analyze", "--controller", "pid-of-doom", "--model", "thesis"],
        ["analyze", "--controller", "pid", "--loop", "altitude"],
    ],
)
def test_bad_inputs_exit_2_with_one_line(argv: list[str], capsys) -> None:
    """Each bad option value gives exit status 2 and a single error line on stderr."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0]


def test_gains_file_of_another_controller_is_refused(tmp_path: Path) -> None:
    """A gains file for integral-backstepping given to backstepping: TuningError."""
    f = tmp_path / "g.toml"
    f.write_text('controller = "integral-backstepping"\n[gains]\na1 = 2.0\n')
    from quadctl.cli.tune import _gains

    with pytest.raises(TuningError, match="integral-backstepping"):
        _gains("backstepping", str(f))


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("[S\nwB = 1", "not valid TOML"),
        ("[Q]\nwB = 1.0\n", "key 'Q': unknown key"),
        ("[S]\nwB = -3.0\n", "key 'S.wB': Input should be greater than 0"),
        ("[S]\nwB = 3.0\nnum = [1.0]\n", "either"),
        ("[T]\nnum = [1.0]\nden = [1.0, -2.0]\n", "left half-plane"),
        ("[T]\nnum = [1.0, 0.0, 0.0]\nden = [1.0, 2.0]\n", "proper"),
        ("[KS]\nnum = [1.0]\n", "both"),
        ("[axis.pitch.S]\nwB = 2.0\n", "unknown axis"),
        ("[S]\nenabled = false\n[T]\nenabled = false\n[KS]\nenabled = false\n", "disabled"),
        ("[S]\nwB = true\n", "key 'S.wB': Input should be a valid number"),
    ],
)
def test_bad_weights_files_raise_tuning_error(tmp_path: Path, content: str, match: str) -> None:
    """Malformed weights files are refused with a message naming the problem."""
    f = tmp_path / "w.toml"
    f.write_text(content)
    with pytest.raises(TuningError, match=match):
        load_weights_file(f, thesis_weights("backstepping", "position"), ("x", "y", "z"))


def test_weights_file_overrides_only_what_it_names(tmp_path: Path) -> None:
    """[S] wB = 5 keeps M and A of the base (exact copies), [T] enabled = false drops T."""
    f = tmp_path / "w.toml"
    f.write_text("[S]\nwB = 5.0\n[T]\nenabled = false\n")
    base = thesis_weights("backstepping", "attitude")
    ws = load_weights_file(f, base, ("roll", "pitch", "yaw"))["yaw"]
    assert ws.specs["S"].w == 5.0 and ws.specs["S"].M == base.specs["S"].M
    assert ws.T is None and [n for n, _ in ws.items()] == ["S", "KS"]


def test_api_rejects_bad_values(monkeypatch) -> None:
    """The Python API raises TuningError too (negative delay, unknown loop or axis)."""
    with pytest.raises(TuningError, match="delay"):
        tune_loop("backstepping", "attitude", delay=-1.0)
    with pytest.raises(TuningError, match="loop"):
        tune_loop("backstepping", "yaw")
    with pytest.raises(TuningError, match="axis"):
        tune_loop("backstepping", "attitude", axes=("z",))
    import quadctl.controllers as registry

    fixed = dataclasses.replace(registry.get_controller("geometric"), name="fixed", tunable={})
    monkeypatch.setitem(registry.CONTROLLERS, "fixed", fixed)  # a law with no tunable gains
    with pytest.raises(TuningError, match="cannot be tuned"):
        tune_loop("fixed", "attitude")


@pytest.mark.slow
def test_analyze_answers_from_the_simulated_loop_for_pid_and_a_plugin(
    tmp_path: Path, capsys
) -> None:
    """The default model is the linearised simulated loop.

    Pid and a plugin law get rows, a gains file's values reach it, and the plots are written.
    """
    assert (
        main(["analyze", "--controller", "pid", "--loop", "attitude", "--plots", str(tmp_path)])
        == 0
    )
    text = capsys.readouterr().out
    rows = {ln.split()[1]: ln.split() for ln in text.splitlines() if ln.startswith("attitude ")}
    assert set(rows) == {"roll", "pitch", "yaw"} and all(r[3] == "yes" for r in rows.values())
    assert "sensor delay 0.01 s (10 samples)" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "attitude_bode.png",
        "attitude_nyquist.png",
        "attitude_sigma.png",
    ]
    g = tmp_path / "g.toml"
    g.write_text('controller = "pid"\n[gains]\nkp_phi = 10.0\n')
    assert (
        main(
            [
                "analyze",
                "--controller",
                "pid",
                "--loop",
                "attitude",
                "--axis",
                "roll",
                "--gains",
                str(g),
            ]
        )
        == 0
    )
    row = next(
        ln.split() for ln in capsys.readouterr().out.splitlines() if ln.startswith("attitude ")
    )
    assert float(row[4]) < float(rows["roll"][4])  # lower kp: lower crossover
    plugin = Path(__file__).resolve().parent.parent / "examples" / "custom_controller.py"
    assert (
        main(["analyze", "--plugin", str(plugin), "--controller", "my-pd", "--loop", "attitude"])
        == 0
    )
    assert sum(ln.startswith("attitude ") for ln in capsys.readouterr().out.splitlines()) == 3
