"""Open-loop replay of a logged flight with quadctl's plant, and its prediction error.

Multiple shooting: from the measured state at a start sample (position, velocity,
attitude from motion capture; body rates from the gyro; rotor speeds from the motor lag
driven by the logged commands, :func:`quadctl.sysid.flight.rotor_speed_estimate`), the
plant (:func:`quadctl.dynamics.rigid_body.plant_derivative`, RK4, still air, the ground
at the take-off point) flies the logged rotor commands (through the vehicle's PWM map,
:mod:`quadctl.sysid.pwm`) for one window of ``horizon`` seconds; windows start every
``stride`` seconds, and only windows airborne throughout count. At each reported horizon
h the errors are ``|p - p_meas|`` [m], ``|v - v_meas|`` [m/s], the attitude angle
``2 acos |<q, q_meas>|`` [deg] and ``|omega - gyro|`` [deg/s], summarised by median and 90th
percentile over the windows.

One-step acceleration: at every airborne sample, the plant's ``dv/dt`` at the measured
state and command against the measured acceleration (central differences of the Vicon
velocity; the accelerometer's ``R f + g`` is reported beside it); the RMSE is over the
samples and the three NED axes.

Baseline "constant velocity": position ``p + v h``, velocity, attitude and rates held.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.flatten_util import ravel_pytree

from quadctl.dynamics.rigid_body import ground_projection, no_disturbance, plant_derivative
from quadctl.dynamics.state import PlantState
from quadctl.sim.integrators import rk4_step
from quadctl.sysid.flight import (
    Flight,
    SysidError,
    accelerometer_accel_E,
    delayed,
    rotor_speed_estimate,
)
from quadctl.sysid.pwm import PwmMap
from quadctl.vehicle.derived import prepare_vehicle
from quadctl.vehicle.params import VehicleParams

HORIZONS_S = (0.1, 0.25, 0.5, 1.0)
SUBSTEPS = 2
"""RK4 steps per log sample (5 ms at 100 Hz, well inside the motor lag's stability)."""


@dataclasses.dataclass(frozen=True)
class HorizonError:
    """Prediction error of one model at one horizon over the windows."""

    horizon_s: float
    position_median_m: float
    position_p90_m: float
    velocity_median_mps: float
    velocity_p90_mps: float
    attitude_median_deg: float
    attitude_p90_deg: float
    rate_median_dps: float
    rate_p90_dps: float
    windows: int


@dataclasses.dataclass(frozen=True)
class ModelScore:
    """The figures of one model on one flight."""

    name: str
    one_step_accel_rmse_mps2: float | None
    one_step_accel_rmse_imu_mps2: float | None
    one_step_accel_rmse_axes_mps2: tuple[float, float, float] | None
    horizons: tuple[HorizonError, ...]

    def as_dict(self) -> dict[str, Any]:
        """Plain data for ``metrics.json``."""
        d = dataclasses.asdict(self)
        d["horizons"] = [dataclasses.asdict(h) for h in self.horizons]
        return d


def commands(flight: Flight, pmap: PwmMap, vehicle: VehicleParams) -> Array:
    """Plant throttle (N, 4) of the logged PWM (battery, delay of the map included)."""
    return _inputs(
        pmap, int(round(pmap.delay_s / flight.dt)), flight.dt, *_logged(flight), vehicle
    )[0]


def _logged(flight: Flight) -> tuple[Array, Array | None]:
    rec = flight.record
    bat = None if rec.battery_v is None else jnp.asarray(rec.battery_v)
    return jnp.asarray(rec.rotor_pwm), bat


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _inputs(
    pmap: PwmMap, delay: int, dt: float, pwm: Array, bat: Array | None, vehicle: VehicleParams
) -> tuple[Array, Array]:
    """Throttle (N, 4) and the rotor speeds it drives (N, 4), in one compiled function."""
    thr = delayed(pmap.throttle(pwm, bat, vehicle), delay)
    return thr, rotor_speed_estimate(thr, vehicle, dt)


def measured_states(
    flight: Flight, pmap: PwmMap, vehicle: VehicleParams
) -> tuple[PlantState, Array]:
    """Return the measured state at every sample (leaves (N, ...)) and the throttle (N, 4)."""
    thr, omega = _inputs(
        pmap, int(round(pmap.delay_s / flight.dt)), flight.dt, *_logged(flight), vehicle
    )
    x = PlantState(
        pos_E=jnp.asarray(flight.pos_E),
        vel_E=jnp.asarray(flight.vel_E),
        quat_wxyz=jnp.asarray(flight.quat_wxyz),
        omega_B=jnp.asarray(flight.rate_B),
        rotor_speed=omega,
    )
    return x, thr


def _derivative(x: PlantState, u: Array, vehicle: VehicleParams) -> PlantState:
    return plant_derivative(jnp.zeros(()), x, u, vehicle, no_disturbance(), jnp.zeros(3))


@jax.jit
def _accelerations(x: PlantState, throttle: Array, vehicle: VehicleParams) -> Array:
    return jax.vmap(lambda xi, ui: _derivative(xi, ui, vehicle).vel_E)(x, throttle)


def one_step_accel(flight: Flight, pmap: PwmMap, vehicle: VehicleParams) -> Array:
    """Plant acceleration dv/dt [m/s^2] (N, 3) at the measured states and commands."""
    x, thr = measured_states(flight, pmap, vehicle)
    return _accelerations(x, thr, vehicle)


def _rollout(x0: PlantState, u: Array, vehicle: VehicleParams, dt: float) -> PlantState:
    """States at the window's samples (S+1, ...) from x0 under commands u (S, 4)."""
    h = dt / SUBSTEPS
    flat0, unravel = ravel_pytree(x0)

    def f(t: Array, xf: Array, uu: Array) -> Array:
        return ravel_pytree(_derivative(unravel(xf), uu, vehicle))[0]

    def sample(x: PlantState, uu: Array) -> tuple[PlantState, PlantState]:
        def sub(_: Any, xi: PlantState) -> PlantState:
            xi = unravel(rk4_step(f, jnp.zeros(()), ravel_pytree(xi)[0], h, uu))
            return ground_projection(xi)[0]

        x = jax.lax.fori_loop(0, SUBSTEPS, sub, x)
        return x, x

    _, xs = jax.lax.scan(sample, x0, u)
    return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), x0, xs)


@jax.jit
def _windows(x0: PlantState, u: Array, vehicle: VehicleParams, dt: Array) -> PlantState:
    return jax.vmap(lambda xi, ui: _rollout(xi, ui, vehicle, dt))(x0, u)


@functools.partial(jax.jit, static_argnums=(5,))
def _windows_from(
    x: PlantState, throttle: Array, starts: Array, idx: Array, vehicle: VehicleParams, dt: float
) -> PlantState:
    x0 = jax.tree_util.tree_map(lambda a: a[starts], x)
    return jax.vmap(lambda xi, ui: _rollout(xi, ui, vehicle, dt))(x0, throttle[idx])


def window_starts(flight: Flight, horizon_s: float, stride_s: float) -> np.ndarray:
    """Start samples of the windows airborne throughout (every ``stride_s`` seconds)."""
    steps = int(round(horizon_s / flight.dt))
    every = max(1, int(round(stride_s / flight.dt)))
    ok = flight.airborne
    cum = np.concatenate([[0], np.cumsum(~ok)])
    starts = np.arange(0, flight.t.size - steps, every)
    starts = starts[(cum[starts + steps + 1] - cum[starts]) == 0]
    if starts.size == 0:
        raise SysidError(
            f"{flight.record.source}: no window of {horizon_s:g} s lies in the air throughout"
        )
    return starts


def predict_windows(
    flight: Flight, pmap: PwmMap, vehicle: VehicleParams, starts: np.ndarray, horizon_s: float
) -> PlantState:
    """Predicted states (W, S+1, ...) of the windows starting at ``starts``."""
    vehicle = prepare_vehicle(dataclasses.replace(vehicle, name="replay"))
    steps = int(round(horizon_s / flight.dt))
    x, throttle = measured_states(flight, pmap, vehicle)
    idx = starts[:, None] + np.arange(steps)[None, :]
    return _windows_from(x, throttle, jnp.asarray(starts), jnp.asarray(idx), vehicle, flight.dt)


def _angle_deg(q: np.ndarray, q_meas: np.ndarray) -> np.ndarray:
    dot = np.abs(np.sum(q * q_meas, axis=-1)) / (
        np.linalg.norm(q, axis=-1) * np.linalg.norm(q_meas, axis=-1)
    )
    return np.degrees(2 * np.arccos(np.clip(dot, 0.0, 1.0)))


def _summary(
    h: float, starts: np.ndarray, flight: Flight, pred: dict[str, np.ndarray]
) -> HorizonError:
    k = starts + int(round(h / flight.dt))
    e_p = np.linalg.norm(pred["pos"] - flight.pos_E[k], axis=-1)
    e_v = np.linalg.norm(pred["vel"] - flight.vel_E[k], axis=-1)
    e_q = _angle_deg(pred["quat"], flight.quat_wxyz[k])
    e_w = np.degrees(np.linalg.norm(pred["rate"] - flight.rate_B[k], axis=-1))

    def med(e: np.ndarray) -> float:
        return float(np.median(e))

    def p90(e: np.ndarray) -> float:
        return float(np.percentile(e, 90))

    return HorizonError(
        horizon_s=h,
        position_median_m=med(e_p),
        position_p90_m=p90(e_p),
        velocity_median_mps=med(e_v),
        velocity_p90_mps=p90(e_v),
        attitude_median_deg=med(e_q),
        attitude_p90_deg=p90(e_q),
        rate_median_dps=med(e_w),
        rate_p90_dps=p90(e_w),
        windows=int(starts.size),
    )


def score_model(
    name: str,
    flight: Flight,
    pmap: PwmMap,
    vehicle: VehicleParams,
    horizon_s: float,
    stride_s: float,
) -> tuple[ModelScore, PlantState, np.ndarray]:
    """Prediction errors of the plant with ``vehicle`` and ``pmap``; also the windows."""
    horizons = tuple(h for h in HORIZONS_S if h <= horizon_s + 1e-9)
    starts = window_starts(flight, horizon_s, stride_s)
    xs = predict_windows(flight, pmap, vehicle, starts, horizon_s)
    out = []
    for h in horizons:
        n = int(round(h / flight.dt))
        pred = {
            "pos": np.asarray(xs.pos_E[:, n]),
            "vel": np.asarray(xs.vel_E[:, n]),
            "quat": np.asarray(xs.quat_wxyz[:, n]),
            "rate": np.asarray(xs.omega_B[:, n]),
        }
        out.append(_summary(h, starts, flight, pred))
    prepared = prepare_vehicle(dataclasses.replace(vehicle, name="replay"))
    acc = np.asarray(one_step_accel(flight, pmap, prepared))
    m = flight.airborne
    err = acc[m] - flight.accel_E[m]
    err_imu = acc[m] - accelerometer_accel_E(flight)[m]
    score = ModelScore(
        name=name,
        one_step_accel_rmse_mps2=float(np.sqrt(np.mean(err**2))),
        one_step_accel_rmse_imu_mps2=float(np.sqrt(np.mean(err_imu**2))),
        one_step_accel_rmse_axes_mps2=tuple(float(x) for x in np.sqrt(np.mean(err**2, axis=0))),
        horizons=tuple(out),
    )
    return score, xs, starts


def constant_velocity(flight: Flight, horizon_s: float, stride_s: float) -> ModelScore:
    """Score the constant-velocity baseline (position extrapolated, the rest held)."""
    starts = window_starts(flight, horizon_s, stride_s)
    out = []
    for h in (h for h in HORIZONS_S if h <= horizon_s + 1e-9):
        pred = {
            "pos": flight.pos_E[starts] + flight.vel_E[starts] * h,
            "vel": flight.vel_E[starts],
            "quat": flight.quat_wxyz[starts],
            "rate": flight.rate_B[starts],
        }
        out.append(_summary(h, starts, flight, pred))
    m = flight.airborne
    err = flight.accel_E[m]  # predicts zero acceleration
    return ModelScore(
        name="constant velocity",
        one_step_accel_rmse_mps2=float(np.sqrt(np.mean(err**2))),
        one_step_accel_rmse_imu_mps2=None,
        one_step_accel_rmse_axes_mps2=tuple(float(x) for x in np.sqrt(np.mean(err**2, axis=0))),
        horizons=tuple(out),
    )


def table(scores: list[ModelScore]) -> str:
    """Return the scores as a plain-text table (one row per model and horizon)."""
    head = (
        f"{'model':<28} {'h [s]':>5} {'pos med/p90 [m]':>17} {'vel med/p90 [m/s]':>18} "
        f"{'att med/p90 [deg]':>18} {'rate med/p90 [deg/s]':>21}"
    )
    lines = [head, "-" * len(head)]
    for s in scores:
        for h in s.horizons:
            lines.append(
                f"{s.name[:28]:<28} {h.horizon_s:>5.2f} "
                f"{h.position_median_m:>8.3f}/{h.position_p90_m:<8.3f} "
                f"{h.velocity_median_mps:>8.3f}/{h.velocity_p90_mps:<9.3f} "
                f"{h.attitude_median_deg:>8.2f}/{h.attitude_p90_deg:<9.2f} "
                f"{h.rate_median_dps:>9.1f}/{h.rate_p90_dps:<11.1f}"
            )
    lines.append("")
    lines.append("one-step acceleration RMSE [m/s^2] (vs Vicon; vs accelerometer):")
    for s in scores:
        imu = (
            "-"
            if s.one_step_accel_rmse_imu_mps2 is None
            else f"{s.one_step_accel_rmse_imu_mps2:.3f}"
        )
        lines.append(f"  {s.name:<28} {s.one_step_accel_rmse_mps2:.3f}; {imu}")
    return "\n".join(lines)
