"""A controller is one record in one registry, and a plugin's record is as good as a shipped one.

The plugin is ``examples/custom_controller.py`` (a PD position loop over a PD attitude loop,
no integrators), loaded unchanged: its gains file, its gains in a campaign, ``analyze`` and
``tune`` all go through the registry.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import quadctl.controllers as registry
from quadctl.cli import main as cli_main
from quadctl.controllers import AXES, controller_names, get_controller, shipped_controller_names
from quadctl.controllers.gains import gains_to_dict
from quadctl.controllers.linearisation import jacobian_pid
from quadctl.controllers.plugins import load_plugin
from quadctl.core.errors import QuadctlError

PLUGIN = Path(__file__).resolve().parent.parent / "examples" / "custom_controller.py"
SHIPPED = tuple(shipped_controller_names())
ANALYTIC = tuple(n for n in SHIPPED if get_controller(n).linearise is not None)
"""The shipped laws with a printed (analytic) linearisation besides the jax.jacfwd default."""


@pytest.fixture(scope="module")
def my_pd():
    load_plugin(PLUGIN)
    return get_controller("my-pd")


def test_records_are_complete_and_consistent():
    assert set(SHIPPED) <= set(controller_names())
    colours = [get_controller(n).colour for n in SHIPPED]
    assert all(colours) and len(set(colours)) == len(colours)
    for name in SHIPPED:
        rec = get_controller(name)
        fields = {f.name for f in dataclasses.fields(rec.gains_type)}
        preset = gains_to_dict(rec.default_gains())
        for axis, gains in rec.tunable.items():
            assert axis in AXES
            for g in gains:  # a tunable gain is a field, its preset inside its bounds
                assert g.name in fields and g.lower <= preset[g.name] <= g.upper, (name, g)
        assert set(rec.tables) <= {"attitude", "position"}


DIFFERS = {
    "geometric": "its printed linearisation is the thesis's K_P = kR / I (3.79); jax.jacfwd of the "
    "implemented law at the preset gives K_P 103 vs 83.3 1/s^2 on roll"
}
"""Shipped laws whose printed linearisation is known to differ from their jacfwd one."""


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=DIFFERS[n]))
        if n in DIFFERS
        else n
        for n in ANALYTIC
    ],
)
def test_jacfwd_linearisation_equals_the_analytic_one(name, flyart):
    """The default (jax.jacfwd at trim) and each law's printed linearisation agree at the preset."""
    rec = get_controller(name)
    g = gains_to_dict(rec.default_gains())
    for axis in AXES:
        np.testing.assert_allclose(
            jacobian_pid(rec, axis, g, flyart),
            rec.axis_pid(axis, g, flyart),
            rtol=1e-9,
            atol=1e-9,
            err_msg=f"{name} {axis}",
        )


def test_plugin_linearisation_is_its_pd(my_pd, flyart):
    """A PD law: K_P = kp, K_D = kd (attitude: minus the plant's rotor damping per inertia)."""
    g = gains_to_dict(my_pd.default_gains())
    inertia, damping = np.asarray(flyart.inertia), np.asarray(flyart.damping)
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        kd = g["kd_att"] - damping[i] / inertia[i]
        np.testing.assert_allclose(
            my_pd.axis_pid(axis, g, flyart), (g["kp_att"], kd, 0.0), rtol=1e-9, atol=1e-12
        )
    for axis in ("x", "y", "z"):
        np.testing.assert_allclose(
            my_pd.axis_pid(axis, g, flyart), (g["kp_pos"], g["kd_pos"], 0.0), rtol=1e-9, atol=1e-12
        )


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_plugin_gains_file_is_read_and_checked(my_pd, tmp_path, capsys):
    good = _write(tmp_path / "pd.toml", 'controller = "my-pd"\n[gains]\nkp_att = 30.0\n')
    out = tmp_path / "run"
    assert (
        cli_main(
            [
                "simulate",
                "--plugin",
                str(PLUGIN),
                "--controller",
                "my-pd",
                "--gains",
                str(good),
                "--scenario",
                "pitch-step",
                "--duration",
                "1.0",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    meta = np.load(out / "log.npz", allow_pickle=False)
    assert "my-pd on pitch-step" in capsys.readouterr().out and meta is not None
    bad = _write(tmp_path / "bad.toml", "[gains]\nkp_att = -5.0\n")
    assert (
        cli_main(
            [
                "simulate",
                "--plugin",
                str(PLUGIN),
                "--controller",
                "my-pd",
                "--gains",
                str(bad),
                "--out",
                str(tmp_path / "bad"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "'kp_att'" in err and "greater than 0" in err, err  # the file, the key, the rule


def _campaign(entries: str) -> dict:
    import tomllib

    scenario = '[[scenarios]]\nscenario = "pitch-step"\namplitude_deg = 20.0\nduration_s = 3.0\n'
    return {"name": "plugin-gains", **tomllib.loads(entries + "\n" + scenario)}


def test_plugin_campaign_gains_are_validated(my_pd):
    from quadctl.campaigns.spec import campaign_from_dict

    doc = _campaign('[[controllers]]\nname = "my-pd"\ngains = {kp_att = -5.0, bogus = 1.0}\n')
    with pytest.raises(QuadctlError, match="kp_att.*1 more problem"):  # and the unknown bogus
        campaign_from_dict(doc)
    doc = _campaign('[[controllers]]\nname = "my-pd"\ngains = {kp_att = -5.0}\n')
    with pytest.raises(QuadctlError, match="kp_att"):
        campaign_from_dict(doc)


def test_plugin_flies_a_campaign_with_its_own_gains(my_pd, tmp_path):
    from quadctl.campaigns.run import run_campaign
    from quadctl.campaigns.spec import campaign_from_dict

    doc = _campaign(
        '[[controllers]]\nname = "my-pd"\n\n[[controllers]]\nname = "my-pd"\nlabel = "my-pd-soft"\n'
        "gains = {kp_att = 15.0, kd_att = 6.0}\n"
    )
    spec = campaign_from_dict(doc)
    counts = run_campaign(spec, tmp_path, progress=False)
    assert counts == {"ok": 2}
    m = {
        lab: json.loads((tmp_path / "runs" / f"pitch-step__{lab}" / "metrics.json").read_text())
        for lab in ("my-pd", "my-pd-soft")
    }
    rise = {lab: m[lab]["axes"]["pitch"]["rise_time_s"] for lab in m}
    # second-order attitude loops: kp 40, kd 10 rises faster than kp 15, kd 6 (kd above
    # includes the rotor damping the plant adds); the soft gains were flown, not the preset
    assert rise["my-pd"] < 0.8 * rise["my-pd-soft"], rise


@pytest.mark.slow
def test_plugin_analyze_and_tune(my_pd, tmp_path, capsys, monkeypatch):
    argv = ["analyze", "--model", "thesis", "--plugin", str(PLUGIN), "--controller", "my-pd"]
    assert cli_main([*argv, "--axis", "z"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.split()[:1] == ["z"])
    assert row.split()[2:5] == ["1", "1.5", "0"], row  # K_P = kp_pos, K_D = kd_pos, K_I = 0
    rc = cli_main(
        [
            "tune",
            "--plugin",
            str(PLUGIN),
            "--controller",
            "my-pd",
            "--loop",
            "attitude",
            "--axis",
            "roll",
            "--out",
            str(tmp_path / "tune"),
        ]
    )
    assert rc == 0
    text = (tmp_path / "tune" / "gains.toml").read_text()
    assert 'controller = "my-pd"' in text and "kp_att" in text and "kd_att" in text
    fixed = dataclasses.replace(get_controller("pid"), name="pid-fixed", tunable={})
    monkeypatch.setitem(registry.CONTROLLERS, "pid-fixed", fixed)  # a law with no tunable gains
    assert cli_main(["tune", "--controller", "pid-fixed", "--out", str(tmp_path / "t2")]) == 2
    assert "cannot be tuned" in capsys.readouterr().err
