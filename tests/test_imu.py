"""IMU and motion capture: noise density, bias random walk, rate and latency, the filter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_wind import _open_loop

from quadctl.dynamics.wind import make_wind
from quadctl.references.trajectories import Hover
from quadctl.sensors.imu import SensorError, SensorModel, load_sensors, sensors_from_dict
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.sim.perturbation import Perturbation


def _fly(vehicle, model, duration=2.0, wind=None, seed=3, **cfg):
    cfg = {"log_dt": 1e-3, **cfg}  # log every physics step
    config = SimConfig(duration=duration, sensor_delay=0.0, max_sensor_delay=0.01, **cfg)
    pert = Perturbation(sensors=model, wind=wind)
    return simulate(
        _open_loop(vehicle), Hover(), vehicle=vehicle, config=config, perturbation=pert, seed=seed
    )


@pytest.mark.slow
def test_gyro_noise_density_and_bias_walk(flyart):
    # Level open-loop hover: the true rates are 0, so the gyro reads its errors alone.
    # 1 kHz: per-sample std = density / sqrt(1 ms); 3 x 2000 samples: 2 % scatter, 5 % bound.
    r = _fly(flyart, SensorModel(gyro_noise=np.float64(0.002)))
    np.testing.assert_allclose(np.std(r.meas_omega_B), 0.002 / np.sqrt(1e-3), rtol=0.05)
    # Random walk alone: increments of std walk * sqrt(1 ms).
    r = _fly(flyart, SensorModel(gyro_bias_walk=np.float64(0.01)))
    np.testing.assert_allclose(
        np.std(np.diff(r.meas_omega_B, axis=0)), 0.01 * np.sqrt(1e-3), rtol=0.05
    )


@pytest.mark.slow
def test_mocap_rate_and_latency(flyart):
    # Open-loop drift in wind; motion capture every 8 steps, 5 steps late, no noise: the
    # position held from sample k (k % 8 == 0) is the true position at k - 5, exactly.
    model = SensorModel(mocap_period_steps=np.int32(8), mocap_latency_steps=np.int32(5))
    r = _fly(flyart, model, duration=0.5, wind=make_wind((0.0, 6.0, 0.0)))
    k = np.arange(len(r.t))
    sample = (k // 8) * 8
    np.testing.assert_array_equal(r.meas_pos_E, r.pos_E[np.maximum(sample - 5, 0)])
    assert np.ptp(r.pos_E[:, 1]) > 1e-3


@pytest.mark.slow
def test_complementary_filter_steady_error_is_bias_over_gain(flyart):
    # Passive complementary filter without bias estimation (Mahony 2008): a constant gyro
    # bias b leaves an attitude error +b/k per axis (the estimate leans with the bias),
    # k = k_acc (roll), k_acc + k_heading
    # (pitch: both directions see it), k_heading (yaw). Level hover, no other errors.
    k_a, k_h = 5.0, 2.0
    model = SensorModel(
        gyro_bias=np.float64(0.02),
        comp_gain_acc=np.float64(k_a),
        comp_gain_heading=np.float64(k_h),
        attitude="complementary",
    )
    r = _fly(flyart, model, duration=4.0, log_dt=0.01)
    bias = r.meas_omega_B[-1]  # true rates are zero: the gyro reads its bias
    q = r.meas_quat_wxyz[-1]
    rotvec = 2.0 * q[1:] * np.sign(q[0])  # small angles
    # 4 s = 8 time constants of the slowest axis: transient < 0.1 %; small-angle error < 1e-3.
    np.testing.assert_allclose(rotvec, bias / np.array([k_a, k_a + k_h, k_h]), rtol=0.01)
    assert np.all(np.abs(bias) > 1e-4)


def test_sensors_file_validation():
    m = load_sensors("optitrack-imu")
    assert (
        int(m.mocap_period_steps) == 8 and int(m.mocap_latency_steps) == 5 and m.attitude == "mocap"
    )
    with pytest.raises(SensorError, match="unknown key"):
        sensors_from_dict({"gyro_nose": 1.0}, 1e-3)
    with pytest.raises(
        SensorError, match="gyro_noise.: Input should be greater than or equal to 0"
    ):
        sensors_from_dict({"gyro_noise": -1.0}, 1e-3)
    with pytest.raises(SensorError, match="multiple"):
        sensors_from_dict({"mocap_rate_hz": 300.0}, 1e-3)
    with pytest.raises(SensorError, match="attitude"):
        sensors_from_dict({"attitude": "kalman"}, 1e-3)
    assert dataclasses.replace(m, attitude="complementary").attitude == "complementary"


@pytest.mark.slow
def test_scale_factors_and_biases_drawn_once_and_applied():
    """Gyro/accelerometer scale factors and biases are drawn once per run with their stds.

    4000 seeded draws of the initial sensor state: each drawn std within 5 % of the
    model's (sampling scatter about 1.1 %); and one tick with the noise off reads the gyro
    as ``(1 + s_g) omega + b_g`` exactly.
    """
    import jax
    import jax.numpy as jnp

    from quadctl.core.signals import Measurement
    from quadctl.sensors.imu import sensors_init, sensors_measure

    model = SensorModel(
        gyro_bias=np.float64(0.01),
        gyro_scale=np.float64(0.02),
        accel_bias=np.float64(0.05),
        accel_scale=np.float64(0.03),
    )
    with jax.enable_x64(True):
        m0 = Measurement(
            pos_E=jnp.zeros(3),
            vel_E=jnp.zeros(3),
            quat_wxyz=jnp.array([1.0, 0, 0, 0]),
            omega_B=jnp.array([0.3, -0.2, 0.1]),
        )
        keys = jax.random.split(jax.random.PRNGKey(0), 4000)
        s = jax.jit(jax.vmap(lambda k: sensors_init(model, m0, k)))(keys)
        for name, std in (
            ("gyro_bias", 0.01),
            ("gyro_scale", 0.02),
            ("accel_bias", 0.05),
            ("accel_scale", 0.03),
        ):
            np.testing.assert_allclose(np.std(np.asarray(getattr(s, name)), axis=0), std, rtol=0.05)
        one = jax.tree_util.tree_map(lambda a: a[7], s)
        force = jnp.array([0.0, 0.0, -9.81])
        meas, _ = sensors_measure(model, one, m0, m0, force, jnp.asarray(True), 1e-3, keys[0])
        expected = (1.0 + np.asarray(one.gyro_scale)) * np.asarray(m0.omega_B) + np.asarray(
            one.gyro_bias
        )
        np.testing.assert_allclose(np.asarray(meas.omega_B), expected, rtol=0, atol=1e-15)


def test_sensors_files_are_read_as_every_user_file(tmp_path):
    from quadctl.core.schema import MAX_FILE_BYTES

    text = 'gyro_noise = 0.002\nattitude = "complementary"\n'
    marked = tmp_path / "bom.toml"
    marked.write_bytes(b"\xef\xbb\xbf" + text.encode())
    m = load_sensors(marked)
    assert float(m.gyro_noise) == 0.002 and m.attitude == "complementary"
    for name, data, match in (
        ("latin1.toml", (text + "# caf\xe9\n").encode("latin-1"), "not UTF-8"),
        ("huge.toml", b"#" * (MAX_FILE_BYTES + 1), "more than the 1000000 allowed"),
        ("bad.toml", b"gyro_noise = \n", "not valid TOML"),
    ):
        (tmp_path / name).write_bytes(data)
        with pytest.raises(SensorError, match=match):
            load_sensors(tmp_path / name)
    with pytest.raises(SensorError, match="is a folder"):
        load_sensors(tmp_path)
    with pytest.raises(SensorError, match="neither a preset"):
        load_sensors(tmp_path / "nope.toml")
