"""Campaigns.

Validation before any run, resume equals an uninterrupted run, metrics against analytic signals, and
the HTML report in a real headless browser.
"""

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
    "controllers": [
        {"name": "backstepping"},
        {"name": "backstepping", "label": "soft", "gains": {"a3": 3.0, "a4": 3.0}},
    ],
    "scenarios": [
        {"id": "ps", "scenario": "pitch-step", "amplitude_deg": 30.0, "duration_s": 2.0},
        {"id": "ys", "scenario": "yaw-step", "amplitude_deg": 30.0, "duration_s": 1.5},
        {
            "id": "sine",
            "scenario": "pitch-sine",
            "amplitude_deg": 10.0,
            "omega_rad_s": [2.0, 4.0],
            "duration_s": 4.0,
            "controllers": ["backstepping"],
        },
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
        (
            _doc(scenarios=[{"scenario": "pitch-step", "duration_s": -1}]),
            r"key 'scenarios\[0\].duration_s': Input should be greater than 0",
        ),
        (
            _doc(scenarios=[{"scenario": "pitch-step", "controllers": ["ghost"]}]),
            "not in the campaign",
        ),
        (_doc(metrics=["speediness"]), "unknown metric"),
        (
            _doc(controllers=[{"name": "backstepping", "gains": {"a1": float("nan")}}]),
            "a1': Input should be a finite",
        ),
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
    assert {
        "pitch-step-30",
        "yaw-step-30",
        "pitch-sine-30",
        "yaw-sine-30",
        "pitch-yaw-sine-10",
        "figure8-1.35",
        "figure8-0.5",
    } <= set(thesis.scenario_ids)
    env = load_campaign("envelope")
    sweep = [r for r in env.runs if r.scenario_id == "figure8-sweep"]
    assert len(sweep) == 7 * len({r.controller for r in sweep}) and len(sweep) >= 7 * 8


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
    # the 30 deg steps carry the thesis's claims for backstepping (preset gains), not for
    # 'soft' (its own gains): Fig. 4.4's rise and settling, Fig. 4.5's comparison with pitch
    from quadctl.campaigns.store import load_run_metrics
    from quadctl.campaigns.tables import claims_rows

    ms = load_run_metrics(out, spec)
    ps, ys = claims_rows("ps", ms), claims_rows("ys", ms)
    assert [r[0] for r in ps] == ["backstepping @ 30°"] * 2 and len(ys) == 1
    assert all(r[4] in ("agrees", "differs") for r in ps + ys)  # both runs are ok: a verdict each
    rise = next(m for m in ms if m["run_id"] == "ps__backstepping")["axes"]["pitch"]["rise_time_s"]
    assert ps[0][4] == ("agrees" if 0.35 <= rise <= 0.65 else "differs")
    assert " vs backstepping (pitch-step) pitch rise_time_s = " in ys[0][3]  # both sides shown
    assert "Thesis statements" in md


def test_step_metrics_first_order():
    # y = 1 - exp(-t/tau): 90 % at tau ln 10, 2 % band at tau ln 50, no overshoot
    tau = 0.3
    t = np.arange(0, 5, 1e-4)
    y = np.where(t >= 1.0, 1 - np.exp(-(t - 1.0) / tau), 0.0)
    m = step_metrics(t, 2.0 * y, 1.0, 0.0, 2.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(10), abs=2e-4)  # grid 1e-4 s
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), abs=2e-4)
    assert m["overshoot_pct"] == 0.0
    assert m["steady_state_error"] == pytest.approx(
        0.0, abs=1e-5
    )  # residual 2 exp(-3.8 / 0.3) ~ 6e-6


def test_sine_metrics_delayed_sine():
    # y(t) = 0.8 sin(w (t - 0.2)): lag 0.2 s, ratio 0.8 (fit over whole periods: exact to 1e-9)
    w = 2.0
    t = np.arange(0, 20, 1e-3)
    m = sine_metrics(t, 0.8 * np.sin(w * (t - 0.2)), np.sin(w * t), w)
    assert m["phase_lag_s"] == pytest.approx(0.2, abs=1e-6)
    assert m["amplitude_ratio"] == pytest.approx(0.8, abs=1e-6)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium not installed (.ci/run installs Debian's chromium)"
)
def test_report_in_headless_chromium(full_run):
    playwright = pytest.importorskip("playwright.sync_api")
    spec, out, _ = full_run
    index = build_report(spec, out)
    errors: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
            ],
        )
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(index.resolve().as_uri())
        page.wait_for_load_state("load")
        n_img = page.evaluate("document.images.length")
        # every table's and cell's class as the browser parsed it (the old formatter wrote
        # <table class=" class="ok"">: no table.text, no td.ok survived)
        text_tables = page.evaluate("document.querySelectorAll('table.text').length")
        status_cells = page.evaluate(
            "Array.from(document.querySelectorAll('tbody tr')).flatMap(tr => Array.from(tr.cells))"
            ".filter(td => ['ok', 'unstable', 'lost_control', 'hit_ground', "
            "'diverged'].includes(td.textContent))"
            ".map(td => [td.textContent, td.className])"
        )
        odd = page.evaluate(
            "Array.from(document.querySelectorAll('[class]')).filter(e => "
            "e.className.includes('\"') "
            "|| e.className.includes('=')).length"
        )
        broken = page.evaluate(
            "Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).length"
        )
        title = page.title()
        shot = out / "report_screenshot.png"
        page.screenshot(path=str(shot), full_page=True)
        browser.close()
    assert errors == []
    assert text_tables >= 3 and odd == 0  # criteria, settings, controllers (+ claims)
    assert status_cells and all(
        cls == ("ok" if txt == "ok" else "bad") for txt, cls in status_cells
    ), status_cells
    assert n_img >= 5 and broken == 0
    assert "small" in title
    assert shot.stat().st_size > 50_000  # a rendered page, not a blank one


def _m(run, controller, scenario, status="ok", amp=30.0, omega=None, **axes):
    return {
        "run_id": run,
        "scenario_id": scenario,
        "scenario": scenario,
        "controller": controller,
        "controller_name": controller,
        "preset_gains": True,
        "feedforward": "rate+acc",
        "status": status,
        "amplitude_deg": amp,
        "omega_rad_s": omega,
        "axes": axes,
    }


def test_verdicts_follow_the_run_status_and_show_both_sides():
    """A failed run cannot agree (the old verdict read 'agrees' for a spin's 498 % yaw overshoot).

    A comparative claim shows both values and is not comparable when the other side failed (the old
    verdict read 'see value').
    """
    from quadctl.campaigns.claims import claims_for, verdict

    spin = _m(
        "ys__ib",
        "integral-backstepping",
        "yaw-step",
        status="lost_control",
        yaw={"overshoot_pct": 498.0},
    )
    (c,) = claims_for(spin)
    assert verdict(c, spin, [spin])[1] == "run failed (lost_control): cannot agree"
    ok_spin = dict(spin, status="ok")
    assert verdict(c, ok_spin, [ok_spin])[1] == "agrees"  # > 2 % overshoot, as the thesis says

    coupled = _m(
        "ps__cib", "coupled-integral-backstepping", "pitch-step", pitch={"rise_time_s": 0.30}
    )
    others = [
        _m(f"ps__{n}", n, "pitch-step", pitch={"rise_time_s": 0.45})
        for n in ("backstepping", "integral-backstepping", "geometric", "pid")
    ]
    (c,) = [c for c in claims_for(coupled)]
    shown, v = verdict(c, coupled, [coupled, *others])
    assert v == "differs"  # the fastest rise, where the thesis says slower
    assert "0.3 vs backstepping (pitch-step) pitch rise_time_s = 0.45" in shown and "pid" in shown
    crashed = [dict(others[0], status="hit_ground"), *others[1:]]
    assert verdict(c, coupled, [coupled, *crashed])[1] == "not comparable: backstepping hit_ground"

    geo = _m(
        "f8__geo",
        "geometric",
        "figure8",
        amp=None,
        omega=0.5,
        x={"rms_m": 0.05},
        status="hit_ground",
    )
    (c,) = claims_for(geo)
    assert verdict(c, geo, [geo])[1].startswith("run failed (hit_ground)")


def test_report_cells_carry_their_class():
    from quadctl.campaigns.report import cell_class

    assert cell_class("ok", "ok") == "ok" and cell_class("unstable", "unstable") == "bad"
    assert (
        cell_class("lost_control", "lost_control") == "bad"
        and cell_class(None, "agrees") == "agrees"
    )
    assert (
        cell_class(None, "run failed (hit_ground): cannot agree") == "bad"
        and cell_class(0.4, "0.4") == ""
    )


@pytest.mark.slow
def test_report_drawn_by_worker_processes_equals_the_one_drawn_here(full_run, tmp_path):
    import shutil

    from quadctl.campaigns.drawing import DrawingPool

    spec, out, _ = full_run
    drawn = {}
    for workers in (0, 1):
        d = tmp_path / f"w{workers}"
        shutil.copytree(out / "runs", d / "runs", ignore=shutil.ignore_patterns("*.png", "*.csv"))
        with DrawingPool(workers) as pool:
            build_report(spec, d, pool=pool)
        drawn[workers] = {
            p.relative_to(d).as_posix(): p.read_bytes()
            for p in sorted(d.rglob("*"))
            if p.suffix in (".png", ".csv") and p.parent.name != "tables"
        }
    assert sum(k.startswith("runs/") for k in drawn[0]) == 2 * len(spec.runs)  # png, csv
    assert sum(k.startswith("figures/") for k in drawn[0]) >= 2 * len(spec.scenario_ids)
    assert drawn[0].keys() == drawn[1].keys()
    for name, data in drawn[0].items():
        assert data == drawn[1][name], name  # the same bytes whichever process drew them


def test_run_page_figure_reused_equals_a_fresh_one(full_run, tmp_path):
    """The run-page figure kept between runs writes the bytes a fresh figure writes."""
    from quadctl.sim import plots
    from quadctl.sim.result import SimResult

    spec, out, _ = full_run
    runs = [SimResult.load_npz(out / "runs" / r.run_id / "result.npz") for r in spec.runs[:3]]
    for i, res in enumerate(runs):  # each after another run of its layout (or first)
        plots.plot_run_page(res, tmp_path / f"reused{i}.png", 1000.0)
    for i, res in enumerate(runs):
        plots._RUN_PAGE_FIGURES.clear()
        plots.plot_run_page(res, tmp_path / "fresh.png", 1000.0)
        assert (tmp_path / "fresh.png").read_bytes() == (tmp_path / f"reused{i}.png").read_bytes()
