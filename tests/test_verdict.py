"""The verdict on top of the report: winner, margin, failures, equal gain sets as one entry."""

from __future__ import annotations

import math
import re

import pytest

from quadctl.campaigns import build_report, run_campaign
from quadctl.campaigns.spec import campaign_from_dict
from quadctl.campaigns.store import load_run_metrics
from quadctl.campaigns.verdict import rankings, score_of, verdict_rows

TINY = {
    "name": "tiny-verdict",
    "vehicle": "flyart",
    "settings": {"rate_hz": 500.0, "sensor_delay_s": 0.0, "log_rate_hz": 50.0},
    "controllers": [
        {"name": "backstepping", "label": "soft", "gains": {"a3": 3.0, "a4": 3.0}},
        {"name": "backstepping", "label": "firm", "gains": {"a3": 12.0, "a4": 12.0}},
        {"name": "backstepping", "label": "soft-again", "gains": {"a3": 3.0, "a4": 3.0}},
    ],
    "scenarios": [
        {"id": "ps", "scenario": "pitch-step", "amplitude_deg": 20.0, "duration_s": 1.5},
        {"id": "ys", "scenario": "yaw-step", "amplitude_deg": 20.0, "duration_s": 1.5},
    ],
}


def _m(sid, label, rms, status="ok", t_event=None, preset=False, reason=""):
    return {
        "scenario_id": sid,
        "scenario": "pitch-step",
        "controller": label,
        "preset_gains": preset,
        "status": status,
        "status_reason": reason,
        "t_event_s": t_event,
        "axes": {"pitch": {"rms_deg": rms}},
    }


def test_ranking_margin_failures_and_equal_gain_sets_from_metrics():
    spec = campaign_from_dict(TINY, "test")
    metrics = [
        _m("ps", "soft", 4.0),
        _m("ps", "firm", 3.0),
        _m("ps", "soft-again", 4.0),
        _m("ys", "soft", None, "lost_control", 0.8125, reason="attitude error over 90 deg"),
        _m("ys", "firm", 2.0),
        _m("ys", "soft-again", 2.5),  # equal gains but other numbers: not merged
    ]
    a, b = {"a3": 3.0, "a4": 3.0}, {"a3": 12.0, "a4": 12.0}
    gains = {
        "soft": (a, "attitude", None),
        "soft-again": ({**a, "theta_max": 1.48}, "attitude", None),  # one more gain: no matter
        "firm": (b, "attitude", None),
    }
    rs = rankings(spec, metrics, gains)
    assert [(r.scenario_id, r.family) for r in rs] == [
        ("ps", "tuned and other gain sets"),
        ("ys", "tuned and other gain sets"),
    ]
    ps, ys = rs
    assert [e.name for e in ps.ranked] == ["firm", "soft = soft-again"]
    assert ps.margin() == "1 (25 % below soft = soft-again)"  # (4 - 3) / 4
    assert [e.name for e in ys.ranked] == ["firm", "soft-again"] and ys.margin().startswith("0.5 ")
    assert "about even" not in ps.margin()
    header, rows, lines = verdict_rows(rs)
    assert rows[0][2] == "firm" and rows[0][4] == "firm 3 < soft = soft-again 4"
    assert rows[1][4] == "firm 2 < soft-again 2.5 · 1 failed"
    assert lines == ["ys, soft: lost_control at t = 0.812 s (attitude error over 90 deg)"]


def test_equal_gains_means_every_shared_gain_mixer_and_feedforward():
    from quadctl.campaigns.verdict import equal_gains

    a = ({"a1": 1.0, "a2": 2.0}, "attitude", None)
    assert equal_gains(a, ({"a1": 1.0, "a2": 2.0, "theta_max": 1.0}, "attitude", None))
    assert not equal_gains(a, ({"a1": 1.0, "a2": 2.5}, "attitude", None))
    assert not equal_gains(a, ({"a1": 1.0, "a2": 2.0}, "thrust", None))
    assert not equal_gains(a, ({"a1": 1.0, "a2": 2.0}, "attitude", "none"))
    assert not equal_gains(a, None) and not equal_gains(a, ({"b": 1.0}, "attitude", None))


def test_a_margin_under_one_percent_is_called_about_even():
    spec = campaign_from_dict(TINY, "test")
    rs = rankings(spec, [_m("ps", "soft", 10.05), _m("ps", "firm", 10.0)], {})
    assert rs[0].margin() == "0.05 (0.5 % below soft; under 1 %: about even)"


def test_thesis_gains_and_other_sets_are_ranked_apart():
    spec = campaign_from_dict(TINY, "test")
    metrics = [_m("ps", "soft", 4.0, preset=True), _m("ps", "firm", 3.0)]
    rs = rankings(spec, metrics, {"soft": None, "firm": None})
    assert [(r.family, r.winner.name, r.margin()) for r in rs] == [
        ("thesis gains", "soft", "only entry ranked"),
        ("tuned and other gain sets", "firm", "only entry ranked"),
    ]


@pytest.mark.slow  # one compiled batch of six short flights and a report: about 15 s
def test_verdict_table_on_top_of_the_report_names_the_winner_of_the_stored_metrics(tmp_path):
    spec = campaign_from_dict(TINY, "test")
    run_campaign(spec, tmp_path, progress=False)
    metrics = load_run_metrics(tmp_path, spec)
    html = (build_report(spec, tmp_path)).read_text()
    table = html[html.index('id="verdict"') : html.index("How runs are judged")]
    rows = re.findall(r"<tr>(.*?)</tr>", table, re.S)[1:]  # after the header
    assert len(rows) == 2  # one per scenario (all three entries are non-preset gain sets)
    for sid, row in zip(("ps", "ys"), rows):
        cells = re.findall(r"<td[^>]*>(.*?)</td>", row, re.S)
        scores = {m["controller"]: score_of(m)[0] for m in metrics if m["scenario_id"] == sid}
        best = min(scores, key=scores.get)  # computed here from the stored metrics
        assert math.isclose(scores["soft"], scores["soft-again"], rel_tol=0, abs_tol=0)
        expected = "soft = soft-again" if best in ("soft", "soft-again") else best
        assert cells[0].startswith(f"{sid}: RMS attitude error") and cells[2] == expected
        second = sorted(set(scores.values()))[1]
        diff = second - scores[best]
        assert cells[3].startswith(f"{diff:.3g} (")
    assert html.index('id="verdict"') < html.index('id="status"')  # on top
