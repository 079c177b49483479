"""Disturbance-consistent feed-forward of the geometric law: the steady offset is F/k_x.

Hover at 2 m under a constant force F = (0.5, -0.3, 0) N. With ``feedforward = 1`` the
commanded frame's rates come from the commanded acceleration (the reference's, zero at
rest), so the steady offset is the static balance F/k_x (to 1 %, after 30 s: the slowest
closed-loop pole of Table 3.7 has decayed below 1e-4). With the drag-free model prediction
(``feedforward = 0``, the preset) the law is softer: 1.47 F/k_x with Tables 3.7/3.8, 1.35
with the tuned set (above 1.2: the test can fail).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import quadctl
from quadctl.dynamics.rigid_body import Disturbance

HOLD = np.array([0.0, 0.0, -2.0])
FORCE = np.array([0.5, -0.3, 0.0])


@pytest.mark.slow
@pytest.mark.parametrize("gains", ["thesis", None])
def test_steady_offset_to_a_constant_force_is_f_over_kx(flyart, gains) -> None:
    base = quadctl.get_controller("geometric").default_gains() if gains == "thesis" else None
    if base is None:  # the shipped tuned set (it ships with feedforward = 0)
        from quadctl.controllers.gain_presets import resolve_gains_path

        base = quadctl.load_gains("geometric", resolve_gains_path("geometric-tuned"))
    dist = Disturbance(
        force_E=FORCE, torque_B=np.zeros(3), force_B=np.zeros(3), t_start=np.float64(0.0)
    )
    cfg = quadctl.SimConfig(duration=30.0, log_dt=0.05)
    k_x = np.array([float(base.kx), float(base.ky)])
    ratios = []
    for ff in (1.0, 0.0):
        g = dataclasses.replace(base, feedforward=np.float64(ff))
        r = quadctl.simulate(
            "geometric", quadctl.Hover(pos_E=HOLD), gains=g, disturbance=dist,
            x0=quadctl.hover_state(flyart, pos_E=HOLD), config=cfg,
        )  # fmt: skip
        assert r.status_name == "ok"
        offset = np.asarray(r.pos_E[-1] - r.ref_pos_E[-1])[:2]  # NED, towards F
        ratios.append(offset / (FORCE[:2] / k_x))
    np.testing.assert_allclose(ratios[0], 1.0, rtol=0.01)
    assert np.all(ratios[1] > 1.2), ratios[1]
