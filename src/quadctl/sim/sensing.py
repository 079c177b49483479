"""The sensor channel: what the controller measures, one stage per kind of sensor.

Every kind reads the plant through the delay line of :mod:`quadctl.sensors.sensors` (the
state exactly ``SimConfig.sensor_delay`` old, or a run-time delay: :func:`delayed_state`)
and has a state of its own in the loop's carry:

- :class:`IdealSensors`: the delayed true state (the thesis scenarios); no state;
- :class:`NoisySensors`: white noise plus a constant bias per channel (``SensorNoise``,
  :func:`quadctl.sensors.sensors.measure`); its state is the noise key and the biases;
- :class:`ImuSensors`: gyro, accelerometer and motion capture with a complementary filter
  (``SensorModel``, :mod:`quadctl.sensors.imu`); its state is the model's and its key.

A run has exactly one (:func:`sensor_stage`): the IMU model when the perturbation has one,
else the noise when the run is noisy, else the ideal sensors.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
from jax import Array

from quadctl.actuators.faults import Faults, sensor_delay_steps
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import Measurement
from quadctl.dynamics.state import PlantState
from quadctl.sensors.imu import ImuState, SensorModel, sensors_init, sensors_measure
from quadctl.sensors.sensors import (
    SensorNoise,
    delay_init,
    delay_output,
    delay_read,
    measure,
)
from quadctl.sim.config import SimConfig


@dataclasses.dataclass(frozen=True)
class SensorReading:
    """What a sensor stage reads at a control tick (trace-time values, not state)."""

    line: Array
    """Delay line, (D, 13) (:func:`quadctl.sensors.sensors.delay_init`)."""
    x: PlantState
    """True plant state now."""
    step: Array
    """Physics step now, int32 ()."""
    delayed: Measurement | None
    """The state at the run-time delay (:func:`delayed_state`), or None: the config's."""
    specific_force_B: Callable[[], Array]
    """The true specific force now, body axes [m/s^2], (3,) (traced only when called)."""


@pytree_dataclass
class NoiseState:
    """State of the noisy sensors."""

    key: Array
    """PRNG key of the white noise, split at every control tick."""
    gyro_bias: Array
    """Constant gyro bias drawn at t = 0 [rad/s], (3,)."""
    att_bias: Array
    """Constant attitude bias drawn at t = 0 [rad], (3,)."""


@pytree_dataclass
class ImuSensorState:
    """State of the IMU and motion-capture sensors."""

    model: ImuState
    """Biases, scale factors, held motion-capture sample, attitude estimate."""
    key: Array
    """PRNG key of the sensor noise, folded with the physics step."""


@dataclasses.dataclass(frozen=True)
class IdealSensors:
    """The delayed true state."""

    cfg: SimConfig
    """The run's settings (delay, delay line, rates)."""

    def init(self, record: Any, x0: PlantState, key: Array) -> tuple[()]:
        """No state."""
        del record, x0, key
        return ()

    def measure(
        self, record: Any, state: tuple[()], r: SensorReading
    ) -> tuple[Measurement, tuple[()]]:
        """Return the state ``cfg.delay_steps`` (or the run-time delay) old."""
        del record
        d = self.cfg.delay_steps
        return measure(r.line, r.x, d, None, None, None, r.delayed, step=r.step), state


@dataclasses.dataclass(frozen=True)
class NoisySensors:
    """The delayed state plus white noise and a constant bias (``SensorNoise``)."""

    cfg: SimConfig
    """The run's settings (delay, delay line, rates)."""

    def init(self, noise: SensorNoise, x0: PlantState, key: Array) -> NoiseState:
        """Draw the biases from ``key``; the rest of it seeds the noise."""
        del x0
        key, kb1, kb2 = jax.random.split(key, 3)
        return NoiseState(
            key=key,
            gyro_bias=noise.gyro_bias_std * jax.random.normal(kb1, (3,)),
            att_bias=noise.att_bias_std * jax.random.normal(kb2, (3,)),
        )

    def measure(
        self, noise: SensorNoise, state: NoiseState, r: SensorReading
    ) -> tuple[Measurement, NoiseState]:
        """One sample of the noise (its own key each tick)."""
        key, sub = jax.random.split(state.key)
        bias = (state.gyro_bias, state.att_bias)
        d = self.cfg.delay_steps
        meas = measure(r.line, r.x, d, noise, sub, bias, r.delayed, step=r.step)
        return meas, dataclasses.replace(state, key=key)


@dataclasses.dataclass(frozen=True)
class ImuSensors:
    """Gyro, accelerometer and motion capture (``SensorModel``)."""

    cfg: SimConfig
    """The run's settings (delay, delay line, rates)."""

    def init(self, model: SensorModel, x0: PlantState, key: Array) -> ImuSensorState:
        """Return the model's state at t = 0 and its key, both from ``key``."""
        m0 = delay_output(delay_init(x0, 0), x0, 0, 0)
        return ImuSensorState(
            model=sensors_init(model, m0, jax.random.fold_in(key, 0x53454E53)),
            key=jax.random.fold_in(key, 0x53454E54),
        )

    def measure(
        self, model: SensorModel, state: ImuSensorState, r: SensorReading
    ) -> tuple[Measurement, ImuSensorState]:
        """One tick of the IMU, the motion capture and the attitude filter."""
        cfg = self.cfg
        imu = delay_output(r.line, r.x, cfg.delay_steps, r.step) if r.delayed is None else r.delayed
        mocap = delay_read(r.line, r.x, cfg.delay_buffer_steps, model.mocap_latency_steps, r.step)
        fresh = (r.step % model.mocap_period_steps) < cfg.substeps
        key = jax.random.fold_in(state.key, r.step)
        meas, s = sensors_measure(
            model, state.model, imu, mocap, r.specific_force_B(), fresh, cfg.control_period, key
        )
        return meas, dataclasses.replace(state, model=s)


SensorStage = IdealSensors | NoisySensors | ImuSensors
"""The sensor stages of the channel."""


def sensor_stage(model: SensorModel | None, with_noise: bool, cfg: SimConfig) -> SensorStage:
    """Return the run's sensor stage: the IMU model, else the noise, else the ideal sensors."""
    if model is not None:
        return ImuSensors(cfg)
    return NoisySensors(cfg) if with_noise else IdealSensors(cfg)


def delayed_state(
    line: Array,
    x: PlantState,
    step: Array,
    t: Array,
    cfg: SimConfig,
    delay_steps: Array | None,
    faults: Faults | None,
    dynamic: bool,
) -> Measurement | None:
    """Return the state at the run's delay when it is read at a run-time index, else None.

    The delay is ``delay_steps`` [physics steps] (None: the config's), replaced by the
    faults' spike inside its window; ``dynamic`` (static) says whether it is read at a
    run-time index at all (a drawn delay, a spike, an IMU, or a longer delay line).
    """
    d, d_buf = cfg.delay_steps, cfg.delay_buffer_steps
    if not (dynamic or d_buf != d):
        return None
    delay: Any = d if delay_steps is None else delay_steps
    if faults is not None:
        delay = sensor_delay_steps(t, delay, faults)
    return delay_read(line, x, d_buf, delay, step)
