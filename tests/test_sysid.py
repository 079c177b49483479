"""Replay and identification against known truth, and the command line on real slices.

Known truth: flights flown by quadctl's own plant. Real: ``tests/data/real-flights``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.cli.main import main
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import quat_wxyz_rotate
from quadctl.dynamics.state import PlantState
from quadctl.flightlogs.record import FlightRecord
from quadctl.sysid.flight import prepare_flight, rotor_speed_estimate
from quadctl.sysid.pwm import FOERSTER_2015, PwmMap
from quadctl.sysid.replay import _windows, constant_velocity, score_model
from quadctl.vehicle.derived import prepare_vehicle
from quadctl.vehicle.params import load_vehicle

DATA = Path(__file__).parent / "data" / "real-flights"
NB_FLYING = DATA / "nanobench" / "B3_figure8_medium_rep2_rows1501-1700_flying.csv.gz"
CF_FLYING = DATA / "eschmann-crazyflie" / "log10_records10159-11158.bin"
DT = 0.01


def _hover_pwm(pmap: PwmMap, vehicle: object) -> float:
    """PWM of one rotor at which the four lift the weight (Foerster's map, no battery term)."""
    w = np.roots([pmap.c2, pmap.c1, pmap.c0 - float(vehicle.mass) * GRAVITY / 4])
    return float(w[w > 0][0] * pmap.full_scale)


def synthetic_flight(vehicle, pmap: PwmMap, seconds: float = 3.0, seed: int = 0) -> FlightRecord:
    """Fly smooth random PWM around hover with the plant itself; log it as a record."""
    n = int(round(seconds / DT))
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    hover = _hover_pwm(pmap, vehicle) * 1.02
    pwm = np.full((n, 4), hover)
    for k in range(4):  # a few slow sines per rotor: small moments, no saturation
        f, ph = rng.uniform(0.5, 3.0, 2), rng.uniform(0, 2 * np.pi, 2)
        pwm[:, k] += 300.0 * (
            np.sin(2 * np.pi * f[0] * t + ph[0]) + np.sin(2 * np.pi * f[1] * t + ph[1])
        )
    prepared = prepare_vehicle(dataclasses.replace(vehicle, name="replay"))
    thr = pmap.throttle(jnp.asarray(pwm), None, prepared)
    omega0 = prepared.motor_gain * thr[0]
    x0 = PlantState(
        pos_E=jnp.array([0.0, 0.0, -2.0]),
        vel_E=jnp.zeros(3),
        quat_wxyz=jnp.array([1.0, 0.0, 0.0, 0.0]),
        omega_B=jnp.zeros(3),
        rotor_speed=omega0,
    )
    xs = jax.tree_util.tree_map(
        lambda a: a[0],
        _windows(
            jax.tree_util.tree_map(lambda a: a[None], x0),
            thr[None, : n - 1],
            prepared,
            jnp.asarray(DT),
        ),
    )
    # the accelerometer: specific force R^T (a - g) from the plant's own derivative
    from quadctl.sysid.replay import _derivative

    acc = jax.vmap(lambda x, u: _derivative(x, u, prepared).vel_E)(xs, thr)
    conj = xs.quat_wxyz * jnp.array([1.0, -1.0, -1.0, -1.0])
    f_B = jax.vmap(quat_wxyz_rotate)(conj, acc - jnp.array([0.0, 0.0, GRAVITY]))
    return FlightRecord(
        source="synthetic",
        format="test",
        time_s=t,
        rotor_pwm=pwm,
        rate_B=np.asarray(xs.omega_B),
        specific_force_B=np.asarray(f_B),
        pos_E=np.asarray(xs.pos_E),
        vel_E=np.asarray(xs.vel_E),
        quat_wxyz=np.asarray(xs.quat_wxyz),
    )


@pytest.mark.slow
def test_replay_of_a_flight_flown_by_the_plant_has_no_error() -> None:
    """The plant replaying its own flight: position error below 1 mm at 0.5 s.

    What is left is the rotor-speed estimate (the exact discretisation of the lag against
    RK4) and nothing else: windows, commands and states line up sample for sample.
    """
    with jax.enable_x64(True):
        vehicle = load_vehicle("crazyflie")
        rec = synthetic_flight(vehicle, FOERSTER_2015)
        flight = prepare_flight(rec, align=False)
        assert flight.airborne.sum() > 250
        score, _, _ = score_model("self", flight, FOERSTER_2015, vehicle, 0.5, 0.1)
        cv = constant_velocity(flight, 0.5, 0.1)
    h = {x.horizon_s: x for x in score.horizons}
    assert h[0.5].position_median_m < 1e-3, h[0.5]
    assert h[0.1].attitude_median_deg < 0.05 and h[0.1].rate_median_dps < 0.5
    # the one-step acceleration against central differences of the velocity: O(dt^2)
    assert score.one_step_accel_rmse_mps2 < 0.02
    # and the baseline is worse by far (the flight does accelerate)
    assert cv.horizons[-1].position_median_m > 20 * h[0.5].position_median_m


def test_rotor_speed_estimate_is_the_exact_first_order_lag() -> None:
    """A step of throttle: Omega_k = k_m u (1 - exp(-k dt / tau)) from rest."""
    with jax.enable_x64(True):
        vehicle = load_vehicle("crazyflie")
        u = jnp.concatenate([jnp.zeros((1, 4)), jnp.full((50, 4), 100.0)])
        omega = np.asarray(rotor_speed_estimate(u, vehicle, DT))
    k = np.arange(50)
    expected = 5.2 * 100.0 * (1 - np.exp(-k * DT / float(vehicle.motor_time_constant)))
    np.testing.assert_allclose(omega[1:, 0], expected, rtol=1e-12, atol=1e-9)


def test_pwm_map_foerster_hover_and_battery_term() -> None:
    """Foerster's fit: 4 rotors at about 36,000 PWM lift 27 g; w scales with V^gamma."""
    with jax.enable_x64(True):
        pwm = _hover_pwm(FOERSTER_2015, load_vehicle("crazyflie"))
        assert 35000 < pwm < 38000
        m = dataclasses.replace(FOERSTER_2015, voltage_exponent=1.0)
        t_full = m.thrust(jnp.full((1, 4), 30000.0), jnp.array([4.2]))
        t_half = m.thrust(jnp.full((1, 4), 60000.0), jnp.array([2.1]))
        np.testing.assert_allclose(t_full, t_half, rtol=1e-12)  # PWM V is what counts
        assert float(m.thrust(jnp.zeros((1, 4)), None)[0, 0]) == 0.0


def test_cli_replay_on_the_real_slice(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "replay"
    rc = main(
        ["replay", str(NB_FLYING), "--vehicle", "crazyflie", "--out", str(out), "--horizon", "0.5"]
    )
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["one_step_accel_rmse_mps2"] > 0
    assert [h["horizon_s"] for h in m["horizons"]] == [0.1, 0.25, 0.5]
    keys = {
        "horizon_s",
        "position_median_m",
        "position_p90_m",
        "velocity_median_mps",
        "attitude_median_deg",
        "rate_median_dps",
    }
    assert keys <= set(m["horizons"][0])
    assert (out / "replay.png").stat().st_size > 10_000
    assert "constant velocity" in capsys.readouterr().out


def test_cli_replay_of_a_log_without_pose_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    rc = main(["replay", str(CF_FLYING), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "no motion-capture pose" in err and "\n" not in err


@pytest.mark.slow
def test_identify_recovers_the_parameters_of_a_flight_flown_by_the_plant() -> None:
    """Noise-free data from known parameters: the fit finds them within a few per cent."""
    from quadctl.sysid.identify import NAMES, identify, rotor_scales

    with jax.enable_x64(True):
        truth = dataclasses.replace(
            load_vehicle("crazyflie"),
            inertia=np.array([2.0e-5, 2.6e-5, 2.17e-5 / 2.8e-5 * 4.6e-5]),
            motor_time_constant=np.float64(0.025),
            K_Q=np.float64(1.0e-9),
            drag_linear=np.array([0.01, 0.012, 0.005]),
            drag_quadratic=np.zeros(3),
            rotor_drag=np.zeros(3),
        )
        pmap = dataclasses.replace(FOERSTER_2015, c0=0.0, rotor_scale=(1.04, 0.97, 1.02, 0.97))
        rec = synthetic_flight(truth, pmap, seconds=4.0, seed=3)
        result = identify([rec], load_vehicle("crazyflie"), iterations=30)
        p = dict(zip(NAMES, result.params))
        scales = np.asarray(rotor_scales(jnp.asarray(result.params)))
    assert result.delay_s == 0.0
    np.testing.assert_allclose(scales, pmap.rotor_scale, rtol=0.01)
    np.testing.assert_allclose([p["inertia_xx"], p["inertia_yy"]], [2.0e-5, 2.6e-5], rtol=0.05)
    np.testing.assert_allclose(p["motor_time_constant"], 0.025, rtol=0.1)
    # the thrust map where it was flown (about hover): within 1 %
    w = np.linspace(0.52, 0.6, 5)
    np.testing.assert_allclose(
        p["thrust_linear_N"] * w + p["thrust_quadratic_N"] * w**2,
        pmap.c1 * w + pmap.c2 * w**2,
        rtol=0.01,
    )


def test_allan_deviation_of_white_noise_gives_its_density() -> None:
    """White noise of std s sampled every dt has density N = s sqrt(dt) (within 10 %)."""
    from quadctl.sysid.allan import allan_deviation, fit_noise

    dt, s = 1e-3, 0.02
    x = np.random.default_rng(5).normal(0.0, s, size=(20_000, 3))
    fit = fit_noise(x, dt)
    np.testing.assert_allclose(fit.density, s * np.sqrt(dt), rtol=0.1)  # taus to 2 s: scatter
    taus = np.array([0.01, 0.1])
    np.testing.assert_allclose(
        allan_deviation(x[:, 0], dt, taus), s * np.sqrt(dt / taus), rtol=0.1
    )  # slope -1/2


def test_crazyflie_imu_preset_loads_with_the_fitted_densities() -> None:
    """The shipped sensors file: BMI088-like densities (datasheet 2.4e-4, 1.7e-3)."""
    from quadctl.sensors.imu import load_sensors

    m = load_sensors("crazyflie-imu")
    assert 1e-4 < float(m.gyro_noise) < 4e-4  # rad/s/sqrt(Hz)
    assert 5e-4 < float(m.accel_noise) < 3e-3  # m/s^2/sqrt(Hz)


@pytest.mark.slow
def test_cli_identify_on_the_real_slice_writes_a_vehicle_simulate_accepts(tmp_path: Path) -> None:
    out = tmp_path / "id"
    rc = main(["identify", str(NB_FLYING), "--out", str(out), "--name", "slice"])
    assert rc == 0
    vehicle = load_vehicle(out / "slice.toml")
    assert float(vehicle.mass) == 0.027
    fit = json.loads((out / "fit.json").read_text())
    assert set(fit["parameters"]) >= {"thrust_linear_N", "inertia_xx", "motor_time_constant"}
    assert (out / "fit.html").read_text().count("<img") >= 1
    assert (
        main(
            [
                "replay",
                str(NB_FLYING),
                "--vehicle",
                str(out / "slice.toml"),
                "--out",
                str(tmp_path / "r"),
                "--horizon",
                "0.25",
            ]
        )
        == 0
    )


def test_a_bad_pwm_map_table_is_one_line(tmp_path: Path) -> None:
    from quadctl.vehicle.params import VehicleError, load_pwm_map

    text = (
        Path(__file__).parent.parent / "src/quadctl/vehicle/presets/crazyflie-nanobench.toml"
    ).read_text()
    assert load_pwm_map("crazyflie-nanobench").voltage_exponent > 0
    assert load_pwm_map("crazyflie") is None  # the shipped preset has none: Foerster's map
    bad = tmp_path / "v.toml"
    bad.write_text(text.replace("voltage_exponent = ", "voltage_exponent = 1e9 #"))
    with pytest.raises(VehicleError, match="voltage_exponent"):
        load_pwm_map(bad)
    bad.write_text(text.replace("rotor_scale = [", "rotor_scale = [1.0, "))
    with pytest.raises(VehicleError, match="rotor_scale"):
        load_vehicle(bad)


def test_differential_gain_scales_the_commands_about_their_mean() -> None:
    """Kappa 1 leaves the map alone; kappa 0 gives each rotor the mean command's thrust."""
    pwm = jnp.array([[40000.0, 44000.0, 48000.0, 52000.0]])
    one = dataclasses.replace(FOERSTER_2015, c0=0.0)
    none = dataclasses.replace(one, differential_gain=0.0)
    half = dataclasses.replace(one, differential_gain=0.5)
    np.testing.assert_allclose(none.thrust(pwm, None), one.thrust(jnp.full((1, 4), 46000.0), None))
    np.testing.assert_allclose(
        half.thrust(pwm, None), one.thrust(jnp.array([[43000.0, 45000, 47000, 49000]]), None)
    )


def test_savitzky_golay_angular_acceleration_of_a_sine() -> None:
    """A 1 Hz sine at 100 Hz: the derivative within 1 % (a quadratic over 90 ms: 0.8 %).

    A held sample spikes a central difference by ``step / (2 dt)``; the fit spreads it.
    """
    from quadctl.sysid.identify import angular_acceleration

    t = np.arange(300) * DT
    w = np.stack([np.sin(2 * np.pi * t)] * 3, axis=1)
    a = angular_acceleration(w, DT)
    exact = 2 * np.pi * np.cos(2 * np.pi * t)[:, None].repeat(3, 1)
    np.testing.assert_allclose(a[10:-10], exact[10:-10], atol=0.01 * 2 * np.pi)
    held = w.copy()
    held[150] = held[149]
    central = np.zeros_like(w)
    central[1:-1] = (held[2:] - held[:-2]) / (2 * DT)
    jump_cd = np.abs(central - exact)[10:-10].max()
    jump_sg = np.abs(angular_acceleration(held, DT) - exact)[10:-10].max()
    assert jump_sg < 0.5 * jump_cd


def test_fixing_an_unknown_parameter_is_one_line() -> None:
    from quadctl.sysid.flight import SysidError
    from quadctl.sysid.identify import identify

    with pytest.raises(SysidError, match="cannot fix inertia_zz"):
        identify([], load_vehicle("crazyflie"), fixed={"inertia_zz": 1e-5})


def test_shipped_nanobench_preset_has_a_plausible_inertia_and_yaw_coefficient() -> None:
    """Within 50 % of Foerster's Crazyflie (1.4e-5, 1.4e-5, 2.17e-5 kg m^2); K_Q/K_T 1-50 mm."""
    v = load_vehicle("crazyflie-nanobench")
    np.testing.assert_allclose(np.asarray(v.inertia), [1.4e-5, 1.4e-5, 2.17e-5], rtol=0.5)
    assert 1e-3 < float(v.K_Q) / float(v.K_T) < 5e-2  # m


def _hover_inputs(omega_B: np.ndarray):
    from quadctl.core.signals import Measurement, Reference

    z3 = jnp.zeros(3)
    meas = Measurement(
        pos_E=jnp.array([0.0, 0.0, -1.0]),
        vel_E=z3,
        quat_wxyz=jnp.array([1.0, 0.0, 0.0, 0.0]),
        omega_B=jnp.asarray(omega_B),
    )
    ref = Reference(
        pos_E=jnp.array([0.0, 0.0, -1.0]),
        vel_E=z3,
        acc_E=z3,
        jerk_E=z3,
        snap_E=z3,
        yaw=jnp.zeros(()),
        yaw_rate=jnp.zeros(()),
        yaw_acc=jnp.zeros(()),
        euler=z3,
        euler_rate=z3,
        euler_acc=z3,
    )
    return meas, ref


def test_crazyflie_pid_converts_firmware_counts_to_si_through_the_mixing() -> None:
    """At hover, T = 4 k c_T; a roll-rate error of 1 deg/s gives L = 2 l k (250 + 500 dt)."""
    from quadctl.controllers.crazyflie_pid import CONTROLLER as ctrl

    vehicle = prepare_vehicle(load_vehicle("crazyflie-nanobench"))
    gains = ctrl.gains_type()
    k = float(gains.thrust_per_count_N)
    gains = dataclasses.replace(
        gains, thrust_base=np.float64(float(vehicle.mass) * GRAVITY / (4 * k))
    )
    dt = 0.002
    meas, ref = _hover_inputs(np.zeros(3))
    out = ctrl.update(
        0.0, meas, ref, ctrl.init(gains, vehicle), gains, vehicle, dt=dt, attitude_only=False
    )
    np.testing.assert_allclose(out.wrench, [float(vehicle.mass) * GRAVITY, 0, 0, 0], atol=1e-12)
    meas, ref = _hover_inputs(np.array([-np.pi / 180.0, 0.0, 0.0]))  # 1 deg/s too slow
    out = ctrl.update(
        0.0, meas, ref, ctrl.init(gains, vehicle), gains, vehicle, dt=dt, attitude_only=False
    )
    lever = float(vehicle.arm_length) / np.sqrt(2.0)
    np.testing.assert_allclose(out.wrench[1], 2 * lever * k * (250.0 + 500.0 * dt), rtol=1e-9)
    np.testing.assert_allclose(out.wrench[2:], 0.0, atol=1e-15)


@pytest.mark.slow
def test_held_inertia_fit_finds_kappa_one_on_commands_that_act_in_full() -> None:
    """Plant-flown data, inertia, K_Q and motor lag held at the truth: kappa = 1 within 5 %.

    (The Savitzky-Golay derivative's attenuation of the 0.5-3 Hz content is within that.)
    """
    from quadctl.sysid.identify import NAMES, identify

    with jax.enable_x64(True):
        truth = dataclasses.replace(
            load_vehicle("crazyflie"),
            motor_time_constant=np.float64(0.03),
            drag_quadratic=np.zeros(3),
            rotor_drag=np.zeros(3),
        )
        pmap = dataclasses.replace(FOERSTER_2015, c0=0.0)
        rec = synthetic_flight(truth, pmap, seconds=4.0, seed=4)
        held = {"inertia_xx": None, "inertia_yy": None, "torque_coefficient_KQ": None}
        held["motor_time_constant"] = 0.03
        fit = dict(zip(NAMES, identify([rec], truth, fixed=held, staged=True).params))
    np.testing.assert_allclose(fit["command_differential_gain"], 1.0, rtol=0.05)
