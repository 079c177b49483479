"""Integrator limits derived from the vehicle's authority, with conditional integration.

Every law with integral action holds its position against a 20 % heavier vehicle than its
model, a rotor at 90 % thrust and a steady 10 m/s wind (drag on), to < 1 cm; the large
limits do not make a 60 deg step or the 150 deg upset overshoot more than the old fixed
limits did (figures recorded at commit d00bff7 with ``benchmarks/bench_integral_limits.py``,
which prints both tables for any checkout).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import quadctl
from quadctl.actuators.faults import no_faults
from quadctl.actuators.mixer import moment_authority
from quadctl.controllers.gain_presets import resolve_gains_path
from quadctl.controllers.gains import load_gains
from quadctl.controllers.integrators import (
    AUTHORITY_MARGIN,
    force_authority,
    integral_limit,
    integrate_conditional,
)
from quadctl.core.conventions import GRAVITY
from quadctl.core.pytree import stack_trees
from quadctl.dynamics.wind import make_wind
from quadctl.sim.perturbation import Perturbation
from quadctl.sim.scenarios import build_scenario

HOLD = np.array([0.0, 0.0, -2.0])
POSITION_LAMBDA = {"lam_x": 1.0, "lam_y": 1.0, "lam_z": 1.0}
"""Position integral gains [1/s^2] given to the integral-backstepping family (whose shipped
sets have none): per axis K_I = lam a' (0.62 1/s^3 on x, y and 1.37 on z with the tuned set)."""


def _tuned(law: str, **extra: float):
    g = load_gains(law, resolve_gains_path(f"{law}-tuned"))
    return dataclasses.replace(g, **{k: np.float64(v) for k, v in extra.items()})


def test_derived_limits_and_conditional_step(flyart) -> None:
    """The limit is 1.25 x authority / gain (a cap on top if positive, 0 without gain).

    Force authority of flyart: horizontally m g tan(60 deg) (below sqrt(T_max^2 - (m g)^2)),
    vertically m g (thrust-to-weight above 2). The conditional step holds only the axis whose
    command is beyond its authority and pushed further (exact arithmetic, 1e-12).
    """
    w = float(flyart.mass) * GRAVITY
    f = np.asarray(force_authority(flyart, np.radians(60.0)))
    np.testing.assert_allclose(f, [w * np.tan(np.radians(60.0))] * 2 + [w], rtol=1e-12)
    m = np.asarray(moment_authority(flyart))
    gain = np.array([0.5, 0.0, 2.0])
    lim = np.asarray(integral_limit(np.float64(0.0), m, gain))
    np.testing.assert_allclose(lim, [AUTHORITY_MARGIN * m[0] / 0.5, 0.0, 1.25 * m[2] / 2.0])
    capped = np.asarray(integral_limit(np.float64(0.01), m, gain))
    np.testing.assert_allclose(capped, [0.01, 0.0, min(0.01, 1.25 * m[2] / 2.0)], rtol=1e-12)
    xi = np.zeros(3)
    rate = np.array([1.0, 1.0, -1.0])
    command = np.array([2.0, 2.0, 2.0])  # beyond an authority of 1 on every axis
    authority = np.ones(3)
    out = integrate_conditional(xi, rate, 0.01, np.full(3, 10.0), command, authority, band=0.5)
    # x, y pushed further out: held; z integrates back (rate bounded to the 0.5 band)
    np.testing.assert_allclose(out, [0.0, 0.0, -0.005], atol=1e-12)
    out = integrate_conditional(xi, rate, 0.01, np.full(3, 10.0), -command, authority)
    np.testing.assert_allclose(out, [0.01, 0.01, 0.0], atol=1e-12)


def _steady_errors(law: str, gains, flyart, duration: float) -> np.ndarray:
    """|pos - ref| [m] averaged over the last 2 s of three perturbed hovers, (3,)."""
    heavy = dataclasses.replace(flyart, mass=np.float64(1.2 * float(flyart.mass)))
    weak = dataclasses.replace(
        no_faults(), effectiveness=np.array([0.9, 1.0, 1.0, 1.0]), loe_start=np.float64(0.0)
    )
    calm, wind = make_wind((0.0, 0.0, 0.0)), make_wind((10.0, 0.0, 0.0))
    perts = [
        Perturbation(wind=calm, faults=no_faults(), model=flyart),  # +20 % mass
        Perturbation(wind=calm, faults=weak, model=flyart),  # rotor 1 at 90 %
        Perturbation(wind=wind, faults=no_faults(), model=flyart),  # 10 m/s North wind
    ]
    r = quadctl.simulate_batch(
        law,
        quadctl.Hover(pos_E=HOLD),
        vehicle=stack_trees([heavy, flyart, flyart]),
        gains=gains,
        x0=stack_trees([quadctl.hover_state(flyart, pos_E=HOLD)] * 3),
        batched=("vehicle", "perturbation", "x0"),
        perturbation=stack_trees(perts),
        config=quadctl.SimConfig(duration=duration, log_dt=0.05),
    )
    t = np.asarray(r.t)
    e = np.linalg.norm(np.asarray(r.pos_E) - np.asarray(r.ref_pos_E), axis=-1)
    return e[:, t >= t[-1] - 2.0].mean(axis=1)


@pytest.mark.slow
@pytest.mark.parametrize(
    "law, extra",
    [
        ("pid", {}),
        ("geometric-pid", {}),
        ("integral-backstepping", POSITION_LAMBDA),
        ("coupled-integral-backstepping", POSITION_LAMBDA),
    ],
)
def test_mass_weak_rotor_and_wind_leave_under_a_centimetre(flyart, law, extra) -> None:
    """60 s of hover at 2 m: each perturbation leaves < 1 cm of steady position error.

    The shipped tuned sets (the default gains) with the derived limits; the
    integral-backstepping family with position integral gains (its sets have none). With
    the old fixed caps (``xi_pos_max = 2`` m s, ``ei_max = 2`` m) the same flights left
    4.5 cm / 92 cm (pid: mass, wind) and 21 cm / 247 cm (geometric-pid), checked here for
    the mass and wind cases (> 1 cm): the test can fail.
    """
    gains = _tuned(law, **extra)
    errors = _steady_errors(law, gains, flyart, 60.0)
    assert np.all(errors < 0.01), dict(zip(("mass", "weak rotor", "wind"), errors))
    if law in ("pid", "geometric-pid"):
        old = {"xi_pos_max": 2.0, "xi_max": 0.5} if law == "pid" else {"ei_max": 2.0}
        old_errors = _steady_errors(law, _tuned(law, **old), flyart, 60.0)
        assert old_errors[0] > 0.01 and old_errors[2] > 0.01, old_errors


STEP_OVERSHOOT_OLD = {
    "pid": 11.065,
    "integral-backstepping": 11.060,
    "coupled-integral-backstepping": 11.060,
    "geometric-pid": 0.0,
}
"""Overshoot [%] of the 60 deg pitch step with the tuned sets and the old fixed limits
(commit d00bff7)."""

UPSET_PAST_LEVEL_OLD = {"pid": 41.61, "geometric-pid": 37.10}
"""Largest roll past level [deg] recovering from the 150 deg upset, tuned sets, old limits
(commit d00bff7)."""


@pytest.mark.slow
@pytest.mark.parametrize("law", sorted(STEP_OVERSHOOT_OLD))
def test_step_and_upset_do_not_overshoot_more_than_the_old_limits(flyart, law) -> None:
    """60 deg pitch step (attitude only) and the upset, tuned sets, derived limits.

    The step overshoot is at most the old limits' (0.01 % for rounding). The upset's roll
    past level is at most the old limits' (0.01 deg) for the laws whose defaults have
    position integral action (pid 34.1 deg against 41.6, geometric-pid 35.7 against 37.1);
    without conditional integration and the band (a plain clamp at the derived limits) the
    pid went to 48.6 deg.
    """
    gains = _tuned(law)
    sc = build_scenario("pitch-step", flyart, amplitude_deg=60.0)
    cfg = quadctl.SimConfig(duration=sc.duration, attitude_only=True)
    r = quadctl.simulate(law, sc.reference, config=cfg, gains=gains)
    from quadctl.sim.metrics import scenario_metrics

    m = scenario_metrics(r, sc)
    assert r.status_name == "ok"
    assert m["axes"]["pitch"]["overshoot_pct"] <= STEP_OVERSHOOT_OLD[law] + 0.01
    if law not in UPSET_PAST_LEVEL_OLD:
        return
    sc = build_scenario("upset", flyart)
    r = quadctl.simulate(
        law, sc.reference, x0=sc.x0, config=quadctl.SimConfig(duration=sc.duration), gains=gains
    )
    roll = np.degrees(np.asarray(r.euler))[:, 0]
    side = np.sign(roll[0])
    k = int(np.argmax(side * roll <= 0.0))  # first pass through level
    assert r.status_name == "ok" and k > 0
    assert float(np.max(-side * roll[k:])) <= UPSET_PAST_LEVEL_OLD[law] + 0.01
