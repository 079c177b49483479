"""`quadctl campaign` with a Monte Carlo spec: flights, fault table, the report's section."""

from __future__ import annotations

import json

import pytest

from quadctl.campaigns.faults_table import FAULT_CASES
from quadctl.campaigns.spec import load_campaign
from quadctl.cli import main

# The tiny spec of tests/test_montecarlo.py (same settings: its compiled rollout is shared).
_MC = """
name = "tiny"
scenario = "hover"
duration = 1.0
log_dt = 0.05
flights = 4
batch = 2
seed = 5
[wind]
turbulence = true
altitude = 2.0
[success]
max_rms_error = 0.05
[uncertainty]
wind_speed = { dist = "uniform", low = 0.0, high = 1.5 }
mass = { dist = "uniform", low = -0.2, high = 0.2, relative = true }
sensor_delay = { dist = "uniform", low = 0.005, high = 0.02 }
[[controllers]]
name = "geometric-pid"
"""


@pytest.mark.slow
def test_campaign_with_montecarlo_writes_the_robustness_section(tmp_path):
    (tmp_path / "tiny.toml").write_text(_MC)
    camp = tmp_path / "camp.toml"
    camp.write_text('name = "rb"\nmontecarlo = "tiny.toml"\n')  # relative to the campaign file
    spec = load_campaign(camp)
    # controllers and the nominal run come from the spec
    assert [c.label for c in spec.controllers] == ["geometric-pid"]
    assert [r.run_id for r in spec.runs] == ["hover-nominal__geometric-pid"]
    out = tmp_path / "out"
    assert main(["campaign", str(camp), "--out", str(out), "--no-progress"]) == 0
    flights = (out / "montecarlo" / "geometric-pid" / "flights.jsonl").read_text().splitlines()
    assert len(flights) == 4
    faults = json.loads((out / "montecarlo" / "faults.json").read_text())["flights"]
    by_case = {f["case"]: f for f in faults["geometric-pid"]}
    assert set(by_case) == {c.name for c in FAULT_CASES}
    # measured, and physically as expected in a hover: a speed cap above the hover speed
    # (472 rad/s) never binds, so the flight is the nominal one (error at rounding level);
    # a dead rotor brings the vehicle down
    assert by_case["none"]["survived"] and by_case["none"]["max_error"] < 0.05
    cap = by_case["cap-600"]
    assert cap["survived"] and cap["status"] == "ok" and cap["max_error"] < 1e-9
    assert not by_case["dead1"]["survived"] and by_case["dead1"]["status"] == "hit_ground"
    page = (out / "index.html").read_text()
    for text in (
        'id="robustness"',
        "Robustness: tiny",
        "Clopper",
        "Fault survival",
        "dead1",
        f"quadctl montecarlo {tmp_path / 'tiny.toml'} --out {out / 'montecarlo'} --replay "
        "geometric-pid:",
        "mc_error_cdf",
        "mc_success_vs_wind",
    ):
        assert text in page, text
    # a second call flies nothing new and keeps the stored flights
    before = (out / "montecarlo" / "geometric-pid" / "flights.jsonl").read_text()
    assert main(["campaign", str(camp), "--out", str(out), "--no-progress"]) == 0
    assert (out / "montecarlo" / "geometric-pid" / "flights.jsonl").read_text() == before


def test_shipped_robustness_campaign_loads():
    spec = load_campaign("robustness")
    assert spec.montecarlo == "robustness"
    assert len(spec.runs) == len(spec.controllers) >= 6
    assert {r.scenario for r in spec.runs} == {"figure8"}
