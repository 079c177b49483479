"""The campaign runner's stages: the plan loads each input once and batches by the scenario record.

Nothing is flown here (the flights are covered by tests/test_campaign.py and the bit-identical
comparison of the thesis campaign before and after the runner became a pipeline).
"""

from __future__ import annotations

import jax
import numpy as np

import quadctl.campaigns.run as run_mod
import quadctl.vehicle
from quadctl.campaigns import load_campaign
from quadctl.campaigns.store import chunk_size, run_key
from quadctl.controllers.gains import gains_to_dict
from quadctl.sim.api import _flying_start
from quadctl.sim.scenarios import build_scenario


def test_plan_loads_each_input_once_and_batches_by_the_scenario_record(monkeypatch):
    spec = load_campaign("thesis")
    calls = {"vehicle": 0, "scenario": 0, "gains": 0}

    def counted(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)

        return wrapper

    monkeypatch.setattr(
        quadctl.vehicle, "load_vehicle", counted("vehicle", quadctl.vehicle.load_vehicle)
    )
    monkeypatch.setattr(run_mod, "scenario_for", counted("scenario", run_mod.scenario_for))
    monkeypatch.setattr(run_mod, "resolve_gains", counted("gains", run_mod.resolve_gains))
    keys = {r.run_id: run_key(spec, r) for r in spec.runs}
    plan = run_mod.plan_campaign(spec, list(spec.runs), keys)

    used_labels = {r.controller for r in spec.runs}
    assert calls == {"vehicle": 1, "scenario": len(spec.runs), "gains": len(used_labels)}
    flown = [p.run.run_id for b in plan.batches for p in b.runs]
    assert sorted(flown) == sorted(r.run_id for r in spec.runs)  # every run exactly once
    law = {c.label: c.name for c in spec.controllers}
    resolved = {c.label: run_mod.resolve_gains(c) for c in spec.controllers}
    for b in plan.batches:
        assert b.error is None and 1 <= len(b.runs) <= chunk_size()
        assert len(b.gains) == len(b.runs)
        first = b.runs[0]
        for p, g in zip(b.runs, b.gains):
            # every gain set of one law in one batch (table and tuned side by side)
            assert law[p.run.controller] == law[first.run.controller] == b.entry.name
            assert gains_to_dict(g) == gains_to_dict(resolved[p.run.controller])  # its own set
            assert p.run.feedforward == first.run.feedforward
            assert p.scenario.duration <= b.config.duration  # flown at the group's longest
            assert p.scenario.batch_key() == first.scenario.batch_key()
            assert p.key == keys[p.run.run_id]
    # a group fills its chunks before the next batch of it starts: only its last one is short;
    # all batches of a group fly one duration (one compiled rollout)
    by_group: dict[tuple, list[tuple[int, float]]] = {}
    for b in plan.batches:
        p = b.runs[0]
        group = (b.entry.name, p.run.feedforward, p.scenario.batch_key())
        by_group.setdefault(group, []).append((len(b.runs), b.duration))
    for sizes in by_group.values():
        assert all(n == chunk_size() for n, _ in sizes[:-1])
        assert len({d for _, d in sizes}) == 1
    assert len({b.compile_key for b in plan.batches}) == len(by_group)
    assert plan.work == sum(round(b.duration * spec.rate_hz) * chunk_size() for b in plan.batches)


def test_flying_start_is_one_float64_function(flyart):
    # the figure-8 starts at the reference's velocity (A omega, A omega, 0) = (1.35, 1.35, 0) m/s:
    # exact in float64 (a float32 reference evaluation would give 1.3500000238...)
    sc = build_scenario("figure8", flyart)
    x0 = sc.initial_state(flyart)
    assert np.asarray(x0.vel_E).dtype == np.float64
    np.testing.assert_array_equal(np.asarray(x0.vel_E), [1.35, 1.35, 0.0])
    with jax.enable_x64(True):
        compiled = _flying_start(flyart, sc.reference)  # what simulate() starts from
    for a, b in zip(jax.tree_util.tree_leaves(x0), jax.tree_util.tree_leaves(compiled)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # bit for bit
    upset = build_scenario("upset", flyart)
    assert upset.initial_state(flyart) is upset.x0  # a scenario's own start wins
