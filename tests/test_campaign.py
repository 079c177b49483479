"""Campaigns: validation before any run, resume equals an uninterrupted run, metrics
against analytic signals, and the HTML report in a real headless browser."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from quadctl.campaigns import CampaignError, build_report, load_campaign, run_campaign
from quadctl.campaigns.spec import campaign_from_dict
from quadctl.sim.metrics import sine_metrics, step_metrics

SMALL = {
    "name": "small",
    "vehicle": "flyart",
    "settings": {"rate_hz": 1000.0, "sensor_delay_s": 0.01, "log_rate_hz": 100.0},
    "controllers": [{"name": "backstepping"}, {"name": "backstepping", "label": "soft", "gains": {"a3": 3.0, "a4": 3.0}}],
    "scenarios": [
        {"id": "ps", "scenario": "pitch-step", "amplitude_deg": 20.0, "duration_s": 1.5},
        {"id": "ys", "scenario": "yaw-step", "amplitude_deg": 20.0, "duration_s": 1.0},
        {"id": "sine", "scenario": "pitch-sine", "amplitude_deg": 10.0, "omega_rad_s": [2.0, 4.0], "duration_s": 4.0,
         "controllers": ["backstepping"]},
    ],
}


def _doc(**changes):
    d = json.loads(json.dumps(SMALL))
    d.update(changes)
    return d


@pytest.mark.parametrize(
    "doc, match",
    [
        (_doc(colour="red"), "unknown key"),
        (_doc(controllers=[{"name": "nope"}]), "unknown controller 'nope'"),
        (_doc(scenarios=[{"scenario": "loop-the-loop"}]), "unknown scenario 'loop-the-loop'"),
        (_doc(scenarios=[{"scenario": "pitch-step", "duration_s": -1}]), r"key 'scenarios\[0\].duration_s': Input should be greater than 0"),
        (_doc(scenarios=[{"scenario": "pitch-step", "controllers": ["ghost"]}]), "not in the campaign"),
        (_doc(metrics=["speediness"]), "unknown metric"),
        (_doc(controllers=[{"name": "backstepping", "gains": {"a1": float("nan")}}]), "a1': Input should be a finite"),
        (_doc(settings={"rate_hz": 1000.0, "turbo": True}), "unknown key"),
    ],
)
def test_bad_campaigns_fail_before_any_run(doc, match, tmp_path):
    with pytest.raises(CampaignError, match=match):
        spec = campaign_from_dict(doc, "test")
        run_campaign(spec, tmp_path)  # never reached
    assert not (tmp_path / "runs").exists()


def test_shipped_campaigns_validate():
    thesis = load_campaign("thesis")
    assert {"pitch-step-30", "yaw-step-30", "pitch-sine-30", "yaw-sine-30", "pitch-yaw-sine-10", "figure8-1.35",
            "figure8-0.5"} <= set(thesis.scenario_ids)
    env = load_campaign("envelope")
    assert sum(r.scenario_id == "figure8-sweep" for r in env.runs) == 7 * len(env.controllers)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    spec = campaign_from_dict(SMALL, "test")
    counts = run_campaign(spec, out, progress=False)
    return spec, out, counts


def test_resume_after_interruption_equals_uninterrupted(full_run, tmp_path):
    spec, full, counts = full_run
    assert sum(counts.values()) == len(spec.runs) == 6

    class Stop(Exception):
        pass

    def stop_after_first(_):
        raise Stop

    with pytest.raises(Stop):
        run_campaign(spec, tmp_path, progress=False, on_group=stop_after_first)
    done = sorted(p.parent.name for p in (tmp_path / "runs").glob("*/metrics.json"))
    assert 0 < len(done) < len(spec.runs)  # interrupted part-way, finished runs kept
    counts2 = run_campaign(spec, tmp_path, progress=False)
    assert sum(counts2.values()) == len(spec.runs) - len(done)  # finished runs not redone
    assert run_campaign(spec, tmp_path, progress=False) == {}  # third call: nothing left
    for r in spec.runs:
        a = np.load(full / "runs" / r.run_id / "result.npz")
        b = np.load(tmp_path / "runs" / r.run_id / "result.npz")
        for k in ("pos_E", "quat_wxyz", "omega_B", "wrench"):
            np.testing.assert_array_equal(a[k], b[k])  # bit-identical runs


def test_report_tables_and_claims(full_run):
    spec, out, _ = full_run
    index = build_report(spec, out)
    text = index.read_text()
    assert text.count("data:image/png;base64,") >= 5
    md = (out / "comparison.md").read_text()
    assert "| run | pitch rise_time_s" in md and "soft" in md
    csv = (out / "tables" / "ps.csv").read_text().splitlines()
    assert len(csv) == 3  # header + two controllers


def test_step_metrics_first_order():
    # y = 1 - exp(-t/tau): 90 % at tau ln 10, 2 % band at tau ln 50, no overshoot
    tau = 0.3
    t = np.arange(0, 5, 1e-4)
    y = np.where(t >= 1.0, 1 - np.exp(-(t - 1.0) / tau), 0.0)
    m = step_metrics(t, 2.0 * y, 1.0, 0.0, 2.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(10), abs=2e-4)  # grid 1e-4 s
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), abs=2e-4)
    assert m["overshoot_pct"] == 0.0
    assert m["steady_state_error"] == pytest.approx(0.0, abs=1e-5)  # residual 2 exp(-3.8 / 0.3) ~ 6e-6


def test_sine_metrics_delayed_sine():
    # y(t) = 0.8 sin(w (t - 0.2)): lag 0.2 s, ratio 0.8 (fit over whole periods: exact to 1e-9)
    w = 2.0
    t = np.arange(0, 20, 1e-3)
    m = sine_metrics(t, 0.8 * np.sin(w * (t - 0.2)), np.sin(w * t), w)
    assert m["phase_lag_s"] == pytest.approx(0.2, abs=1e-6)
    assert m["amplitude_ratio"] == pytest.approx(0.8, abs=1e-6)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium not installed (.ci/run installs Debian's chromium)")
def test_report_in_headless_chromium(full_run):
    playwright = pytest.importorskip("playwright.sync_api")
    spec, out, _ = full_run
    index = build_report(spec, out)
    errors: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"],
        )
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(index.resolve().as_uri())
        page.wait_for_load_state("load")
        n_img = page.evaluate("document.images.length")
        broken = page.evaluate("Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).length")
        title = page.title()
        shot = out / "report_screenshot.png"
        page.screenshot(path=str(shot), full_page=True)
        browser.close()
    assert errors == []
    assert n_img >= 5 and broken == 0
    assert "small" in title
    assert shot.stat().st_size > 50_000  # a rendered page, not a blank one
