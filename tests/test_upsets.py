"""Upsets with the default settings: the large-angle attitude error and a bounded mixer.

Lee, Leok & McClamroch (2010) fly their geometric law from 178 deg about a horizontal axis;
with quadctl's defaults (``quadctl.simulate("geometric", ...)``: the shipped tuned set, whose
attitude error is now the large-angle one of Lee 2012) the vehicle recovers from 20 m, about
x and about a 45 deg horizontal axis. With the thesis's attitude error it hits the ground.
The thrust-first mixer no longer pins every rotor at full speed after an upset.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import quadctl
from quadctl.actuators.mixer import mix, thrust_first_collective
from quadctl.controllers.gain_presets import resolve_gains_path
from quadctl.controllers.gains import load_gains
from quadctl.core.conventions import GRAVITY
from quadctl.sim.scenarios import build_scenario

START = np.array([0.0, 0.0, -20.0])  # 20 m up


def _upset_start(flyart, axis: np.ndarray, angle_deg: float):
    half = np.radians(angle_deg) / 2.0
    q = np.concatenate([[np.cos(half)], np.sin(half) * axis / np.linalg.norm(axis)])
    return dataclasses.replace(quadctl.hover_state(flyart, pos_E=START), quat_wxyz=q)


def _tilt_deg(r) -> np.ndarray:
    eul = np.asarray(r.euler)
    return np.degrees(np.arccos(np.clip(np.cos(eul[:, 0]) * np.cos(eul[:, 1]), -1.0, 1.0)))


@pytest.mark.slow
@pytest.mark.parametrize("axis", [np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.0])])
def test_lee_2010_178_deg_upset_recovers_with_the_defaults(flyart, axis) -> None:
    """178 deg about ``axis`` at rest, hover reference at 20 m, 8 s, default gains.

    Recovered (judged with the upset scenario's envelope): status ok, tilt below 45 deg from
    2 s on (what is left is the lean of flying back to the set-point) and below 5 deg at 8 s,
    back within 0.5 m of the start, less than 10 m of height lost (the large-angle error
    keeps the restoring moment near its peak: 3.4 m lost; the preset Table 3.7/3.8, now with
    the same error, 2.9 m). With the
    thesis's e_R (``attitude_error = 0``, the previous default set: K_R halved back) the
    restoring moment is K_R sin(178 deg) = 3.5 % of its peak and the same start hits the
    ground (the test can fail).
    """
    x0 = _upset_start(flyart, axis, 178.0)
    cfg = quadctl.SimConfig(duration=8.0)
    ref = quadctl.Hover(pos_E=START)
    crit = build_scenario("upset", flyart).criteria  # the upset scenario's envelope
    r = quadctl.simulate("geometric", ref, x0=x0, config=cfg, criteria=crit)
    assert r.meta["gains"]["attitude_error"] == 1.0
    assert r.status_name == "ok", r.meta.get("status_reason")
    t = np.asarray(r.t)
    tilt = _tilt_deg(r)
    assert np.all(tilt[t >= 2.0] < 45.0) and tilt[-1] < 5.0
    assert np.linalg.norm(np.asarray(r.pos_E[-1] - START)) < 0.5
    lost = float(np.max(np.asarray(r.pos_E)[:, 2]) - START[2])
    assert lost < 10.0, lost
    preset = quadctl.simulate("geometric", ref, x0=x0, config=cfg, gains="thesis", criteria=crit)
    assert preset.status_name == "ok" and np.all(_tilt_deg(preset)[t >= 2.0] < 45.0)
    old = load_gains("geometric", resolve_gains_path("geometric-tuned"))
    old = dataclasses.replace(
        old,
        attitude_error=np.float64(0.0),
        **{k: np.float64(float(getattr(old, k)) / 2.0) for k in ("kR1", "kR2", "kR3")},
    )
    r0 = quadctl.simulate("geometric", ref, x0=x0, config=cfg, gains=old, criteria=crit)
    assert r0.status_name == "hit_ground", r0.status_name


def test_thrust_first_collective_gives_up_thrust_above_hover_only(flyart) -> None:
    """``min(T, max(T_fit, min(m g, T)))``: unchanged when the moments fit, never below hover.

    A 2 N m roll moment on flyart needs a rotor-speed spread that does not fit on top of full
    thrust: the thrust is lowered to the largest at which it fits, or to m g if that is lower
    (exact arithmetic, 1e-12 relative).
    """
    inv = np.asarray(flyart.mixer_inv)
    hi = float(flyart.max_rotor_speed) ** 2
    t_max = 4.0 * float(flyart.K_T) * hi
    weight = float(flyart.mass) * GRAVITY
    small = inv[:, 1:3] @ np.array([0.05, 0.0])
    assert float(thrust_first_collective(0.8 * t_max, jnp.asarray(small), flyart)) == 0.8 * t_max
    big = inv[:, 1:3] @ np.array([2.0, 0.0])
    t_fit = 4.0 * float(flyart.K_T) * (hi - np.max(big))
    got = float(thrust_first_collective(t_max, jnp.asarray(big), flyart))
    assert got == pytest.approx(max(t_fit, weight), rel=1e-12)
    low = float(thrust_first_collective(0.5 * weight, jnp.asarray(big), flyart))
    assert low == pytest.approx(min(0.5 * weight, max(t_fit, 0.5 * weight)), rel=1e-12)
    speeds, saturated = mix(jnp.array([t_max, 2.0, 0.0, 0.0]), flyart, priority="thrust")
    assert bool(saturated) and float(jnp.max(speeds)) ** 2 <= hi * (1 + 1e-12)
    assert float(jnp.min(speeds)) ** 2 < 0.99 * hi  # not every rotor at its maximum


@pytest.mark.slow
def test_thrust_first_mixer_does_not_run_away_after_an_upset(flyart) -> None:
    """The 150 deg upset scenario, 10 s, thrust-first mixer, geometric preset and tuned set.

    Before the bound, the preset's run put all four rotors at their maximum for 89 % of the
    run and climbed 532 m (the tuned set hit the ground inverted at full thrust). Now: every
    rotor at its maximum together for under 10 % of the run, less than 5 m climbed.
    """
    sc = build_scenario("upset", flyart, duration=10.0)
    cfg = quadctl.SimConfig(duration=10.0, mixer_priority="thrust")
    top = 0.99 * float(flyart.max_rotor_speed)
    for gains in ("thesis", None):
        r = quadctl.simulate("geometric", sc.reference, x0=sc.x0, config=cfg, gains=gains)
        pos = np.asarray(r.pos_E)
        all_max = np.mean(np.all(np.asarray(r.rotor_speed) > top, axis=1))
        assert all_max < 0.10, (gains, all_max)
        assert float(pos[0, 2] - pos[:, 2].min()) < 5.0, gains
        assert r.status_name != "hit_ground", gains
