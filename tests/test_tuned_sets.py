"""The shipped tuned gain sets: one per law, one requirement set, headers that are true.

Every built-in controller ships ``controllers/presets/<law>-tuned.toml``, made by
``quadctl tune --model sim`` with ``src/quadctl/tuning/presets/tuned-sets.toml``. For each,
a fresh linearisation of the simulated loop it was tuned on (flyart, 1 kHz, 10 ms sensor
delay: the header says so) is stable in both modes, and the margins its header prints per
axis ("after:") match the fresh ones: phase margin within 0.5 deg, gain margin within
0.1 dB, delay margin within 2 ms, crossover within 1 % (the header rounds to 0.1 deg,
0.01 dB, 0.1 ms, 0.01 rad/s; the rest leaves room for a change of frequency grid in
the analysis, not for a different loop).
"""

from __future__ import annotations

import math
import re
from functools import cache

import numpy as np
import pytest

from quadctl.controllers import CONTROLLERS, controller_names, get_controller
from quadctl.controllers.gain_presets import list_gain_presets, resolve_gains_path
from quadctl.controllers.gains import load_gains
from quadctl.sim.config import SimConfig
from quadctl.tuning.linearise import linearise
from quadctl.tuning.sampled import analyse_axes, loop_config

LAWS = [n for n in controller_names() if CONTROLLERS[n].tunable]
WEIGHTS = "src/quadctl/tuning/presets/tuned-sets.toml"
CONFIG = SimConfig()  # 1 kHz, 10 ms sensor delay: what the headers state
_AFTER = re.compile(
    r"after:\s+PM (?P<pm>-?[\d.]+) deg, GM (?P<gm>-?[\d.]+|inf) dB, DM (?P<dm>[\d.]+|inf) ms, "
    r"crossover (?P<wc>[\d.]+) rad/s"
)


def _header(law: str) -> list[str]:
    text = resolve_gains_path(f"{law}-tuned").read_text()
    return [ln[1:].strip() for ln in text.splitlines() if ln.startswith("#")]


def _stated(law: str) -> dict[str, dict[str, float]]:
    """Axis -> the margins the header prints after tuning."""
    out, axis = {}, None
    for ln in _header(law):
        head = re.match(r"(roll|pitch|yaw|x|y|z): ", ln)
        if head:
            axis = head.group(1)
        m = _AFTER.search(ln)
        if m and axis:
            out[axis] = {k: float(v) for k, v in m.groupdict().items()}
    return out


@cache
def _analysis(law: str, loop: str) -> tuple[dict, np.ndarray]:
    gains = load_gains(law, resolve_gains_path(f"{law}-tuned"))
    lin = linearise(law, "flyart", gains, loop_config(CONFIG, loop))
    return {a.axis: a for a in analyse_axes(lin, loop)}, lin


def test_every_tunable_law_ships_a_tuned_set_made_with_the_one_requirement_set():
    assert set(LAWS) >= {
        "backstepping", "integral-backstepping", "coupled-integral-backstepping",
        "geometric", "pid", "geometric-pid",
    }  # fmt: skip
    presets = set(list_gain_presets())
    for law in LAWS:
        assert f"{law}-tuned" in presets, law
        cmd = next(ln for ln in _header(law) if ln.startswith("Produced by:"))
        args = cmd.split()
        assert args[2:7] == ["quadctl", "tune", "--model", "sim", "--controller"], cmd
        assert args[7] == law, cmd
        assert args[args.index("--weights") + 1] == WEIGHTS, cmd
        assert "--gains" not in args and "--delay" not in args, cmd  # preset start, 10 ms
        assert "sensor delay 0.01 s, 1000 Hz control" in " ".join(_header(law))


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.slow
def test_header_margins_match_a_fresh_linearisation_and_the_loop_is_stable(law):
    get_controller(law)
    stated = _stated(law)
    assert set(stated) == {"roll", "pitch", "yaw", "x", "y", "z"}, stated
    for loop in ("attitude", "position"):
        rows, eig = _analysis(law, loop)
        assert all(a.stable for a in rows.values()), (law, loop)
    # position mode: every mode that reaches an output (position, attitude, rates, velocity,
    # commands) lies inside the unit circle; a disconnected integrator (an integral gain of
    # zero, e.g. lam_x = 0) is a mode at z = 1 that no output sees (attitude-only mode leaves
    # the translation itself free, so it is checked per axis above)
    lin = _analysis(law, "position")[1]
    w, v = np.linalg.eig(np.asarray(lin.A))
    c = np.asarray(lin.C)
    for k in np.flatnonzero(np.abs(w) >= 1.0 - 1e-9):
        seen = np.linalg.norm(c @ v[:, k]) / np.linalg.norm(c)
        assert seen < 1e-9, (law, w[k], seen)
    for axis, s in stated.items():
        loop = "attitude" if axis in ("roll", "pitch", "yaw") else "position"
        m = _analysis(law, loop)[0][axis].margins
        assert m.phase_margin == pytest.approx(s["pm"], abs=0.5), (law, axis)
        if math.isfinite(s["gm"]):
            assert m.gain_margin == pytest.approx(s["gm"], abs=0.1), (law, axis)
        assert 1e3 * m.delay_margin == pytest.approx(s["dm"], abs=2.0), (law, axis)
        assert m.crossover == pytest.approx(s["wc"], rel=0.01), (law, axis)
