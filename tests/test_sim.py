"""Simulation loop: jit/batch/single agreement, decimation, status, result files, references."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers.gains import BacksteppingGains, GainsError
from quadctl.core.errors import QuadctlError
from quadctl.dynamics.state import hover_state
from quadctl.references import AttitudeStep, Figure8, Hover
from quadctl.sim.api import simulate, simulate_batch
from quadctl.sim.config import SimConfig
from quadctl.sim.result import SimResult

HOVER_CFG = SimConfig(duration=2.0, log_dt=1e-3)  # every step


def _stack(items):
    return jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(x) for x in a]), *items)


@pytest.mark.slow
def test_batch_matches_single_runs(flyart):
    ref = Hover(pos_E=np.array([0.0, 0.0, -2.0]))
    starts = [np.array([0.3, -0.2, -1.8]), np.array([-0.5, 0.1, -2.4]), np.array([0.0, 0.4, -2.0])]
    x0s = [hover_state(flyart, pos_E=p) for p in starts]
    singles = [simulate("backstepping", ref, gains="thesis", x0=x0, config=HOVER_CFG) for x0 in x0s]
    batch = simulate_batch(
        "backstepping", ref, gains="thesis", x0=_stack(x0s), batched=["x0"], config=HOVER_CFG
    )
    assert batch.pos_E.shape == (3, 2000, 3)
    for i, s in enumerate(singles):
        # same XLA ops, vectorised: agreement to 1e-12 m (x64)
        np.testing.assert_allclose(batch.pos_E[i], s.pos_E, atol=1e-12, rtol=0)
        np.testing.assert_allclose(batch.omega_B[i], s.omega_B, atol=1e-12, rtol=0)
        assert int(batch.status[i]) == int(s.status) == 0


@pytest.mark.slow
def test_batch_over_gains_and_eager_agree(flyart):
    ref = Hover()
    x0 = hover_state(flyart, pos_E=np.array([0.2, 0.0, -1.9]))
    gs = [BacksteppingGains(), BacksteppingGains(a1=np.float64(4.0), a2=np.float64(4.0))]
    # a batch of 2 is sharded over the 2 host devices conftest asks for: same numbers
    assert len(jax.local_devices()) == 2
    batch = simulate_batch(
        "backstepping", ref, x0=x0, gains=_stack(gs), batched=["gains"], config=HOVER_CFG
    )
    one = simulate("backstepping", ref, x0=x0, gains=gs[1], config=HOVER_CFG)
    np.testing.assert_allclose(batch.pos_E[1], one.pos_E, atol=1e-12, rtol=0)
    # eager (no jit) evaluation of the same rollout gives the same numbers to 1e-12
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.loop import FlightInputs, build_rollout

    cfg = SimConfig(duration=0.003, log_dt=1e-3)  # 3 steps: op-by-op evaluation is slow
    short = simulate("backstepping", ref, gains="thesis", x0=x0, config=cfg)
    with jax.enable_x64(True), jax.disable_jit():
        fn = build_rollout(get_controller("backstepping"), cfg, False)
        _, log = fn(
            FlightInputs(
                x0,
                flyart,
                BacksteppingGains(),
                ref,
                no_disturbance(),
                SensorNoise(),
                jax.random.PRNGKey(0),
            )
        )
    np.testing.assert_allclose(np.asarray(log.x.pos_E), short.pos_E, atol=1e-12, rtol=0)


@pytest.mark.slow
def test_chunked_batch_equals_one_vmap(flyart):
    """Flying a batch a few vehicles at a time on each device changes numbers at round-off only."""
    from quadctl.sim.api import batch_layout

    n = 6
    x0 = jax.vmap(lambda z: hover_state(flyart, pos_E=jnp.array([0.1, 0.0, z])))(
        jnp.linspace(-2.0, -1.5, n)
    )
    cfg = SimConfig(duration=0.1, log_dt=0.01)
    assert batch_layout(n, chunk=2) == (2, 2)  # 3 vehicles per device, flown 2 at a time
    assert batch_layout(n, chunk=0) == (0, 2) and batch_layout(7, chunk=2) == (2, 1)
    whole = simulate_batch(
        "backstepping", Hover(), gains="thesis", x0=x0, batched=["x0"], config=cfg, chunk=0
    )
    parts = simulate_batch(
        "backstepping", Hover(), gains="thesis", x0=x0, batched=["x0"], config=cfg, chunk=2
    )
    np.testing.assert_allclose(parts.pos_E, whole.pos_E, atol=1e-12, rtol=0)
    np.testing.assert_allclose(parts.rotor_speed, whole.rotor_speed, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(parts.status, whole.status)
    assert not np.allclose(whole.pos_E[0], whole.pos_E[-1])  # the vehicles differ


@pytest.mark.slow
def test_batched_layouts_equal_vmap_of_the_rollout(flyart):
    """The vectorised step inside one scan (both layouts, chunked) = vmap of the rollout.

    The reference is ``jax.vmap`` of the single-vehicle rollout; batched starts, noise
    seeds and gains, a decimated log (10 periods a sample): equal to 1e-12 m (x64).
    """
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.api import compiled_rollout
    from quadctl.sim.loop import FlightInputs

    n = 5
    ctrl = get_controller("backstepping")
    cfg = SimConfig(duration=0.1, log_dt=0.01)
    noise = SensorNoise(pos_std=np.float64(0.01), gyro_bias_std=np.float64(0.02))
    batched = ("gains", "key", "x0")
    with jax.enable_x64(True):
        x0 = jax.vmap(lambda z: hover_state(flyart, pos_E=jnp.array([0.1, 0.0, z])))(
            jnp.linspace(-2.0, -1.5, n)
        )
        gains = _stack([BacksteppingGains(a1=np.float64(a)) for a in np.linspace(2.0, 6.0, n)])
        keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(n))
        inputs = FlightInputs(x0, flyart, gains, Hover(), no_disturbance(), noise, keys, None)
        ref_carry, ref_log = compiled_rollout(ctrl, cfg, True, batched, 0, 1, "vmap-of-scan")(
            inputs
        )
        for layout, chunk in (("vehicles-first", 2), ("vehicles-last", 0)):
            carry, log = compiled_rollout(ctrl, cfg, True, batched, chunk, 1, layout)(inputs)
            assert log.x.pos_E.shape == ref_log.x.pos_E.shape == (n, 10, 3)
            np.testing.assert_allclose(log.x.pos_E, ref_log.x.pos_E, atol=1e-12, rtol=0)
            np.testing.assert_allclose(log.meas.pos_E, ref_log.meas.pos_E, atol=1e-12, rtol=0)
            np.testing.assert_allclose(log.wrench, ref_log.wrench, atol=1e-9, rtol=0)
            np.testing.assert_array_equal(log.t, ref_log.t)
            np.testing.assert_array_equal(carry.status, ref_carry.status)
            np.testing.assert_array_equal(carry.step, ref_carry.step)
    assert not np.allclose(ref_log.meas.pos_E[0], ref_log.meas.pos_E[1])  # the runs differ


def test_decimated_log_samples_the_same_run():
    ref = AttitudeStep(amplitude=np.array([0.0, 0.3, 0.0]))
    full = simulate(
        "backstepping",
        ref,
        gains="thesis",
        config=SimConfig(duration=1.0, attitude_only=True, log_dt=1e-3),
    )
    dec = simulate(
        "backstepping",
        ref,
        gains="thesis",
        config=SimConfig(duration=1.0, attitude_only=True, log_dt=0.01),
    )
    assert dec.t.shape == (100,)
    np.testing.assert_allclose(dec.t, full.t[::10], atol=1e-12)
    np.testing.assert_array_equal(dec.quat_wxyz, full.quat_wxyz[::10])


def test_control_rate_zero_order_hold(flyart):
    """Controller at 250 Hz, physics at 1 kHz.

    The throttle logged at t_k is held over the four physics steps to t_k+1, so each rotor follows
    the first-order lag exactly, Omega_k+1 = k_m Th_k + (Omega_k - k_m Th_k) exp(-4 ms / tau) (RK4:
    1e-9 relative).
    """
    r = simulate(
        "backstepping",
        AttitudeStep(amplitude=np.array([0.0, 0.3, 0.0]), step_time=np.float64(0.0)),
        gains="thesis",
        config=SimConfig(duration=0.2, control_dt=0.004, attitude_only=True),
    )
    assert r.t.shape == (50,)
    assert np.all(np.diff(r.t) == pytest.approx(0.004))
    cmd = float(flyart.motor_gain) * r.throttle[:-1]
    decay = math.exp(-0.004 / float(flyart.motor_time_constant))
    held = cmd + (r.rotor_speed[:-1] - cmd) * decay
    np.testing.assert_allclose(r.rotor_speed[1:], held, rtol=1e-8)
    assert np.ptp(r.throttle[:, 0]) > 1.0  # the command does change from update to update


def test_divergence_is_flagged_not_nan(flyart):
    # 20 N m about x_B, far beyond the rotors (~1 N m) and the damping: |p| passes 200 rad/s
    from quadctl.dynamics.rigid_body import Disturbance

    dist = Disturbance(
        force_E=np.zeros(3),
        torque_B=np.array([20.0, 0.0, 0.0]),
        force_B=np.zeros(3),
        t_start=np.float64(0.1),
    )
    r = simulate(
        "backstepping",
        AttitudeStep(amplitude=np.array([0.0, 0.3, 0.0])),
        gains="thesis",
        disturbance=dist,
        config=SimConfig(duration=3.0, attitude_only=True),
    )
    assert r.status_name == "diverged"
    assert np.isfinite(r.t_event)
    for name in ("pos_E", "vel_E", "quat_wxyz", "omega_B", "wrench", "rotor_speed"):
        assert np.all(np.isfinite(getattr(r, name))), name


def test_singularity_flagged(flyart):
    # start just beyond the Euler-law limit (89 deg pitch): SINGULAR at t = 0, finite log
    x0 = hover_state(
        flyart, pos_E=np.array([0.0, 0.0, -10.0]), euler=np.array([0.0, math.radians(89.5), 0.0])
    )
    r = simulate(
        "backstepping",
        Hover(pos_E=np.array([0.0, 0.0, -10.0])),
        gains="thesis",
        x0=x0,
        config=SimConfig(duration=0.5),
    )
    assert r.status_name == "singular" and float(r.t_event) == 0.0
    assert np.all(np.isfinite(r.wrench)) and np.all(np.isfinite(r.pos_E))


def test_hit_ground_flagged(flyart):
    """From 2 m with a 30 N downward push (more than the rotors' 28 N).

    The vehicle must hit the ground faster than the 1 m/s limit. The impact time is bracketed
    analytically by the fall with no thrust, sqrt(2 h / (g + F/m)) = 0.317 s, and with full thrust,
    sqrt(2 h / (g + F/m - T_max/m)) = 0.58 s.
    """
    from quadctl.dynamics.rigid_body import Disturbance

    x0 = hover_state(flyart, pos_E=np.array([0.0, 0.0, -2.0]))
    push = Disturbance(
        force_E=np.array([0.0, 0.0, 30.0]),
        torque_B=np.zeros(3),
        force_B=np.zeros(3),
        t_start=np.float64(0.0),
    )
    r = simulate(
        "backstepping",
        Hover(pos_E=np.array([0.0, 0.0, -2.0])),
        gains="thesis",
        x0=x0,
        disturbance=push,
        config=HOVER_CFG,
    )
    assert r.status_name == "hit_ground"
    g, m, h = 9.81, float(flyart.mass), 2.0
    t_max = 4 * float(flyart.K_T) * float(flyart.max_rotor_speed) ** 2
    assert (
        math.sqrt(2 * h / (g + 30.0 / m))
        <= float(r.t_event)
        <= math.sqrt(2 * h / (g + (30.0 - t_max) / m))
    )
    assert np.all(r.pos_E[:, 2] <= 0.0)  # never below the ground


def test_result_roundtrip(tmp_path):
    r = simulate(
        "backstepping",
        AttitudeStep(amplitude=np.array([0.0, 0.3, 0.0])),
        gains="thesis",
        config=SimConfig(duration=1.0, attitude_only=True, log_dt=0.01),
        meta={"scenario": "x"},
    )
    r.save_npz(tmp_path / "a.npz")
    back = SimResult.load_npz(tmp_path / "a.npz")
    np.testing.assert_array_equal(back.quat_wxyz, r.quat_wxyz)
    assert back.meta["scenario"] == "x" and back.meta["controller"] == "backstepping"
    r.save_csv(tmp_path / "a.csv")
    cols = SimResult.load_csv_columns(tmp_path / "a.csv")
    np.testing.assert_allclose(cols["euler_theta [rad]"], r.euler[:, 1], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(cols["t [s]"], r.t, atol=1e-9)


def test_figure8_derivatives_match_jvp():
    f8 = Figure8(amplitude=np.float64(1.3), omega=np.float64(0.9))
    with jax.enable_x64(True):
        for t in (0.0, 0.7, 3.1):
            t = jnp.asarray(t)
            for k in range(4):
                _, dk = jax.jvp(lambda s: f8.derivative(s, k), (t,), (jnp.ones(()),))
                # analytic derivative k+1 against forward-mode AD of derivative k: 1e-12
                np.testing.assert_allclose(
                    np.asarray(dk), np.asarray(f8.derivative(t, k + 1)), atol=1e-12
                )
            ref = f8.at(t)
            np.testing.assert_allclose(
                np.asarray(ref.snap_E), np.asarray(f8.derivative(t, 4)), atol=0
            )


def test_bad_inputs():
    ref = Hover()
    from quadctl.controllers import ControllerError

    with pytest.raises(ControllerError, match="unknown controller 'nope'"):
        simulate("nope", ref)
    with pytest.raises(GainsError, match="'a1' must be finite"):
        simulate("backstepping", ref, gains=BacksteppingGains(a1=np.float64(np.nan)))
    with pytest.raises(GainsError, match="'a2' must be positive"):
        simulate("backstepping", ref, gains=BacksteppingGains(a2=np.float64(-1.0)))
    with pytest.raises(QuadctlError, match="non-finite"):
        simulate("backstepping", Hover(pos_E=np.array([0.0, np.nan, -2.0])), gains="thesis")
    with pytest.raises(QuadctlError, match="'duration' must be"):
        SimConfig(duration=-1.0)


@pytest.mark.slow
def test_noise_is_seeded_and_has_its_std():
    from quadctl.sensors.sensors import SensorNoise

    noise = SensorNoise(gyro_std=np.float64(0.01), pos_std=np.float64(0.02))
    cfg = SimConfig(duration=1.0, attitude_only=True, sensor_delay=0.0)
    ref = AttitudeStep(amplitude=np.zeros(3))
    a = simulate("backstepping", ref, gains="thesis", noise=noise, seed=1, config=cfg)
    b = simulate("backstepping", ref, gains="thesis", noise=noise, seed=1, config=cfg)
    c = simulate("backstepping", ref, gains="thesis", noise=noise, seed=2, config=cfg)
    np.testing.assert_array_equal(a.meas_omega_B, b.meas_omega_B)  # same seed, same noise
    assert np.abs(a.meas_omega_B - c.meas_omega_B).max() > 1e-3
    # with no delay, meas - true is the noise itself: sample std within 10 % of 0.01
    # (1000 x 3 samples)
    assert np.std(a.meas_omega_B - a.omega_B) == pytest.approx(0.01, rel=0.1)
    assert np.std(a.meas_pos_E - a.pos_E) == pytest.approx(0.02, rel=0.1)


@pytest.mark.slow
def test_batch_over_vehicles(flyart):
    heavy = dataclasses.replace(flyart, mass=np.float64(1.2))
    ref = Hover()
    x0 = hover_state(flyart, pos_E=np.array([0.0, 0.0, -2.0]))
    batch = simulate_batch(
        "backstepping",
        ref,
        gains="thesis",
        x0=x0,
        vehicle=_stack([flyart, heavy]),
        batched=["vehicle"],
        config=HOVER_CFG,
    )
    one = simulate("backstepping", ref, gains="thesis", x0=x0, vehicle=heavy, config=HOVER_CFG)
    np.testing.assert_allclose(batch.pos_E[1], one.pos_E, atol=1e-12, rtol=0)
    assert np.abs(batch.pos_E[0] - batch.pos_E[1]).max() > 1e-4  # the heavier one sags first
