"""IMU and motion capture: what a flight controller really measures (all seeded, optional).

- **Gyro** ``omega_m = (1 + s_g) omega + b_g + n_g``: white noise ``n_g`` of density
  ``gyro_noise`` [rad/s/sqrt(Hz)] (per-sample std ``gyro_noise / sqrt(T_c)`` at the
  controller period ``T_c``), a bias ``b_g`` drawn at t = 0 (std ``gyro_bias``) that then
  random-walks (``gyro_bias_walk`` [rad/s^2/sqrt(Hz)]), and a scale-factor error ``s_g``
  per axis drawn once (std ``gyro_scale``).
- **Accelerometer**, the same three terms on the specific force
  ``f_B = (thrust + aerodynamic + external forces) / m`` in body axes (read from the current
  state: no latency).
- **Motion capture** (an OptiTrack-like system): position, velocity and attitude sampled
  every ``mocap_period_steps`` physics steps, held in between, with their own latency
  ``mocap_latency_steps`` (the gyro has the run's sensor delay) and white noise.
- **Attitude estimate** the controller gets, ``attitude`` (static):
  ``"mocap"``: the motion-capture attitude (truth, late, held, plus noise);
  ``"complementary"``: Mahony's explicit complementary filter (Mahony, Hamel & Pflimlin
  2008, eq. (13), passive form without bias estimation) integrating the measured rates and
  pulled towards the accelerometer's gravity direction (gain ``comp_gain_acc`` [1/s]) and
  the motion capture's heading (``comp_gain_heading``).

The body rates the controller gets are always the gyro's; position and velocity always the
motion capture's. Without a ``SensorModel`` the controller sees the delayed true state
(plus the simple white noise and constant bias of ``quadctl.sensors.sensors`` if given).

References
----------
Mahony, R., Hamel, T., Pflimlin, J.-M. (2008). Nonlinear complementary filters on the
special orthogonal group. IEEE TAC 53(5), 1203-1218.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from pydantic import create_model

from quadctl.core.errors import QuadctlError
from quadctl.core.lie import quat_wxyz_to_R
from quadctl.core.pytree import pytree_dataclass, static_field
from quadctl.core.schema import (
    FileModel,
    ShortText,
    display_path,
    finite,
    parse_toml,
    path_exists,
    read_package_text,
    read_toml,
    validate,
)
from quadctl.core.signals import Measurement


class SensorError(QuadctlError):
    """An invalid sensors file or parameter."""


@pytree_dataclass
class SensorModel:
    """IMU and motion-capture parameters (see the module docstring); zero means ideal."""

    gyro_noise: Array = np.float64(0.0)
    """Gyro white-noise density [rad/s/sqrt(Hz)]."""
    gyro_bias: Array = np.float64(0.0)
    """Std of the gyro bias at t = 0 [rad/s]."""
    gyro_bias_walk: Array = np.float64(0.0)
    """Gyro bias random walk [rad/s^2/sqrt(Hz)]."""
    gyro_scale: Array = np.float64(0.0)
    """Std of the gyro scale-factor error [-]."""
    accel_noise: Array = np.float64(0.0)
    """Accelerometer white-noise density [m/s^2/sqrt(Hz)]."""
    accel_bias: Array = np.float64(0.0)
    """Std of the accelerometer bias at t = 0 [m/s^2]."""
    accel_bias_walk: Array = np.float64(0.0)
    """Accelerometer bias random walk [m/s^3/sqrt(Hz)]."""
    accel_scale: Array = np.float64(0.0)
    """Std of the accelerometer scale-factor error [-]."""
    mocap_pos_noise: Array = np.float64(0.0)
    """Motion-capture position noise std [m]."""
    mocap_vel_noise: Array = np.float64(0.0)
    """Motion-capture velocity noise std [m/s]."""
    mocap_att_noise: Array = np.float64(0.0)
    """Motion-capture attitude noise std per axis [rad]."""
    mocap_period_steps: Array = np.int32(1)
    """Motion-capture sample period [physics steps] (int >= 1)."""
    mocap_latency_steps: Array = np.int32(0)
    """Motion-capture latency [physics steps] (int, at most the run's delay line)."""
    comp_gain_acc: Array = np.float64(2.0)
    """Complementary filter gain on the gravity direction [1/s]."""
    comp_gain_heading: Array = np.float64(0.5)
    """Complementary filter gain on the motion-capture heading [1/s]."""
    attitude: str = static_field("mocap")
    """Attitude estimate given to the controller: "mocap" or "complementary" (static)."""


_FLOAT_KEYS = tuple(
    f
    for f in SensorModel.__dataclass_fields__
    if f not in ("attitude", "mocap_period_steps", "mocap_latency_steps")
)

MAX_MOCAP_LATENCY_S = 1.0
"""Longest motion-capture latency a sensors file may give [s]."""

SensorsFile = create_model(
    "SensorsFile",
    __base__=FileModel,
    __doc__="A sensors file: the :class:`SensorModel` fields, times in seconds (schema).",
    description=(ShortText, ""),
    attitude=(Literal["mocap", "complementary"], "mocap"),
    mocap_rate_hz=(finite(gt=0.0) | None, None),
    mocap_latency_s=(finite(0.0, MAX_MOCAP_LATENCY_S), 0.0),
    **{k: (finite(0.0), float(SensorModel.__dataclass_fields__[k].default)) for k in _FLOAT_KEYS},
)
"""The schema of a sensors file (finite numbers >= 0, unknown keys refused)."""


def sensors_from_dict(d: dict[str, Any], dt: float, source: str = "sensors") -> SensorModel:
    """Validate a sensors table (:data:`SensorsFile`; times in seconds) into a ``SensorModel``.

    ``mocap_rate_hz`` and ``mocap_latency_s`` are converted to physics steps of ``dt`` [s].

    Raises
    ------
    SensorError
        On unknown keys, non-numeric, negative or non-finite values, an unknown attitude
        mode, or a motion-capture period that is not a whole number of physics steps.
    """
    m = validate(SensorsFile, d, source, SensorError)
    period = 1
    if m.mocap_rate_hz is not None:
        r = 1.0 / (m.mocap_rate_hz * dt)
        period = round(r)
        if period < 1 or abs(r - period) > 1e-6 * r:
            raise SensorError(
                f"{source}: key 'mocap_rate_hz': the motion-capture period "
                f"{1.0 / m.mocap_rate_hz:g} s is not a multiple of the physics step {dt:g} s"
            )
    return SensorModel(
        **{k: np.float64(v) for k, v in m.model_dump(include=set(_FLOAT_KEYS)).items()},
        mocap_period_steps=np.int32(period),
        mocap_latency_steps=np.int32(round(m.mocap_latency_s / dt)),
        attitude=m.attitude,
    )


def list_sensor_presets() -> list[str]:
    """Names of the shipped sensor presets."""
    files = resources.files("quadctl.sensors").joinpath("presets").iterdir()
    return sorted(p.name[:-5] for p in files if p.name.endswith(".toml"))


def load_sensors(name_or_path: str | Path, dt: float = 1e-3) -> SensorModel:
    """Load a sensors preset by name (e.g. ``optitrack-imu``) or a TOML file by path.

    A file is read as every user file is (:func:`quadctl.core.schema.read_toml`).

    Raises
    ------
    SensorError
        Unknown preset, missing or malformed file, invalid values.
    """
    s = str(name_or_path)
    if s in list_sensor_presets():
        text = read_package_text("quadctl.sensors", "presets", f"{s}.toml")
        source = f"sensors preset '{s}'"
        d = parse_toml(text, source, SensorError)
    elif not path_exists(s):
        raise SensorError(
            f"sensors {display_path(s)} is neither a preset "
            f"({', '.join(list_sensor_presets())}) nor a file"
        )
    else:
        d, source = read_toml(s, SensorError, "sensors")
    return sensors_from_dict(d, dt, source)


# ----- in the loop ----------------------------------------------------------------------------
def _qmul(a: Array, b: Array) -> Array:
    w1, v1 = a[0], a[1:]
    w2, v2 = b[0], b[1:]
    return jnp.concatenate([jnp.array([w1 * w2 - v1 @ v2]), w1 * v2 + w2 * v1 + jnp.cross(v1, v2)])


def _rotvec_quat(v: Array) -> Array:
    """Exact quaternion of the rotation vector ``v`` [rad] (safe at 0)."""
    a2 = v @ v
    a = jnp.sqrt(jnp.where(a2 > 1e-24, a2, 1e-24))
    s = jnp.where(a2 > 1e-24, jnp.sin(0.5 * a) / a, 0.5)
    return jnp.concatenate([jnp.cos(0.5 * a)[None], s * v])


@pytree_dataclass
class ImuState:
    """State of the IMU and motion-capture model between controller ticks."""

    gyro_bias: Array
    """Gyro bias (random walk) [rad/s], (3,)."""
    accel_bias: Array
    """Accelerometer bias (random walk) [m/s^2], (3,)."""
    gyro_scale: Array
    """Gyro scale-factor error per axis, drawn once [-], (3,)."""
    accel_scale: Array
    """Accelerometer scale-factor error per axis, drawn once [-], (3,)."""
    mocap_pos: Array
    """Held motion-capture position, NED [m], (3,)."""
    mocap_vel: Array
    """Held motion-capture velocity, NED [m/s], (3,)."""
    mocap_quat: Array
    """Held motion-capture attitude, quaternion wxyz, (4,)."""
    q_est: Array
    """Complementary filter's attitude estimate, quaternion wxyz, (4,)."""


def sensors_init(model: SensorModel, m0: Measurement, key: Array) -> ImuState:
    """State of the sensor model at t = 0: biases, scale factors, held sample, estimate."""
    k = jax.random.split(key, 4)
    return ImuState(
        gyro_bias=model.gyro_bias * jax.random.normal(k[0], (3,)),
        accel_bias=model.accel_bias * jax.random.normal(k[1], (3,)),
        gyro_scale=model.gyro_scale * jax.random.normal(k[2], (3,)),
        accel_scale=model.accel_scale * jax.random.normal(k[3], (3,)),
        mocap_pos=m0.pos_E,
        mocap_vel=m0.vel_E,
        mocap_quat=m0.quat_wxyz,
        q_est=m0.quat_wxyz,
    )


def sensors_measure(
    model: SensorModel,
    s: ImuState,
    imu: Measurement,
    mocap: Measurement,
    specific_force_B: Array,
    fresh: Array,
    period: float,
    key: Array,
) -> tuple[Measurement, ImuState]:
    """One controller tick of the sensors: the measurement and the new sensor state.

    Parameters
    ----------
    imu
        The state at the IMU's delay (its ``omega_B`` feeds the gyro).
    mocap
        The state at the motion capture's latency.
    specific_force_B
        True specific force in body axes [m/s^2], (3,).
    fresh
        Whether the motion capture delivers a new sample at this tick (bool).
    period
        Controller period T_c [s].
    key
        This tick's PRNG key.
    """
    k = jax.random.split(key, 7)
    root = jnp.sqrt(period)
    gyro_bias = s.gyro_bias + model.gyro_bias_walk * root * jax.random.normal(k[0], (3,))
    accel_bias = s.accel_bias + model.accel_bias_walk * root * jax.random.normal(k[1], (3,))
    gyro = (
        (1.0 + s.gyro_scale) * imu.omega_B
        + gyro_bias
        + model.gyro_noise / root * jax.random.normal(k[2], (3,))
    )
    accel = (
        (1.0 + s.accel_scale) * specific_force_B
        + accel_bias
        + model.accel_noise / root * jax.random.normal(k[3], (3,))
    )
    pos = mocap.pos_E + model.mocap_pos_noise * jax.random.normal(k[4], (3,))
    vel = mocap.vel_E + model.mocap_vel_noise * jax.random.normal(k[5], (3,))
    quat = _qmul(
        mocap.quat_wxyz, _rotvec_quat(model.mocap_att_noise * jax.random.normal(k[6], (3,)))
    )
    pos = jnp.where(fresh, pos, s.mocap_pos)
    vel = jnp.where(fresh, vel, s.mocap_vel)
    quat = jnp.where(fresh, quat, s.mocap_quat)

    # Mahony et al. (2008) eq. (13): omega_mes = sum_i k_i v_i x v_hat_i, v the measured
    # directions in B, v_hat the estimated ones: gravity (down) and North.
    q = s.q_est
    R_hat = quat_wxyz_to_R(q)
    down_m = -accel / jnp.maximum(jnp.linalg.norm(accel), 1e-9)
    R_mc = quat_wxyz_to_R(quat)
    north_m = R_mc.T @ jnp.array([1.0, 0.0, 0.0])
    omega_mes = model.comp_gain_acc * jnp.cross(down_m, R_hat.T @ jnp.array([0.0, 0.0, 1.0]))
    omega_mes = omega_mes + model.comp_gain_heading * jnp.cross(
        north_m, R_hat.T @ jnp.array([1.0, 0.0, 0.0])
    )
    q_new = _qmul(q, _rotvec_quat((gyro + omega_mes) * period))
    q_new = q_new / jnp.linalg.norm(q_new)

    att = quat if model.attitude == "mocap" else q_new
    meas = Measurement(pos_E=pos, vel_E=vel, quat_wxyz=att, omega_B=gyro)
    state = ImuState(
        gyro_bias=gyro_bias,
        accel_bias=accel_bias,
        gyro_scale=s.gyro_scale,
        accel_scale=s.accel_scale,
        mocap_pos=pos,
        mocap_vel=vel,
        mocap_quat=quat,
        q_est=q_new,
    )
    return meas, state
