"""A per-run controller rate (``Perturbation.control_every``) equals the static rate."""

from __future__ import annotations

import numpy as np
import pytest

from quadctl.campaigns.montecarlo import control_every
from quadctl.campaigns.spec import CampaignError, campaign_from_dict
from quadctl.references import Figure8
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig, SimError
from quadctl.sim.perturbation import Perturbation


@pytest.mark.slow
def test_held_controller_equals_the_static_rate(flyart):
    # The same 250 Hz controller, once as the compiled loop's rate (control_dt = 4 ms, the
    # throttle held over 4 RK4 steps) and once as a run-time period of 4 physics steps
    # (controller every step, its wrench held between updates): the same flight. Both
    # round the same operations in the same order except the hold, so 1e-12 m over 1 s.
    ref = Figure8(amplitude=np.float64(1.0), omega=np.float64(1.0), altitude=np.float64(2.0))
    kw = dict(vehicle=flyart, seed=0)
    r_static = simulate(
        "pid",
        ref,
        gains="thesis",
        config=SimConfig(duration=1.0, control_dt=4e-3, log_dt=0.02),
        **kw,
    )
    r_run = simulate(
        "pid",
        ref,
        gains="thesis",
        config=SimConfig(duration=1.0, log_dt=0.02),
        perturbation=Perturbation(control_every=np.int32(4)),
        **kw,
    )
    np.testing.assert_allclose(r_run.t, r_static.t, atol=1e-15)
    np.testing.assert_allclose(r_run.pos_E, r_static.pos_E, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r_run.wrench, r_static.wrench, rtol=0, atol=1e-9)


def test_controller_rate_needs_the_physics_step_and_is_rounded(flyart):
    with pytest.raises(SimError, match="control_dt = dt"):
        simulate(
            "pid",
            Figure8(amplitude=np.float64(1.0), omega=np.float64(1.0), altitude=np.float64(2.0)),
            gains="thesis",
            vehicle=flyart,
            config=SimConfig(duration=0.1, control_dt=2e-3),
            perturbation=Perturbation(control_every=np.int32(2)),
        )
    k, rate = control_every(300.0, 1e-3)  # 3.33 ms -> 3 steps -> 333.3 Hz
    assert int(k) == 3 and rate == pytest.approx(1000.0 / 3, rel=1e-12)
    assert int(control_every(5000.0, 1e-3)[0]) == 1
    base = {"name": "c", "controllers": [{"name": "pid"}], "scenarios": [{"scenario": "hover"}]}
    for bad in (
        {"dist": "uniform", "low": 0.0, "high": 500.0},
        {"dist": "normal", "mean": 500.0, "std": 50.0},
    ):
        with pytest.raises(CampaignError, match="controller_rate"):
            campaign_from_dict({**base, "montecarlo": {"uncertainty": {"controller_rate": bad}}})
