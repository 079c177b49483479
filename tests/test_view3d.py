"""The 3D flight view: its data match the log, and it renders in headless Chromium."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from quadctl.core.errors import QuadctlError
from quadctl.sim.view3d import iframe, view_html, write_view


@pytest.fixture(scope="module")
def two_runs(flyart):
    """Return the 0.5 rad/s figure-8 for 1.5 s with two gain sets of the geometric law."""
    from quadctl.controllers import get_controller
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.scenarios import build_scenario

    sc = build_scenario("figure8", flyart, omega=0.5, duration=1.5)
    ctrl = get_controller("geometric")
    cfg = SimConfig(duration=1.5, dt=1e-3, log_dt=1e-3)  # every step
    soft = ctrl.gains_type(kx=1.0, ky=1.0, kz=1.0)
    return [
        ("geometric", simulate(ctrl, sc.reference, gains="thesis", vehicle=flyart, config=cfg)),
        ("soft", simulate(ctrl, sc.reference, vehicle=flyart, gains=soft, config=cfg)),
    ]


def _data(page: str) -> dict:
    m = re.search(r'<script id="flight-data" type="application/json">(.*?)</script>', page, re.S)
    return json.loads(m.group(1))


def test_embedded_data_are_the_decimated_log(two_runs, flyart):
    page = view_html(two_runs, title="t", arm_length=float(flyart.arm_length), max_rate=50.0)
    d = _data(page)
    res = two_runs[1][1]
    idx = np.arange(0, 1500, 20)  # 1 kHz log at 50 frames per second, plus the last sample
    idx = np.append(idx, 1499)
    np.testing.assert_allclose(d["runs"][1]["pos"], res.pos_E[idx], atol=5e-5)
    np.testing.assert_allclose(d["runs"][1]["quat"], res.quat_wxyz[idx], atol=5e-6)
    np.testing.assert_allclose(d["runs"][1]["t"], res.t[idx], atol=5e-5)
    assert d["rotors"] == [[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]]
    assert "http://" not in page and "https://" not in page and "src=" not in page  # no network


def test_labels_cannot_break_out_of_the_page(two_runs):
    page = view_html(
        [("</script><script>alert(1)</script>", two_runs[0][1])], title="<b>x</b>", arm_length=0.25
    )
    assert "<script>alert(1)" not in page and "<b>x</b>" not in page
    assert _data(page)["runs"][0]["label"] == "</script><script>alert(1)</script>"


def test_bad_inputs(two_runs):
    with pytest.raises(QuadctlError, match="at least one run"):
        view_html([], title="t", arm_length=0.25)
    with pytest.raises(QuadctlError, match="arm length"):
        view_html(two_runs, title="t", arm_length=float("nan"))


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium not installed (.ci/run installs Debian's chromium)"
)
def test_view_renders_in_headless_chromium(two_runs, flyart, tmp_path):
    playwright = pytest.importorskip("playwright.sync_api")
    path = write_view(
        two_runs, tmp_path / "view.html", title="figure-8", arm_length=float(flyart.arm_length)
    )
    host = tmp_path / "host.html"  # the same page embedded as the campaign report does
    host.write_text("<!DOCTYPE html><html><body>" + iframe(path.read_text()) + "</body></html>")
    errors: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"]
        )
        page = browser.new_page(viewport={"width": 1000, "height": 700})
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.on(
            "request",
            lambda req: (
                errors.append("request " + req.url)
                if not req.url.startswith(("file:", "about:", "data:"))
                else None
            ),
        )
        page.goto(path.resolve().as_uri())
        page.wait_for_function("window.quadctlView && window.quadctlView.draws() > 0")

        def ink() -> tuple[int, int]:
            return page.evaluate(
                """() => { const c = document.getElementById('canvas');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0, h = 0;
                for (let i = 0; i < d.length; i += 4) {
                  if (d[i] < 230 || d[i + 1] < 230 || d[i + 2] < 230) {
                    n++; h = (h * 31 + i) % 1000003; } }
                return [n, h]; }"""
            )

        end_ink = ink()
        assert page.evaluate("window.quadctlView.runs") == 2
        page.evaluate("window.quadctlView.setTime(0.3)")
        early_ink = ink()
        page.click("#play")
        page.wait_for_timeout(300)
        page.click("#play")
        shot = tmp_path / "view.png"
        page.screenshot(path=str(shot))
        page.goto(host.resolve().as_uri())
        frame = page.frames[1]
        frame.wait_for_function("window.quadctlView && window.quadctlView.draws() > 0")
        browser.close()
    assert errors == []
    assert end_ink[0] > 2000  # grid, trails, vehicles (~3500 px): not a blank canvas
    assert early_ink != end_ink  # the slider moves the vehicles and shortens the trails
    assert shot.stat().st_size > 20_000
