"""`quadctl campaign` with [montecarlo] and [faults]: the stages, their store, the report."""

from __future__ import annotations

import pytest

from quadctl.campaigns.fault_cases import CASE_NAMES
from quadctl.campaigns.faults_table import read_fault_survival
from quadctl.campaigns.montecarlo import FLIGHTS_DIR, read_flights
from quadctl.campaigns.spec import load_campaign
from quadctl.cli import main

# The tiny Monte Carlo of tests/test_montecarlo.py (same settings: its compiled rollout is
# shared), with the fault table of the same hover.
CAMPAIGN = """
name = "rb"
[[controllers]]
name = "geometric-pid"
[[scenarios]]
id = "hover"
scenario = "hover"
duration_s = 1.0
[montecarlo]
scenario = "hover"
flights = 4
batch = 2
seed = 5
log_rate_hz = 20.0
[montecarlo.wind]
turbulence = true
altitude = 2.0
[montecarlo.success]
max_rms_error = 0.05
[montecarlo.uncertainty]
wind_speed = { dist = "uniform", low = 0.0, high = 1.5 }
mass = { dist = "uniform", low = -0.2, high = 0.2, relative = true }
sensor_delay = { dist = "uniform", low = 0.005, high = 0.02 }
[faults]
"""


def _files(out):
    return {
        p: p.read_bytes() for p in sorted(out.rglob("metrics.json")) if "replays" not in p.parts
    }


@pytest.mark.slow
def test_campaign_with_montecarlo_writes_the_robustness_section(tmp_path, capsys):
    camp = tmp_path / "camp.toml"
    camp.write_text(CAMPAIGN)
    spec = load_campaign(camp)
    assert [r.run_id for r in spec.runs] == ["hover__geometric-pid"]
    out = tmp_path / "out"
    assert main(["campaign", str(camp), "--out", str(out), "--no-progress"]) == 0
    flights = read_flights(out, spec)["geometric-pid"]
    assert [f["index"] for f in flights] == [0, 1, 2, 3]
    assert len(list((out / FLIGHTS_DIR / "geometric-pid").iterdir())) == 2  # two batches
    by_case = {f["case"]: f for f in read_fault_survival(spec, out)}
    assert set(by_case) == set(CASE_NAMES)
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
        "Robustness: rb",
        "Clopper",
        "Fault survival",
        "dead1",
        f"quadctl montecarlo {camp} --out {out} --replay geometric-pid:",
        "mc_error_cdf",
        "mc_success_vs_wind",
    ):
        assert text in page, text
    # a second call flies nothing new and keeps every stored record as it was
    before = _files(out)
    assert main(["campaign", str(camp), "--out", str(out), "--no-progress"]) == 0
    assert _files(out) == before
    # the front door flies the same stage into the same store: nothing new either, and a
    # stored draw replays bit for bit
    assert main(["montecarlo", str(camp), "--out", str(out)]) == 0
    assert _files(out) == before and (out / "robustness.html").is_file()
    capsys.readouterr()
    assert main(["montecarlo", str(camp), "--out", str(out), "--replay", "geometric-pid:3"]) == 0
    assert "stored flight: identical metrics, bit for bit" in capsys.readouterr().out
    assert (out / "replays" / "geometric-pid-3" / "result.npz").is_file()


def test_shipped_robustness_campaign_loads():
    spec = load_campaign("robustness")
    assert spec.montecarlo is not None and spec.faults is not None
    assert len(spec.runs) == len(spec.controllers) >= 6
    assert {r.scenario for r in spec.runs} == {"figure8"}


def test_a_campaign_with_faults_only_gets_the_fault_table_alone(tmp_path):
    """[faults] without [montecarlo]: the section holds the fault table, no Monte Carlo part."""
    from quadctl.campaigns.montecarlo_report import section_context
    from quadctl.campaigns.render import render
    from quadctl.campaigns.spec import campaign_from_dict

    doc = {
        "name": "f",
        "controllers": [{"name": "pid"}],
        "scenarios": [{"id": "h", "scenario": "hover", "duration_s": 5.0}],
        "faults": {"cases": ["none", "dead1"], "max_rms_error": 0.2},
    }
    spec = campaign_from_dict(doc, "f")
    assert spec.montecarlo is None and spec.faults.max_error == 1.5  # the default bound
    flights = [
        {"label": "pid", "case": "none", "status": "ok", "rms_error": 0.01, "max_error": 0.02,
         "saturation_time": 0.0, "survived": True},
        {"label": "pid", "case": "dead1", "status": "hit_ground", "rms_error": 0.9,
         "max_error": 2.1, "saturation_time": 0.4, "survived": False},
    ]  # fmt: skip
    rb = section_context(spec, {}, tmp_path, "quadctl campaign f.toml", "", flights, level=2)
    page = render("robustness_section.html.j2", rb=rb)
    for text in ("Fault survival", "yes (0.01 m)", "no (hit_ground)", "1 s (20% of the flight)"):
        assert text in page, text
    assert "Clopper" not in page and "Worst draws" not in page and not list(tmp_path.iterdir())
