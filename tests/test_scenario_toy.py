"""A new scenario is one record: registered here, flown by ``simulate`` and by a campaign."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import quadctl
from quadctl.dynamics.state import hover_state
from quadctl.sim.assess import DEFAULT_CRITERIA
from quadctl.sim.result import SimResult
from quadctl.sim.scenarios import (
    SCENARIO_TYPES,
    ScenarioError,
    build_scenario,
    criteria_overrides,
    parameters_used,
    position_scenario,
    register_scenario,
    scenario,
    scenario_names,
    scenario_type,
)

START_M, TARGET_M = 2.0, 2.5
"""The toy climbs from hover at 2 m to a hover at 2.5 m of altitude."""
TOY_ENVELOPE = dataclasses.replace(DEFAULT_CRITERIA, position_envelope_m=1.5)


def _climb(rec, vehicle, p):
    ref = quadctl.Hover(pos_E=np.array([0.0, 0.0, -TARGET_M]), yaw=np.float64(0.0))
    x0 = hover_state(vehicle, pos_E=np.array([0.0, 0.0, -START_M]))
    return scenario(rec, p, ref, x0=x0, params={"climb_m": TARGET_M - START_M})


@pytest.fixture
def toy():
    rec = register_scenario(
        position_scenario(
            "toy-climb",
            "regulation",
            "climb 0.5 m from a hover",
            _climb,
            default_duration=0.4,
            criteria=TOY_ENVELOPE,
            caption="a toy",
        )
    )
    yield rec
    del SCENARIO_TYPES[rec.name]


def test_the_record_is_all_a_new_scenario_needs(toy, flyart):
    assert "toy-climb" in scenario_names() and scenario_type("toy-climb") is toy
    assert parameters_used("toy-climb") == ()  # no amplitude, no omega default: it reads neither
    sc = build_scenario("toy-climb", flyart)
    assert sc.type is toy and sc.criteria is TOY_ENVELOPE and sc.duration == 0.4
    assert sc.axes == (0, 1, 2) and not sc.attitude_only
    assert "toy-climb: position envelope 1.5 m" in criteria_overrides()
    with pytest.raises(ScenarioError, match="does not use 'omega'"):
        build_scenario("toy-climb", flyart, omega=1.0)
    with pytest.raises(ScenarioError, match="is taken"):
        register_scenario(toy)
    with pytest.raises(ScenarioError, match="no builder"):
        register_scenario(dataclasses.replace(toy, name="toy-2", build=None))
    with pytest.raises(ScenarioError, match="'duration' must be"):
        register_scenario(dataclasses.replace(toy, name="toy-2", default_duration=0.0))
    assert "toy-2" not in scenario_names()


def test_the_toy_flies_through_simulate(toy, flyart):
    from quadctl.sim.metrics import scenario_metrics

    sc = build_scenario("toy-climb", flyart)
    cfg = quadctl.SimConfig(duration=sc.duration, log_dt=0.01)
    r = quadctl.simulate("backstepping", sc.reference, x0=sc.x0, config=cfg, criteria=sc.criteria)
    assert r.status_name == "ok"
    z = np.asarray(r.pos_E)[:, 2]
    assert z[0] == pytest.approx(-START_M, abs=1e-6)
    assert z[-1] < -START_M - 0.01  # it climbs towards the 2.5 m set-point (NED: up is -z)
    m = scenario_metrics(r, sc)
    assert set(toy.axis_metrics) <= set(m["axes"]["x"]) & set(m["axes"]["z"])  # the record's
    assert m["axes"]["z"]["peak_m"] == pytest.approx(TARGET_M - START_M, abs=1e-3)  # at t = 0


def test_the_toy_flies_through_a_campaign(toy, tmp_path):
    from quadctl.campaigns import run_campaign
    from quadctl.campaigns.spec import campaign_from_dict
    from quadctl.campaigns.tables import columns

    doc = {
        "name": "toy",
        "vehicle": "flyart",
        "settings": {"rate_hz": 1000.0, "sensor_delay_s": 0.01, "log_rate_hz": 100.0},
        "controllers": [{"name": "backstepping"}],
        "scenarios": [{"scenario": "toy-climb", "duration_s": 0.3}],
    }
    spec = campaign_from_dict(doc, "test")
    assert run_campaign(spec, tmp_path, progress=False) == {"ok": 1}
    (run,) = spec.runs
    stored = tmp_path / "runs" / run.run_id
    m = json.loads((stored / "metrics.json").read_text())
    assert m["scenario"] == "toy-climb" and m["status"] == "ok"
    assert set(toy.axis_metrics) <= set(m["axes"]["z"])
    meta = SimResult.load_npz(stored / "result.npz").meta
    assert meta["scenario_params"] == {"climb_m": TARGET_M - START_M}  # its builder's
    assert meta["config"]["duration"] == 0.3
    assert {c[1] for c in columns("toy-climb", spec) if c[1]} == {"x", "y", "z"}
