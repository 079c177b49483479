"""A scenario is one record (kind, axes, metrics, batching) that every consumer reads."""

from __future__ import annotations

import numpy as np
import pytest

from quadctl.references import Figure8, Hover
from quadctl.sim.scenarios import SCENARIO_TYPES, SCENARIOS, build_scenario, scenario_type

ANGLE = {"roll": 0, "pitch": 1, "yaw": 2}


@pytest.mark.parametrize("name", SCENARIOS)
def test_built_scenario_carries_its_record(name, flyart):
    sc = build_scenario(name, flyart)
    rec = SCENARIO_TYPES[name]
    assert sc.type is rec and sc.kind == rec.kind and sc.attitude_only == rec.attitude_only
    if rec.attitude_only:
        assert sc.axes == tuple(ANGLE[a] for a in rec.axes)
        excited = np.nonzero(
            np.asarray(sc.reference.step_amplitude) + np.asarray(sc.reference.sine_amplitude)
        )[0]
        assert tuple(excited) == sc.axes  # the record's axes are the ones the reference moves
    else:
        assert rec.axes == ("x", "y", "z")


def test_holding_scenarios_fly_a_hover_reference(flyart):
    """No zero-amplitude figure-8 stands in for hover."""
    for name in ("hover", "upset", "disturbance"):
        assert isinstance(build_scenario(name, flyart).reference, Hover), name
    assert isinstance(build_scenario("figure8", flyart).reference, Figure8)


def test_batch_keys_follow_the_reference_structure(flyart):
    key = {n: build_scenario(n, flyart).batch_key() for n in SCENARIOS}
    attitude = {key[n] for n in SCENARIOS if SCENARIO_TYPES[n].attitude_only}
    assert len(attitude) == 1  # every step and sine shares one rollout
    assert key["hover"] == key["upset"] == key["disturbance"] != key["figure8"]
    assert key["figure8"] == build_scenario("figure8", flyart, omega=0.5).batch_key()


def test_tables_take_their_columns_from_the_record():
    from quadctl.campaigns.spec import KNOWN_METRICS
    from quadctl.campaigns.tables import columns

    spec = type("Spec", (), {"metrics": tuple(sorted(KNOWN_METRICS))})()
    for name in SCENARIOS:
        rec = scenario_type(name)
        cols = columns(name, spec)
        per_axis = {c[1] for c in cols if c[1] is not None}
        assert per_axis == set(rec.axes) | set(rec.setpoint_axes), name
        whole = [c[2] for c in cols if c[1] is None]
        common = ["saturation_time_s", "mixer_priority", "feedforward", "status", "t_event_s"]
        assert whole == [*rec.run_metrics, *common], name
    assert (
        "recovered" in scenario_type("upset").run_metrics
        and "recovered" not in scenario_type("hover").run_metrics
    )


@pytest.mark.slow
def test_until_cuts_time_histories_only():
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig

    r = simulate(
        "backstepping", Hover(), gains="thesis", config=SimConfig(duration=0.3, log_dt=0.01)
    )
    cut = r.until(0.1)
    assert cut.t.size == 10 and cut.t[-1] == pytest.approx(0.09) and cut.pos_E.shape == (10, 3)
    assert (
        cut.status == r.status and cut.saturation_time == r.saturation_time and cut.meta == r.meta
    )
    assert r.t.size == 30  # the original is untouched
