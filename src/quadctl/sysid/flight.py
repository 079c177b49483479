"""A logged flight prepared for the plant: ground-referenced NED, airborne samples, inputs."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.core.conventions import GRAVITY
from quadctl.core.errors import QuadctlError
from quadctl.core.lie import quat_wxyz_rotate
from quadctl.flightlogs.align import align_mocap
from quadctl.flightlogs.defects import gyro_saturated_mask, motor_saturated_mask, motors_off_mask
from quadctl.flightlogs.record import FlightRecord

MIN_HEIGHT_M = 0.15
"""Samples lower than this above the take-off point count as on the ground (ground effect
within about two rotor diameters is cut out with them) [m]."""


class SysidError(QuadctlError):
    """A log cannot be replayed or identified (no pose, too short, nothing airborne)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Flight:
    """Arrays of one flight, N samples, on the log's (uniform) grid."""

    record: FlightRecord
    """The record, with its attitude aligned to the IMU when that was possible."""
    t: np.ndarray
    """Time [s], (N,)."""
    dt: float
    """Sample interval [s]."""
    pos_E: np.ndarray
    """Position [m], NED, z = 0 at the take-off point (the plant's ground), (N, 3)."""
    vel_E: np.ndarray
    """Velocity [m/s], NED, (N, 3)."""
    quat_wxyz: np.ndarray
    """Attitude, body FRD to NED, (N, 4)."""
    rate_B: np.ndarray
    """Gyro [rad/s], FRD, (N, 3)."""
    accel_E: np.ndarray
    """Measured acceleration [m/s^2], NED, (N, 3): central differences of the velocity."""
    airborne: np.ndarray
    """(N,) True where every motor runs and the vehicle is MIN_HEIGHT_M above take-off
    (and not beside a missing row)."""
    usable: np.ndarray
    """(N,) airborne and neither gyro nor motor saturated."""
    alignment_deg: float | None
    """Motion-capture to IMU correction applied [deg] (None: none)."""
    ground_z: float
    """NED z of the take-off point in the log's frame [m]."""


def prepare_flight(record: FlightRecord, align: bool = True) -> Flight:
    """Return the flight as the plant sees it.

    Raises
    ------
    SysidError
        If the log has no pose (position, velocity, attitude), no gyro, a non-uniform grid,
        or fewer than 100 airborne samples.
    """
    if not record.has_pose or record.rate_B is None:
        raise SysidError(
            f"{record.source}: the log has no motion-capture pose ({record.format}); replay "
            "needs position, velocity and attitude"
        )
    dt = record.dt
    steps = np.diff(record.time_s)
    gaps = np.flatnonzero(np.abs(steps - dt) > 0.2 * dt)
    if gaps.size > 0.01 * record.n:
        raise SysidError(
            f"{record.source}: {gaps.size} intervals off the {1000 * dt:.3g} ms grid; "
            "the samples are not on a uniform grid"
        )
    aligned, angle = align_mocap(record) if align else (record, None)
    off = motors_off_mask(record)
    # the take-off point if the log shows the vehicle at rest, else the log's own z = 0
    ground_z = float(np.median(record.pos_E[off, 2])) if off.any() else 0.0
    pos = record.pos_E - np.array([0.0, 0.0, ground_z])
    airborne = ~np.any(record.rotor_pwm <= 0.0, axis=1) & (pos[:, 2] < -MIN_HEIGHT_M)
    if airborne.sum() < 100:
        raise SysidError(
            f"{record.source}: {int(airborne.sum())} airborne samples, at least 100 needed"
        )
    acc = np.zeros_like(record.vel_E)
    acc[1:-1] = (record.vel_E[2:] - record.vel_E[:-2]) / (2 * dt)
    airborne[[0, -1]] = False
    airborne[gaps] = airborne[gaps + 1] = False  # a missing row: no difference, no window across
    usable = airborne & ~gyro_saturated_mask(record) & ~motor_saturated_mask(record)
    return Flight(
        record=aligned,
        t=record.time_s,
        dt=dt,
        pos_E=pos,
        vel_E=record.vel_E,
        quat_wxyz=aligned.quat_wxyz,
        rate_B=record.rate_B,
        accel_E=acc,
        airborne=airborne,
        usable=usable,
        alignment_deg=angle,
        ground_z=ground_z,
    )


def accelerometer_accel_E(flight: Flight) -> np.ndarray:
    """Acceleration from the accelerometer [m/s^2], NED: ``R f_B + (0, 0, g)``, (N, 3)."""
    f = flight.record.specific_force_B
    rotated = _rotate_all(jnp.asarray(flight.quat_wxyz), jnp.asarray(f))
    return np.asarray(rotated) + np.array([0.0, 0.0, GRAVITY])


_rotate_all = jax.jit(jax.vmap(quat_wxyz_rotate))


def rotor_speed_estimate(throttle: Array, vehicle: object, dt: float) -> Array:
    """Rotor speeds [rad/s] (N, 4) of the motor lag (4.1) driven by the logged throttle.

    The exact discretisation of ``dOmega/dt = (k_m Th - Omega) / tau`` with the throttle
    held over each interval, started at steady state; differentiable in tau and k_m.
    """
    a = jnp.exp(-dt / vehicle.motor_time_constant)
    target = vehicle.motor_gain * throttle

    def step(omega: Array, u: Array) -> tuple[Array, Array]:
        return a * omega + (1.0 - a) * u, omega

    _, omegas = jax.lax.scan(step, target[0], target)
    return omegas


def delayed(x: np.ndarray | Array, samples: int) -> Array:
    """``x`` shifted ``samples`` later along axis 0 (the first value repeated before)."""
    x = jnp.asarray(x)
    if samples <= 0:
        return x
    return jnp.concatenate([jnp.repeat(x[:1], samples, axis=0), x[:-samples]], axis=0)


def block_average(record: FlightRecord, dt_target: float = 0.01) -> FlightRecord:
    """Return the record averaged over blocks of ``dt_target`` (a fast log to about 100 Hz).

    Block means of gyro, accelerometer and commands (an anti-alias filter and a
    decimation in one), times at the blocks' centres; unchanged if already that slow.
    """
    factor = int(round(dt_target / record.dt)) if record.dt > 0 else 1
    if factor <= 1:
        return record
    n = (record.n // factor) * factor

    def mean(a: np.ndarray | None) -> np.ndarray | None:
        if a is None:
            return None
        return a[:n].reshape(n // factor, factor, *a.shape[1:]).mean(axis=1)

    fields = {
        f.name: mean(getattr(record, f.name))
        for f in dataclasses.fields(record)
        if isinstance(getattr(record, f.name), np.ndarray)
    }
    return dataclasses.replace(record, **fields)
