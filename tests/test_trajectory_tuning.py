"""Time-domain tuning through the simulator (quadctl.tuning.trajectory) and its inputs.

One short flight (the disturbance hover, 1.5 s at 1 kHz: 0.5 s of the rotor-1 thrust bias,
geometric on the lee2010 vehicle from the DiffTune benchmark's gains, four of them tuned)
is shared by every test, and by the CLI test, through the module's compiled-function
cache: the file compiles one rollout jvp and one linearisation.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.references import Circle
from quadctl.tuning.errors import TuningError
from quadctl.tuning.trajectory import (
    DIFFTUNE_INITIAL_GAINS,
    MarginLimits,
    TrajectoryLoss,
    margin_check,
    margin_sensitivities,
    scenario_cases,
    tune_trajectory,
)

NAMES = ("kz", "kvz", "kR1", "kw1")
DURATION = 1.5
SCENARIO = "disturbance"
"""A flight without rotor saturation, so that the loss is smooth in the gains."""


@pytest.fixture(scope="module")
def lee():
    from quadctl.vehicle import load_vehicle

    return load_vehicle("lee2010")


@pytest.fixture(scope="module")
def gains0():
    import dataclasses

    from quadctl.controllers import get_controller

    g = get_controller("geometric").default_gains()
    return dataclasses.replace(g, **{k: np.float64(v) for k, v in DIFFTUNE_INITIAL_GAINS.items()})


@pytest.fixture(scope="module")
def loss(lee, gains0):
    cases = scenario_cases((SCENARIO,), lee, duration=DURATION)
    return TrajectoryLoss("geometric", lee, gains0, NAMES, cases)


def test_circle_derivatives_are_those_of_its_position():
    # each analytic derivative equals jax.jvp of the one below it (to round-off, 1e-12)
    ref = Circle()
    for t in (0.0, 0.7, 2.9):
        for k in range(4):
            _, d = jax.jvp(lambda s: ref.derivative(s, k), (jnp.asarray(t),), (jnp.ones(()),))
            np.testing.assert_allclose(d, ref.derivative(jnp.asarray(t), k + 1), atol=1e-12)
    # the DiffTune circle: x_d = (2(1 - cos t), 2 sin t, 0.1 sin t) m, 2 m up in NED
    p = np.asarray(ref.at(jnp.asarray(1.0)).pos_E)
    np.testing.assert_allclose(p, [2 * (1 - math.cos(1)), 2 * math.sin(1), -2 + 0.1 * math.sin(1)])


def test_lee2010_vehicle_is_the_papers():
    from quadctl.vehicle import load_vehicle

    v = load_vehicle("lee2010")
    assert float(v.mass) == 4.34
    np.testing.assert_array_equal(np.asarray(v.inertia), [0.082, 0.0845, 0.1377])
    assert float(v.K_Q / v.K_T) == pytest.approx(8.004e-4, rel=1e-4)  # c_tau_f of Lee 2010
    assert float(v.hover_rotor_speed) < float(v.max_rotor_speed)


@pytest.mark.slow
def test_gradient_matches_central_differences(loss):
    # forward-mode derivative of the whole rollout against central differences of the
    # loss itself, step 1e-3 in log-gain. Measured: the differences agree to 1.6e-7
    # relative at h = 1e-3 and 1e-4 (truncation 1e-5 at h = 1e-2, round-off 2e-6 at
    # h = 1e-5), so 1e-5 is a bound with margin that a wrong derivative would not meet
    theta = loss.theta0()
    j0, grad, mses, ok = loss.evaluate(theta)
    assert ok and j0 == pytest.approx(1.0)
    h = 1e-3
    fd = np.array([
        (loss.value(theta + h * e)[0] - loss.value(theta - h * e)[0]) / (2 * h)
        for e in np.eye(theta.size)
    ])  # fmt: skip
    assert np.all(np.isfinite(grad)) and np.max(np.abs(grad)) > 1e-3
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7 * np.max(np.abs(fd)))


@pytest.mark.slow
def test_reverse_mode_gradient_equals_forward_mode(loss, lee, gains0):
    # reverse mode through the checkpointed scan: finite (the hover start has zero moment
    # commands, where the mixer's unused scaling branch has an infinite derivative) and
    # the forward-mode gradient to 1e-8 relative, away from the start as well
    fwd = TrajectoryLoss("geometric", lee, gains0, NAMES, loss.cases)  # compiled by `loss`
    rev = TrajectoryLoss("geometric", lee, gains0, NAMES, loss.cases, mode="reverse")
    for theta in (fwd.theta0(), fwd.theta0() + np.linspace(-0.1, 0.1, len(NAMES))):
        jf, gf, mf, okf = fwd.evaluate(theta)
        jr, gr, mr, okr = rev.evaluate(theta)
        assert okf and okr and np.all(np.isfinite(gr)) and np.max(np.abs(gf)) > 1e-3
        assert jr == pytest.approx(jf, rel=1e-12)
        np.testing.assert_allclose(gr, gf, rtol=1e-8, atol=1e-8 * np.max(np.abs(gf)))
    with pytest.raises(TuningError, match="gradient mode"):
        TrajectoryLoss("geometric", lee, gains0, NAMES, loss.cases, mode="sideways")


@pytest.mark.slow
def test_margin_sensitivities_predict_the_margins(loss):
    # the linearised phase/gain margins against the exact check after a small step
    from quadctl.sim.config import SimConfig

    cfg, lim = SimConfig(), MarginLimits(loops=("position",))
    theta = loss.theta0()
    c0 = margin_check(loss.controller, loss.vehicle, loss.gains(theta), cfg, lim)
    sens = {m.label: m for m in margin_sensitivities(loss, theta, c0, cfg, lim)}
    step = np.array([0.02, -0.03, 0.02, 0.03])
    c1 = margin_check(loss.controller, loss.vehicle, loss.gains(theta + step), cfg, lim)
    checked = []
    for a0, a1 in zip(c0.axes, c1.axes):
        m = sens.get(f"PM {a0.loop} {a0.axis}")
        if m is None:  # a margin without a sensitivity (not driven by these gains)
            continue
        predicted = a0.margins.phase_margin + m.grad @ step
        change = a1.margins.phase_margin - a0.margins.phase_margin
        # first order: the error is O(|step|^2), well below 0.1 deg here, and the change
        # itself is not negligible on the axes these gains drive
        assert abs(a1.margins.phase_margin - predicted) < 0.1 + 0.1 * abs(change), a0.axis
        checked.append(a0.axis)
    assert checked, f"no phase margin of {[a.axis for a in c0.axes]} had a sensitivity"


@pytest.mark.slow
def test_tuning_lowers_the_loss_and_keeps_the_margins(loss, lee, gains0):
    lim = MarginLimits(30.0, 6.0)
    r = tune_trajectory("geometric", lee, gains0, NAMES, loss.cases, steps=3, limits=lim)
    assert r.loss_before == pytest.approx(1.0)
    assert r.loss_after < 0.9 * r.loss_before
    assert r.rms_after[SCENARIO] < r.rms_before[SCENARIO]
    assert r.margins_after.ok
    assert r.margins_after.phase_margin >= 30.0 and r.margins_after.gain_margin >= 6.0
    assert r.n_gradients <= 3 and len(r.history) == 3


def test_bad_requests_are_refused(loss, lee, gains0):
    with pytest.raises(TuningError, match="not fields"):
        TrajectoryLoss("geometric", lee, gains0, ("kx", "nope"), loss.cases)
    with pytest.raises(TuningError, match="at least one case"):
        TrajectoryLoss("geometric", lee, gains0, NAMES, [])
    with pytest.raises(TuningError, match="steps"):
        tune_trajectory("geometric", lee, gains0, NAMES, loss.cases, steps=0)
    # starting gains below the margin limits: refused, not "tuned" into compliance
    with pytest.raises(TuningError, match="margin limits"):
        tune_trajectory("geometric", lee, gains0, NAMES, loss.cases, steps=1,
                        limits=MarginLimits(phase_margin_deg=80.0))  # fmt: skip


def test_cli_writes_a_gains_file_with_the_figures_in_its_header(tmp_path, gains0, capsys):
    from quadctl.cli.main import main
    from quadctl.controllers.gains import gains_to_dict, load_gains, write_gains

    start = tmp_path / "start.toml"
    write_gains(start, "geometric", gains_to_dict(gains0), "DiffTune initial gains")
    out = tmp_path / "tuned"
    argv = ["tune", "--method", "trajectory", "--controller", "geometric", "--vehicle",
            "lee2010", "--gains", str(start), "--params", ",".join(NAMES), "--scenarios",
            SCENARIO, "--duration", str(DURATION), "--steps", "2", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    tuned = gains_to_dict(load_gains("geometric", out / "gains.toml"))
    before = gains_to_dict(gains0)
    assert {k for k in tuned if tuned[k] != before[k]} <= set(NAMES)
    assert any(tuned[k] != before[k] for k in NAMES)
    header = (out / "gains.toml").read_text().splitlines()[1]
    for part in ("--method trajectory", "loss 1 -> 0.", f"RMS {SCENARIO}", "margins before: PM",
                 "after: PM"):  # fmt: skip
        assert part in header, part
    assert "step" in (out / "report.txt").read_text()
    capsys.readouterr()
    # bad requests: one line and exit status 2, nothing written
    for bad, msg in (
        (["--params", "kx,nope"], "not gains of 'geometric'"),
        (["--method", "bogus"], "argument --method: invalid choice: 'bogus'"),
        (["--lr", "nan"], "argument --lr: must be a number in (0, 10]"),
        (["--scenarios", "nowhere"], "unknown scenario"),
    ):
        assert main(argv[:-2] + ["--out", str(tmp_path / "bad")] + bad) == 2
        assert msg in capsys.readouterr().err, msg
    assert not (tmp_path / "bad").exists()


def test_attitude_error_is_the_wrapped_euler_error_under_jit():
    # a log of two samples: roll 0.1 rad against 0, yaw 3.1 rad against -3.1 (0.083 rad
    # apart across the wrap): MSE = mean(0.1^2, (2 pi - 6.2)^2), to round-off
    from types import SimpleNamespace

    from quadctl.core.lie import euler_zyx_to_quat_wxyz
    from quadctl.tuning.trajectory import _tracking_mse

    q = jnp.stack([euler_zyx_to_quat_wxyz(jnp.array([0.1, 0.0, 0.0])),
                   euler_zyx_to_quat_wxyz(jnp.array([0.0, 0.0, 3.1]))])  # fmt: skip
    ref = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.0, -3.1]])
    log = SimpleNamespace(x=SimpleNamespace(quat_wxyz=q), ref_euler=ref)
    got = jax.jit(lambda: _tracking_mse(log, True))()
    assert float(got) == pytest.approx(0.5 * (0.1**2 + (2 * math.pi - 6.2) ** 2), rel=1e-9)
