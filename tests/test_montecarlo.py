"""Monte Carlo stage: intervals, the schema, early stopping, a tiny resumable run, replay."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from quadctl.campaigns.montecarlo import (
    FLIGHTS_DIR,
    _fly,
    _stop,
    flight_metrics,
    intervals,
    replay_draw,
    run_montecarlo,
    stored_flights,
    summarise,
)
from quadctl.campaigns.spec import CampaignError, campaign_from_dict, load_campaign


def test_intervals_match_their_formulas():
    k, n, z = 37, 50, stats.norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    s = intervals(k, n)
    np.testing.assert_allclose(s["wilson"], (centre - half, centre + half), rtol=1e-12)
    # Clopper-Pearson: beta quantiles
    np.testing.assert_allclose(
        s["clopper_pearson"],
        (stats.beta.ppf(0.025, k, n - k + 1), stats.beta.ppf(0.975, k + 1, n - k)),
        rtol=1e-9,
    )
    assert (
        intervals(0, 10)["clopper_pearson"][0] == 0.0
        and intervals(10, 10)["clopper_pearson"][1] == 1.0
    )


TINY_MC = {
    "flights": 4,
    "batch": 2,
    "seed": 5,
    "log_rate_hz": 20.0,
    "wind": {"turbulence": True, "altitude": 2.0},
    "success": {"max_rms_error": 0.05},
    "uncertainty": {
        # light wind: a 1 s hover in 3-6 m/s of turbulence is still in its transient and is
        # judged unstable by the growth criterion (sim/assess.py), which this test is not about
        "wind_speed": {"dist": "uniform", "low": 0.0, "high": 1.5},
        "mass": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
        "sensor_delay": {"dist": "uniform", "low": 0.005, "high": 0.02},
    },
}


def tiny_document(entries=None, duration=1.0, **mc):
    """Return a campaign of a 1 s hover with a [montecarlo] section (``mc``: its keys)."""
    return {
        "name": "tiny",
        "controllers": entries or [{"name": "geometric-pid"}],
        "scenarios": [{"id": "hover", "scenario": "hover", "duration_s": duration}],
        "montecarlo": {**TINY_MC, **mc},
    }


def _tiny(entries=None, duration=1.0, **mc):
    return campaign_from_dict(tiny_document(entries, duration, **mc), "tiny")


def test_early_stopping_on_interval_width():
    mc = dataclasses.replace(_tiny().montecarlo, flights=1000, ci_width=0.1, min_flights=50)
    ok = [{"success": True}] * 60
    assert not _stop(mc, ok[:40])  # below min_flights
    assert _stop(mc, ok)  # 60/60: CP interval [0.94, 1] is 0.06 wide
    mixed = [{"success": i % 2 == 0} for i in range(60)]
    assert not _stop(mc, mixed)  # 30/60: ~0.26 wide


def _store_files(out):
    return {p: p.read_bytes() for p in sorted((out / FLIGHTS_DIR).rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_tiny_campaign_resumes_and_replays(tmp_path):
    spec = _tiny()
    res = run_montecarlo(spec, tmp_path)
    fl = res["geometric-pid"]
    assert [f["index"] for f in fl] == [0, 1, 2, 3]
    assert all(f["status"] == "ok" for f in fl)
    assert len({f["params"]["wind_speed"] for f in fl}) == 4
    # two batches of two, each one checksummed record of the store; a resume flies nothing
    # and leaves the store as it was
    before = _store_files(tmp_path)
    assert len([p for p in before if p.name == "metrics.json"]) == 2
    assert run_montecarlo(spec, tmp_path)["geometric-pid"] == fl
    assert _store_files(tmp_path) == before
    s = summarise(spec.montecarlo, fl)
    assert s["n"] == 4 and s["k"] == sum(f["success"] for f in fl)
    # replay draw 3 (slot 1 of the batch [2, 3]) in its stored batch layout: the same
    # flight bit for bit, its metrics equal to the stored ones exactly and its time
    # histories equal to that batch's row
    stored = next(f for f in stored_flights(tmp_path, spec, "geometric-pid")[0] if f["index"] == 3)
    assert stored == fl[3] and (stored["batch_size"], stored["batch_slot"]) == (2, 1)
    r, m = replay_draw(spec, "geometric-pid", 3, stored)
    assert {k: m[k] for k in stored} == stored
    batch, _ = _fly(spec, "geometric-pid", [2, 3])
    for name in ("pos_E", "vel_E", "quat_wxyz", "omega_B", "rotor_speed", "wrench"):
        np.testing.assert_array_equal(getattr(r, name), np.asarray(getattr(batch, name))[1])
    # alone (no layout): the same draw, equal to rounding (batched and single numerics)
    _, m1 = replay_draw(spec, "geometric-pid", 3)
    assert m1["params"] == stored["params"] and m1["status"] == stored["status"]
    np.testing.assert_allclose(m1["rms_error"], stored["rms_error"], rtol=1e-9)


@pytest.mark.slow
def test_chunked_batches_fly_the_flights_of_small_ones(tmp_path, monkeypatch):
    """A batch past the chunk size flies each draw as the small batches do, to round-off.

    Eight turbulent draws in one call (two host devices, each flying its four in chunks
    of three) give the same records as the same draws in four calls of two (the layout
    of batches smaller than a chunk): statuses, parameters and flags equal, every float
    within 1e-12 relative (XLA vectorises a chunk of three and a batch of two
    differently, so the last bit may differ; a replay in the stored layout is bit for
    bit, ``test_tiny_campaign_resumes_and_replays``). A last batch shorter than the
    spec's is padded to its size (one compiled function) and its padding dropped.
    """
    import quadctl.sim.api as api

    small = _tiny(flights=8, batch=2)
    res_small = run_montecarlo(small, tmp_path / "small")["geometric-pid"]
    monkeypatch.setattr(api, "DEFAULT_CHUNK", 3)
    assert api.batch_layout(8) == (3, 2)
    big = _tiny(flights=7, batch=8)  # 7 draws: one call of 8, the last slot padding
    res_big = run_montecarlo(big, tmp_path / "big")["geometric-pid"]
    assert [f["index"] for f in res_big] == list(range(7))
    assert {(f["batch_size"], f["batch_slot"]) for f in res_big} == {(8, i) for i in range(7)}
    layout = ("batch_size", "batch_slot")
    assert (len(res_small), len(res_big)) == (8, 7)
    for a, b in zip(res_small, res_big):
        assert set(a) == set(b)
        for k in set(a) - set(layout):
            if isinstance(a[k], float):
                assert b[k] == pytest.approx(a[k], rel=1e-12, abs=1e-15), k
            else:
                assert a[k] == b[k], k


@pytest.mark.parametrize(
    "change, match",
    [
        ({"controllers": []}, "montecarlo.controllers"),
        ({"controllers": ["nope"]}, "not in the campaign"),
        ({"flights": 0}, "greater than or equal to 1"),
        ({"flights": 10**7}, "less than or equal to 1000000"),
        ({"scenario": "loop-the-loop"}, "no \\[\\[scenarios\\]\\] entry"),
        ({"success": {"max_rms": 1.0}}, "unknown key"),
        ({"uncertainty": {"mass": {"dist": "uniform", "low": 1, "high": 0}}}, "below"),
        ({"uncertainty": {"mass": {"dist": "gamma"}}}, "montecarlo.uncertainty.mass.dist"),
        ({"extra": 1}, "unknown key"),
        ({"seed": 10**6}, "montecarlo.seed"),
        ({"wind_bins": [0.0, 4.0, 2.0]}, "must increase"),
        ({"max_sensor_delay_s": 0.01}, "shorter than the delays flown"),
    ],
)
def test_bad_specs(change, match):
    with pytest.raises(CampaignError, match=match):
        _tiny(**change)


def test_shipped_spec_loads():
    spec = load_campaign("robustness")
    mc = spec.montecarlo
    assert set(mc.uncertainty) == {
        "wind_speed",
        "wind_direction",
        "mass",
        "inertia",
        "motor_time_constant",
        "sensor_delay",
        "controller_rate",
    }
    # every controller with its table gains and its tuned set, each set loadable, flown by
    # the nominal run, the Monte Carlo and the fault table alike
    from quadctl.campaigns.run import resolve_gains
    from quadctl.controllers import shipped_controller_names

    names = {c.name for c in spec.controllers}
    assert names == set(shipped_controller_names())  # plugins other tests registered aside
    for name in names:
        sets = {c.label: c.gains_file for c in spec.controllers if c.name == name}
        assert set(sets) == {f"{name}-thesis", f"{name}-tuned"}
        assert sets[f"{name}-thesis"] is None and sets[f"{name}-tuned"].endswith(
            f"{name}-tuned.toml"
        )
    labels = tuple(c.label for c in spec.controllers)
    assert mc.controllers == spec.faults.controllers == labels
    assert [r.run_id for r in spec.runs] == [f"figure8-nominal__{x}" for x in labels]
    for c in spec.controllers:
        resolve_gains(c)


@pytest.mark.slow
def test_flight_status_is_judged_with_the_scenarios_envelope():
    """A hover pushed 2-5 m off its point is lost control: its envelope is 2 m, not 5 m.

    geometric-tuned (no integral action, k_x = 1.55 N/m) in 9.5-10 m/s of steady wind: the
    drag (about 4 N) pushes it about 3 m away within 3 s, well inside the default 5 m
    envelope (``DEFAULT_CRITERIA``) that Monte Carlo used to judge every flight with, and
    outside the hover's own 2 m (``Scenario.criteria``), which ``quadctl simulate`` and the
    campaigns use.
    """
    from quadctl.sim.assess import DEFAULT_CRITERIA
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    spec = _tiny(
        entries=[{"name": "geometric", "gains_file": "geometric-tuned"}],
        duration=3.0,
        flights=2,
        wind={"turbulence": False, "altitude": 2.0},
        uncertainty={"wind_speed": {"dist": "uniform", "low": 9.5, "high": 10.0}},
    )
    envelope = build_scenario("hover", load_vehicle("flyart")).criteria.position_envelope_m
    assert envelope == 2.0 < DEFAULT_CRITERIA.position_envelope_m
    r, _ = _fly(spec, "geometric", [0, 1])
    err = np.linalg.norm(np.asarray(r.pos_E) - np.asarray(r.ref_pos_E), axis=-1)
    assert np.all((err.max(axis=1) > 2.5) & (err.max(axis=1) < 4.5)), err.max(axis=1)
    assert r.status_name == ["lost_control", "lost_control"]
    for why in r.meta["status_reason"]:
        assert "beyond the 2 m envelope" in why, why
    for rec in flight_metrics(r, spec.montecarlo):
        assert rec["status"] == "lost_control" and not rec["success"]


def test_a_former_stand_alone_spec_is_told_where_its_keys_go():
    former = {"name": "old", "scenario": "hover", "flights": 4, "controllers": [{"name": "pid"}]}
    with pytest.raises(CampaignError, match=r"\['flights'\] belong in a \[montecarlo\] section"):
        campaign_from_dict(former, "old.toml")


def test_failure_reasons_add_up_to_the_failures():
    """Every failed flight is counted once: under its status, or under the bound it missed."""
    from quadctl.campaigns.montecarlo import failure_reasons

    mc = _tiny().montecarlo

    def flight(status, rms=0.0, peak=0.0, sat=0.0):
        ok = (
            status == "ok"
            and rms <= mc.max_rms_error
            and peak <= mc.max_error
            and sat <= mc.max_saturation_time
        )
        return {
            "status": status,
            "rms_error": rms,
            "max_error": peak,
            "saturation_time": sat,
            "success": ok,
        }

    over = mc.max_rms_error * 2
    flights = [
        flight("ok"),
        flight("ok", rms=over),
        flight("ok", rms=over, peak=mc.max_error * 2),  # counted under its first bound
        flight("ok", peak=mc.max_error * 2),
        flight("ok", sat=mc.max_saturation_time + 1.0),
        flight("lost_control", rms=over),
        flight("ok", rms=float("inf")),  # a non-finite error misses the bound too
    ]
    reasons = failure_reasons(mc, flights)
    assert sum(reasons.values()) == sum(not f["success"] for f in flights) == 6
    assert reasons == {
        "lost_control": 1,
        f"ok, RMS > {mc.max_rms_error:g} m": 3,
        f"ok, peak > {mc.max_error:g} m": 1,
        f"ok, saturated > {mc.max_saturation_time:g} s": 1,
    }
