"""float32 mode against float64: the same flight to 1e-4 m, the same statuses."""

from __future__ import annotations

import numpy as np
import pytest

from quadctl.references import Figure8
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig, SimError


@pytest.mark.slow
def test_float32_figure8_matches_float64():
    """20 s geometric figure-8 on flyart (10 ms delay, 1 kHz RK4), the shipped tuned gains.

    Position difference between the float32 and float64 runs ≤ 1e-4 m over the whole flight,
    and float32 really is float32. (Table 3.8's gains have an unstable yaw pole: that
    flight is judged unstable in both precisions.)
    """
    from quadctl.controllers.gain_presets import resolve_gains_path
    from quadctl.controllers.gains import load_gains

    gains = load_gains("geometric", resolve_gains_path("geometric-tuned"))
    ref = Figure8(omega=np.float64(0.5))
    r64 = simulate("geometric", ref, gains=gains, config=SimConfig(duration=20.0, log_dt=0.02))
    r32 = simulate(
        "geometric",
        ref,
        gains=gains,
        config=SimConfig(duration=20.0, log_dt=0.02, precision="float32"),
    )
    assert r64.pos_E.dtype == np.float64 and r32.pos_E.dtype == np.float32
    assert r64.status_name == r32.status_name == "ok"
    diff = np.max(np.abs(r32.pos_E.astype(np.float64) - r64.pos_E))
    assert diff <= 1e-4, diff
    assert np.max(np.abs(r64.pos_E - r64.ref_pos_E)) > 10 * diff  # the flight does move


@pytest.mark.slow
def test_float32_flags_the_same_events():
    """A run that diverges in float64 diverges in float32 too, at the same step."""
    from quadctl.dynamics.rigid_body import Disturbance
    from quadctl.references import AttitudeStep

    dist = Disturbance(
        force_E=np.zeros(3),
        torque_B=np.array([20.0, 0.0, 0.0]),
        force_B=np.zeros(3),
        t_start=np.float64(0.1),
    )
    kw = dict(disturbance=dist)
    ref = AttitudeStep(amplitude=np.array([0.0, 0.3, 0.0]))
    r = [
        simulate(
            "backstepping",
            ref,
            gains="thesis",
            config=SimConfig(duration=1.0, attitude_only=True, precision=p),
            **kw,
        )
        for p in ("float64", "float32")
    ]
    assert r[0].status_name == r[1].status_name == "diverged"
    assert abs(float(r[0].t_event) - float(r[1].t_event)) <= 1e-3 + 1e-6


def test_unknown_precision_is_refused():
    with pytest.raises(SimError, match="precision"):
        SimConfig(precision="float16")
