"""Structured H-inf tuning on the linearised simulated loop: position axes, the global optimum.

The "cheap loop" is the simulated loop at 200 Hz (RK4 and controller at 5 ms, the 10 ms
sensor delay two samples): the same structure as the 1 kHz loop with a third of its states,
so a brute-force grid over three gains stays within a few seconds.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from quadctl.controllers import get_controller
from quadctl.controllers.gains import load_gains
from quadctl.sim.config import SimConfig
from quadctl.tuning.sampled import frequency_grid
from quadctl.tuning.sampled_tune import tune_sampled_axis, weighted_norms
from quadctl.tuning.weights import thesis_weights

CHEAP = SimConfig(dt=0.005, sensor_delay=0.01)


@pytest.mark.slow
def test_position_tune_stabilises_the_thesis_x_cascade(flyart):
    """Table 3.3's x gains close an unstable cascade around the real attitude loop.

    Tuning (a9, a10) with the thesis's Table 3.1 weights on the position loop (attitude closed
    inside) stabilises it with classical margins.
    """
    ctrl = get_controller("backstepping")
    weights = thesis_weights("backstepping", "position")
    r = tune_sampled_axis(ctrl, flyart, ctrl.default_gains(), "x", ("a9", "a10"), weights, CHEAP,
                          n_starts=1, maxfev=60)  # fmt: skip
    assert not r.before.stable and r.gamma_before == math.inf
    assert r.after.stable and r.after.loop == "position" and r.after.channel == "M"
    assert r.after.margins.phase_margin > 30.0 and r.after.margins.gain_margin > 6.0
    assert set(r.params) == {"a9", "a10"} and r.gamma == max(r.gammas.values())
    # the reported gammas are the weighted norms of the tuned gains (independent evaluation)
    again = weighted_norms(ctrl, flyart, r.gains, CHEAP, "x", weights, frequency_grid(CHEAP.dt))
    assert again == pytest.approx(r.gammas, rel=1e-12)


@pytest.mark.slow
def test_three_parameter_tune_finds_the_grid_optimum(flyart):
    """The three-parameter tune (integral backstepping's roll) finds the grid's optimum.

    With Table 3.4's weights, the tuner's gamma from its default starts is no worse than
    the best point of a 9 x 9 x 7 log grid over the same box (within 0.5 %), nor than a
    local search started at that grid point (within 0.5 %): it finds the global optimum
    the grid brackets.
    """
    from scipy.optimize import minimize

    ctrl = get_controller("integral-backstepping")
    base = ctrl.default_gains()
    weights = thesis_weights("integral-backstepping", "attitude")
    names, box = ("a1", "a2", "lam_phi"), (0.5, 50.0)
    w = frequency_grid(CHEAP.dt, per_decade=20)

    def gamma(x: np.ndarray) -> float:
        g = dataclasses.replace(base, **dict(zip(names, np.exp(x))))
        pk = weighted_norms(ctrl, flyart, g, CHEAP, "roll", weights, w)
        return math.inf if pk is None else max(pk.values())

    r = tune_sampled_axis(ctrl, flyart, base, "roll", names, weights, CHEAP, bounds=box, seed=0,
                          per_decade=20, max_input_sensitivity=None)  # the grid's  # fmt: skip
    tuned = gamma(np.log([r.params[n] for n in names]))
    ga, gl = np.linspace(*np.log(box), 9), np.linspace(*np.log(box), 7)
    grid = [(gamma(np.array(x)), x) for x in itertools.product(ga, ga, gl)]
    best, x_best = min(grid, key=lambda t: t[0])
    assert math.isfinite(best)
    assert tuned <= best * 1.005, (r.params, tuned, best, np.exp(x_best))
    lo, hi = np.log(box)

    def penalised(x: np.ndarray) -> float:
        xc = np.clip(x, lo, hi)
        return gamma(xc) + 10.0 * float(np.sum(np.abs(x - xc)))

    local = minimize(penalised, np.array(x_best), method="Nelder-Mead", options={"maxfev": 150})
    assert tuned <= local.fun * 1.005, (r.params, tuned, local.fun, np.exp(local.x))


@pytest.mark.slow
def test_cli_tunes_an_axis_and_writes_a_gains_file_with_its_provenance(tmp_path, capsys):
    from quadctl.cli import main

    out = tmp_path / "t"
    argv = ["tune", "--model", "sim", "--controller", "backstepping", "--axis", "yaw",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = (out / "gains.toml").read_text()
    header = [ln for ln in text.splitlines() if ln.startswith("#")]
    assert header[0].startswith("# Produced by: quadctl tune --model sim --controller backstepping")
    assert any(ln.startswith("#   gamma ") for ln in header)  # gamma per requirement
    assert any("before: PM" in ln for ln in header) and any("after:  PM" in ln for ln in header)
    tuned = load_gains("backstepping", out / "gains.toml")
    preset = get_controller("backstepping").default_gains()
    assert tuned.a5 != preset.a5 and tuned.a1 == preset.a1  # only the yaw pair was tuned
    assert "yaw: a5 = " in capsys.readouterr().out
