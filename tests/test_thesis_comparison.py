"""The thesis comparison: failing runs explained by the linearisation; claims on tuned sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadctl.campaigns import load_campaign
from quadctl.campaigns.linear_reasons import LinearReasons
from quadctl.sim.config import SimConfig
from quadctl.tuning.linearise import linearise


@pytest.mark.slow
def test_the_thesis_x_cascade_is_named_unstable_with_its_pole(flyart):
    """Table 3.3's x/y cascade around the real attitude loop is named unstable.

    The reason names x and y unstable with the growth rate and frequency of the largest
    eigenvalue of the sampled loop, computed here directly from ``A`` (z = exp(s dt)).
    """
    spec = load_campaign("thesis")
    text = LinearReasons(spec).reason("backstepping", attitude_only=False)
    cfg = SimConfig(dt=1.0 / spec.rate_hz, sensor_delay=spec.sensor_delay_s)
    eig = np.linalg.eigvals(linearise("backstepping", flyart, config=cfg).A)
    z = eig[np.argmax(np.abs(eig))]
    growth = math.log(abs(z)) * spec.rate_hz
    freq = abs(np.angle(z)) * spec.rate_hz
    assert growth > 0.0
    assert "x unstable" in text and "y unstable" in text
    assert f"{growth:.3g} 1/s" in text and f"{freq:.3g} rad/s" in text, text
    # the attitude loop with Table 3.2 is stable: the reason says so and names its weakest axis
    att = LinearReasons(spec).reason("backstepping", attitude_only=True)
    assert "is stable (weakest: yaw PM" in att and "not a linear instability" in att


def test_claims_are_read_from_the_tuned_set_where_the_campaign_flies_one():
    from quadctl.campaigns.claims import claim_view

    runs = [
        {"controller": "geometric", "controller_name": "geometric", "preset_gains": True},
        {"controller": "geometric-tuned", "controller_name": "geometric", "preset_gains": False},
        {"controller": "pid", "controller_name": "pid", "preset_gains": True},
    ]
    view = {m["controller"]: m["preset_gains"] for m in claim_view(runs)}
    assert view == {"geometric": False, "geometric-tuned": True, "pid": True}
    assert runs[1]["preset_gains"] is False  # the metrics themselves are not changed
