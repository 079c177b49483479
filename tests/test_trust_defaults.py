"""One default for the API and the CLI, and numbers that can be trusted.

- the delay margin of an unstable loop is 0 ("none" in the table), not (PM mod 360)/w_c;
- ``quadctl.analyze`` analyses the same model as ``quadctl analyze`` (the simulated loop);
- ``quadctl.simulate`` flies the same default gains as ``quadctl simulate`` (the shipped
  tuned set on flyart), the thesis tables stay available as ``gains="thesis"``, and the
  default flies the 0.5 rad/s figure-8.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadctl
from quadctl.cli import main
from quadctl.controllers.gain_presets import resolve_gains_path
from quadctl.controllers.gains import gains_to_dict, load_gains
from quadctl.tuning.metrics import margins
from quadctl.tuning.quasipoly import DelayTF


def _pm_row(text: str, loop: str, axis: str) -> list[str]:
    for line in text.splitlines():
        cells = line.split()
        if cells[:2] == [loop, axis]:
            return cells
    raise AssertionError(f"no row {loop} {axis} in:\n{text}")


def test_margins_of_an_unstable_loop_have_no_delay_margin() -> None:
    """L(s) = 2 / (s - 1): one gain crossover at w = sqrt(3) rad/s, arg L = -120 deg.

    PM = 60 deg; the closed loop ``1 + L = (s + 1)/(s - 1)`` has its pole at s = -1
    (stable): delay margin (60 deg)/sqrt(3) = 0.6046 s (analytic, 1e-6 s). Told that the
    loop is unstable (the caller's pole test), the same crossover gives delay margin 0,
    not the phase arithmetic.
    """
    loop = DelayTF.rational([2.0], [1.0, -1.0])
    w = np.geomspace(1e-3, 1e3, 2000)
    stable = margins(loop, w)
    assert stable.crossover == pytest.approx(math.sqrt(3.0), rel=1e-9)
    assert stable.phase_margin == pytest.approx(60.0, abs=1e-6)
    assert stable.delay_margin == pytest.approx(math.radians(60.0) / math.sqrt(3.0), abs=1e-6)
    assert margins(loop, w, stable=False).delay_margin == 0.0


@pytest.mark.slow
def test_unstable_geometric_yaw_reports_no_delay_margin(tmp_path, capsys) -> None:
    """Table 3.8 with the thesis's attitude error (attitude_error = 0) on flyart.

    Its yaw loop is unstable behind the motor lag (a pole growing at about 0.12 1/s); the
    table used to print 915 ms of delay margin for it. Now the margin is 0, the CLI's
    cell says "none", and the API gives the CLI's phase margin (same model, 1e-9 deg).
    """
    thesis_e_r = {"attitude_error": 0.0}
    yaw = quadctl.analyze("geometric", gains=thesis_e_r, axes=("yaw",))["yaw"]
    assert not yaw.stable
    assert yaw.margins.delay_margin == 0.0
    path = tmp_path / "thesis-error.toml"
    path.write_text('controller = "geometric"\n[gains]\nattitude_error = 0.0\n')
    argv = ["analyze", "--controller", "geometric", "--gains", str(path), "--loop", "attitude"]
    assert main(argv + ["--axis", "yaw"]) == 0
    row = _pm_row(capsys.readouterr().out, "attitude", "yaw")
    assert row[3] == "NO" and row[7] == "none", row
    assert float(row[5]) == pytest.approx(yaw.margins.phase_margin, abs=0.005)


def test_api_analyze_uses_the_cli_model(capsys) -> None:
    """``quadctl.analyze("pid")`` (the README's example) is ``quadctl analyze --controller pid``.

    Both linearise the simulated loop (0.01 s delay): the roll phase margin is the CLI's
    (to its printed 0.01 deg) and about 41.5 deg, not the thesis model's 18.6 deg (which
    ``model="thesis"`` still gives, 0.5 deg).
    """
    roll = quadctl.analyze("pid", axes=("roll",))["roll"]
    assert main(["analyze", "--controller", "pid", "--loop", "attitude", "--axis", "roll"]) == 0
    row = _pm_row(capsys.readouterr().out, "attitude", "roll")
    assert float(row[5]) == pytest.approx(roll.margins.phase_margin, abs=0.005)
    assert roll.margins.phase_margin == pytest.approx(41.5, abs=0.5)
    thesis = quadctl.analyze("pid", model="thesis", axes=("roll",))["roll"]
    assert thesis.margins.phase_margin == pytest.approx(18.6, abs=0.5)


def test_simulate_defaults_to_the_cli_gains_and_the_default_flies() -> None:
    """``quadctl.simulate("geometric", Figure8(0.5), 20 s)``: the CLI's default set, flying.

    The API's default is ``geometric-tuned`` on flyart, the set ``quadctl simulate`` flies
    (gain for gain); ``gains="thesis"`` flies the preset (Tables 3.7, 3.8). Both fly the
    figure-8 without the ``unstable`` status (Table 3.8's yaw pole is gone with the default
    large-angle attitude error).
    """
    cfg = quadctl.SimConfig(duration=20.0)
    r = quadctl.simulate("geometric", quadctl.Figure8(omega=0.5), config=cfg)
    assert r.status_name == "ok", r.meta.get("status_reason")
    tuned = gains_to_dict(load_gains("geometric", resolve_gains_path("geometric-tuned")))
    assert r.meta["gains"] == tuned
    t = quadctl.simulate("geometric", quadctl.Hover(), config=quadctl.SimConfig(duration=0.5),
                         gains="thesis")  # fmt: skip
    assert t.meta["gains"] == gains_to_dict(quadctl.get_controller("geometric").default_gains())
