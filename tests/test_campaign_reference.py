"""Campaigns with ``reference = { file = ... }``.

Validation, the report's 3D view, run pages whose ``quadctl simulate`` command reproduces the run,
MCAP per run.
"""

from __future__ import annotations

import html
import json
import re
import shlex
import shutil

import numpy as np
import pytest
from test_reference_cli import FOUR

from quadctl.campaigns import CampaignError, build_report, load_campaign, run_campaign
from quadctl.cli import main
from quadctl.sim.mcap_log import read_mcap
from quadctl.sim.result import SimResult

CAMPAIGN = """\
name = "four-waypoints"
vehicle = "flyart"

[settings]
rate_hz = 1000.0
log_rate_hz = 200.0

[[controllers]]
name = "geometric"

[[scenarios]]
id = "four"
{scenario}
"""


def _campaign(tmp_path, scenario='reference = { file = "four.toml" }', name="c.toml"):
    (tmp_path / "four.toml").write_text(FOUR)
    p = tmp_path / name
    p.write_text(CAMPAIGN.format(scenario=scenario))
    return p


@pytest.mark.parametrize(
    "scenario, match",
    [
        ('reference = { file = "../four.toml" }', r"outside the campaign's folder"),
        ('reference = { file = "/etc/passwd" }', r"outside the campaign's folder"),
        ('reference = { file = "bad.csv" }', r"bad\.csv:3: time 0 s is not after"),
        ('reference = { file = "four.toml", speed = 2 }', r"reference\.speed': unknown key"),
        ('reference = { file = "four.toml", kind = "spline" }', r"kind': expected one of"),
        ('scenario = "figure8"\nreference = { file = "four.toml" }', r"not both"),
        ('reference = { file = "four.toml" }\nomega_rad_s = [1.0, 2.0]', r"cannot be swept"),
        ('reference = "four.toml"', r"reference': Input should be a valid dictionary"),
    ],
)
def test_bad_reference_entries_fail_before_any_run(tmp_path, scenario, match):
    sub = tmp_path / "c"
    sub.mkdir()
    (tmp_path / "four.toml").write_text(FOUR)  # exists, but outside the campaign's folder
    (sub / "bad.csv").write_text("t,x,y,z\n0,0,0,-1\n0,1,0,-1\n")
    with pytest.raises(CampaignError, match=match):
        load_campaign(_campaign(sub, scenario))


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    d = tmp_path_factory.mktemp("camp")
    spec = load_campaign(_campaign(d))
    out = d / "out"
    run_campaign(spec, out, progress=False)
    index = build_report(spec, out, mcap=True)
    return spec, out, index


def test_report_embeds_the_3d_view_and_links_run_pages(flown):
    spec, out, index = flown
    text = index.read_text()
    assert text.count('<iframe class="view3d"') == 1
    assert 'href="runs/four__geometric/index.html"' in text
    run = out / "runs" / "four__geometric"
    page = (run / "index.html").read_text()
    for f in (
        "result.npz",
        "log.csv",
        "log.mcap",
        "view3d.html",
        "gains.toml",
        "plots.png",
    ):
        assert f'"{f}"' in page and (run / f).stat().st_size > 0, f
    r = SimResult.load_npz(run / "result.npz")
    assert r.meta["scenario"] == "reference" and r.meta["scenario_params"]["segments"] == 3
    np.testing.assert_array_equal(read_mcap(run / "log.mcap").pos_E, r.pos_E)


def test_run_page_command_reproduces_the_run(flown, tmp_path, monkeypatch):
    spec, out, _ = flown
    run = out / "runs" / "four__geometric"
    cmd = html.unescape(
        re.search(r"<pre>(quadctl simulate .*?)</pre>", (run / "index.html").read_text()).group(1)
    )
    argv = shlex.split(cmd)
    assert argv[:2] == ["quadctl", "simulate"]
    monkeypatch.chdir(tmp_path)
    assert main(argv[1:]) == 0
    alone = SimResult.load_npz(tmp_path / "out" / "rerun" / "four__geometric" / "log.npz")
    batch = SimResult.load_npz(run / "result.npz")
    np.testing.assert_array_equal(alone.t, batch.t)
    for k in ("pos_E", "vel_E", "quat_wxyz", "omega_B", "rotor_speed", "wrench", "ref_pos_E"):
        # the campaign flies a vmapped batch, simulate a single run: equal to rounding
        np.testing.assert_allclose(
            getattr(alone, k), getattr(batch, k), rtol=1e-9, atol=1e-9, err_msg=k
        )
    ma = json.loads((run / "metrics.json").read_text())
    mb = json.loads((tmp_path / "out" / "rerun" / "four__geometric" / "metrics.json").read_text())
    assert mb["position_rms_m"] == pytest.approx(ma["position_rms_m"], rel=1e-9)
    assert mb["status"] == ma["status"] == "ok"


def test_example_campaign_validates():
    from pathlib import Path

    example = Path(__file__).resolve().parent.parent / "examples" / "waypoints" / "campaign.toml"
    spec = load_campaign(example)
    assert [r.run_id for r in spec.runs] == ["four-waypoints__geometric", "four-waypoints__pid"]
    assert spec.runs[0].reference_file == str(example.parent / "four.toml")


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium not installed (.ci/run installs Debian's chromium)"
)
def test_report_and_run_page_render_in_headless_chromium(flown):
    playwright = pytest.importorskip("playwright.sync_api")
    _, out, index = flown
    errors: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"]
        )
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(index.resolve().as_uri())
        view = next(f for f in page.frames if f != page.main_frame)
        view.wait_for_function("window.quadctlView && window.quadctlView.draws() > 0")
        assert view.evaluate("window.quadctlView.runs") == 1
        page.click('a[href="runs/four__geometric/index.html"]')
        page.wait_for_load_state("load")
        broken = page.evaluate(
            "Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).length"
        )
        n_img = page.evaluate("document.images.length")
        browser.close()
    assert errors == []
    assert n_img == 1 and broken == 0  # plots.png: errors above rotors
