"""Least-squares identification of a vehicle from logged flights, through quadctl's plant.

Equation error: at every usable sample (airborne, neither gyro nor motors saturated,
:class:`quadctl.sysid.flight.Flight`) the plant's derivative
(:func:`quadctl.dynamics.rigid_body.plant_derivative`, differentiable in JAX) at the
measured state and logged command gives the linear acceleration ``dv/dt`` [m/s^2, NED] and
the angular acceleration ``domega/dt`` [rad/s^2, FRD]; the residuals against the measured
ones (central differences of the Vicon velocity; a Savitzky-Golay derivative of the gyro,
:func:`angular_acceleration`) are weighted by the
inverse RMS of each group and minimised by Levenberg-Marquardt with the exact Jacobian
(``jax.jacfwd``). Logs without a pose (the SD-card logs) contribute the angular
acceleration and the accelerometer's body z specific force ``-T / m`` instead.

Parameters (mass and arm are the template's: thrust and inertia are identified relative
to the template's mass, and only ``T / m`` and ``I / (m b)`` matter to the motion):

- thrust map ``T_i = s_i (c1 w + c2 w^2)``, ``w = (PWM / 65535) (V / 4.2 V)^gamma``
  (:mod:`quadctl.sysid.pwm`), with the per-rotor scales ``s_i`` summing to 4;
- motor time constant tau [s] (the lag of ``Omega`` behind its command, (4.1));
- diagonal inertia [kg m^2] (Ixx, Iyy; Izz kept at the template's ratio to Ixx + Iyy,
  since the yaw channel shows only K_Q / Izz); yaw torque coefficient K_Q [N m s^2];
  linear drag per body axis [N s/m];
- the differential gain kappa of the commands (:mod:`quadctl.sysid.pwm`), held at 1 unless
  the inertia is held (only kappa / I is seen in the angular accelerations);
- a pure command delay, chosen on a grid of whole samples by the smallest loss.

Any of them can be held at a given value instead (``fixed``): on 100 Hz NanoBench logs the
logged PWM differences are mostly noise at the rotational time scales (docs/validation.md,
"Why the rotational fit fails"), which biases a free inertia upwards by errors in the
regressors, so the shipped fit holds inertia, ``K_Q`` and the motor lag at values measured
elsewhere.

Confidence intervals: 95 %, ``1.96 sqrt(diag((J^T J)^-1) s^2)`` at the optimum, with the
residuals' correlation over ``c`` samples counted by inflating by ``sqrt(c)`` (``c`` from
the residuals' autocorrelation, the samples to its first zero crossing).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from scipy.signal import savgol_filter

from quadctl.core.precision import float64
from quadctl.dynamics.rigid_body import no_disturbance, plant_derivative
from quadctl.dynamics.state import PlantState
from quadctl.flightlogs.defects import gyro_saturated_mask, motor_saturated_mask
from quadctl.flightlogs.record import FlightRecord
from quadctl.sysid.flight import (
    SysidError,
    block_average,
    delayed,
    prepare_flight,
    rotor_speed_estimate,
)
from quadctl.sysid.pwm import PwmMap, static_thrust
from quadctl.vehicle.derived import prepare_vehicle
from quadctl.vehicle.params import VehicleParams

NAMES = (
    "thrust_linear_N",
    "thrust_quadratic_N",
    "voltage_exponent",
    "rotor_scale_delta_1",
    "rotor_scale_delta_2",
    "rotor_scale_delta_3",
    "motor_time_constant",
    "inertia_xx",
    "inertia_yy",
    "torque_coefficient_KQ",
    "drag_linear_x",
    "drag_linear_y",
    "drag_linear_z",
    "command_differential_gain",
)
LOG_PARAMS = frozenset(NAMES[NAMES.index("motor_time_constant") :])
"""Parameters fitted in log space: all from the motor time constant on (positive scales)."""
DELAYS_SAMPLES = (0, 1, 2, 3, 4, 5)
"""Command delays tried [samples]: 0-50 ms at 100 Hz (the cross-correlation of the PWM
moments with the angular acceleration peaks at 30-50 ms on the NanoBench flights)."""
SAVGOL_WINDOW_S = 0.09
"""Window of the Savitzky-Golay derivative of the gyro [s] (9 samples at 100 Hz)."""
MIN_USABLE = 50
"""Fewest usable samples of a log worth fitting (13 parameters)."""
GROUND_SETTLE_S = 1.0
"""Without a pose, samples this soon after the motors start count as on the ground [s]."""


@dataclasses.dataclass(frozen=True, eq=False)
class FitData:
    """One log's arrays for the residuals (full length, and the indices that count)."""

    source: str
    pwm: np.ndarray
    battery_v: np.ndarray | None
    state: PlantState
    """Measured state, leaves (N, ...); rotor speeds are recomputed from the commands."""
    accel_E: np.ndarray | None
    """Measured linear acceleration [m/s^2], NED (N, 3); None without a pose."""
    specific_force_z: np.ndarray
    """Accelerometer body z [m/s^2] (N,)."""
    alpha_B: np.ndarray
    """Measured angular acceleration [rad/s^2], FRD (N, 3)."""
    idx: np.ndarray
    """Samples that count."""
    dt: float
    time_ranges: list[tuple[float, float]]
    cut: dict[str, int]
    """Samples cut out, by reason."""
    t: np.ndarray


def _ranges(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def angular_acceleration(rate_B: np.ndarray, dt: float) -> np.ndarray:
    """Angular acceleration [rad/s^2] (N, 3): Savitzky-Golay derivative of the gyro.

    A quadratic fitted over :data:`SAVGOL_WINDOW_S` (odd, at least 5 samples), differentiated
    at its centre; against a central difference it removes the isolated spikes a held,
    resampled gyro stream gives, without shifting the signal in time.
    """
    n = max(5, int(round(SAVGOL_WINDOW_S / dt)) | 1)
    if rate_B.shape[0] < n:
        alpha = np.zeros_like(rate_B)
        alpha[1:-1] = (rate_B[2:] - rate_B[:-2]) / (2 * dt)
        return alpha
    return savgol_filter(rate_B, n, 2, deriv=1, delta=dt, axis=0)


def fit_data(record: FlightRecord) -> FitData:
    """Prepare one log for the fit (NanoBench with a pose; an SD-card log without).

    A log faster than 100 Hz is block-averaged to 100 Hz first (the gyro's derivative at
    1 kHz is mostly noise); saturation is judged on the raw samples.
    """
    gyro_sat_raw = gyro_saturated_mask(record)
    motor_sat_raw = motor_saturated_mask(record)
    raw = record
    record = block_average(record)
    factor = raw.n // record.n
    dt = record.dt
    alpha = angular_acceleration(record.rate_B, dt)
    n = record.n
    gyro_sat = gyro_sat_raw[: n * factor].reshape(n, factor).any(axis=1)
    motor_sat = motor_sat_raw[: n * factor].reshape(n, factor).any(axis=1)
    # samples within the derivative's half-window of a saturated one
    reach = 2 * (max(5, int(round(SAVGOL_WINDOW_S / dt)) | 1) // 2) + 1
    near = np.convolve(gyro_sat | motor_sat, np.ones(reach), "same") > 0
    if record.has_pose:
        flight = prepare_flight(record)
        state = PlantState(
            pos_E=jnp.asarray(flight.pos_E),
            vel_E=jnp.asarray(flight.vel_E),
            quat_wxyz=jnp.asarray(flight.quat_wxyz),
            omega_B=jnp.asarray(flight.rate_B),
            rotor_speed=jnp.zeros((record.n, 4)),
        )
        airborne, accel = flight.airborne, flight.accel_E
    else:
        on = np.all(record.rotor_pwm > 0.0, axis=1)
        started = np.zeros_like(on)
        k = np.flatnonzero(on)
        if k.size:  # settling only after a start seen in the log (off, then on)
            settle = int(GROUND_SETTLE_S / dt) if k[0] > 0 else 0
            started[k[0] + settle :] = True
        airborne = on & started
        airborne[[0, -1]] = False
        state = PlantState(
            pos_E=jnp.zeros((record.n, 3)).at[:, 2].set(-1.0),
            vel_E=jnp.zeros((record.n, 3)),
            quat_wxyz=jnp.zeros((record.n, 4)).at[:, 0].set(1.0),
            omega_B=jnp.asarray(record.rate_B),
            rotor_speed=jnp.zeros((record.n, 4)),
        )
        accel = None
    use = airborne & ~near
    if use.sum() < MIN_USABLE:
        raise SysidError(
            f"{record.source}: {int(use.sum())} usable samples, at least {MIN_USABLE} needed"
        )
    return FitData(
        source=record.source,
        pwm=record.rotor_pwm,
        battery_v=record.battery_v,
        state=state,
        accel_E=accel,
        specific_force_z=record.specific_force_B[:, 2],
        alpha_B=alpha,
        idx=np.flatnonzero(use),
        dt=dt,
        time_ranges=_ranges(use, record.time_s),
        cut={
            "on the ground or motors off": int((~airborne).sum()),
            "gyro saturated (and neighbours)": int(
                (airborne & (np.convolve(gyro_sat, np.ones(reach), "same") > 0)).sum()
            ),
            "motor saturated (and neighbours)": int(
                (airborne & (np.convolve(motor_sat, np.ones(reach), "same") > 0)).sum()
            ),
        },
        t=record.time_s,
    )


def initial_guess(template: VehicleParams) -> np.ndarray:
    """Return the starting point: Foerster's map, the template's inertia, tau, K_Q; little drag."""
    g = np.array(
        [
            1.032633e-6 * 65535.0,
            2.130295e-11 * 65535.0**2,
            1.0,
            0.0,
            0.0,
            0.0,
            float(template.motor_time_constant),
            *np.asarray(template.inertia, float)[:2],
            float(template.K_Q),
            1e-3,
            1e-3,
            1e-3,
            1.0,
        ]
    )
    return to_free(g)


FLOOR = {"motor_time_constant": 0.002, "torque_coefficient_KQ": 1e-13}
"""Lower bounds of positive parameters: a motor lag under 2 ms is not seen at 100 Hz [s];
K_Q at 1e-13 N m s^2 (a vehicle file needs a positive one) [N m s^2]."""


def _floor() -> np.ndarray:
    return np.array([FLOOR.get(n, 0.0) for n in NAMES])


def to_free(p: np.ndarray) -> np.ndarray:
    """Map physical parameters to the solver's (logarithms of the positive ones above a floor)."""
    p = np.array(p, float)
    for i, n in enumerate(NAMES):
        if n in LOG_PARAMS:
            p[i] = math.log(max(p[i] - FLOOR.get(n, 0.0), 1e-12))
    return p


def to_physical(z: Array) -> Array:
    """Map the solver's parameters to the physical ones (floor + exp of the logarithms)."""
    mask = jnp.array([n in LOG_PARAMS for n in NAMES])
    return jnp.where(mask, jnp.asarray(_floor()) + jnp.exp(z), z)


def vehicle_of(p: Array, template: VehicleParams) -> VehicleParams:
    """Return the template with the identified inertia, tau, K_Q, drag (no other drag)."""
    izz = _izz_ratio(template) * (p[7] + p[8])
    return dataclasses.replace(
        template,
        inertia=jnp.stack([p[7], p[8], izz]),
        motor_time_constant=p[6],
        K_Q=p[9],
        drag_linear=p[10:13],
        drag_quadratic=jnp.zeros(3),
        rotor_drag=jnp.zeros(3),
        name="fit",
    )


def _izz_ratio(template: VehicleParams) -> float:
    """Izz / (Ixx + Iyy) of the template: yaw shows only K_Q / Izz, so Izz follows the others."""
    i = np.asarray(template.inertia, float)
    return float(i[2] / (i[0] + i[1]))


def rotor_scales(p: Array) -> Array:
    """s_1..s_4 from the three free ones (they sum to 4)."""
    d = p[3:6]
    return 1.0 + jnp.concatenate([d, -jnp.sum(d, keepdims=True)])


def pwm_map_of_params(p: np.ndarray, delay_s: float, source: str) -> PwmMap:
    """Return the identified map as a :class:`PwmMap`."""
    s = np.asarray(rotor_scales(jnp.asarray(p)))
    return PwmMap(
        c0=0.0,
        c1=float(p[0]),
        c2=float(p[1]),
        voltage_exponent=float(p[2]),
        delay_s=delay_s,
        differential_gain=float(p[13]),
        rotor_scale=tuple(float(x) for x in s),
        source=source,
    )


def predictions(z: Array, data: FitData, pwm: Array, template: VehicleParams) -> dict[str, Array]:
    """Model accelerations at the usable samples of one log."""
    p = to_physical(z)
    vehicle = prepare_vehicle(vehicle_of(p, template))
    bat = None if data.battery_v is None else jnp.asarray(data.battery_v)
    thrust = static_thrust(
        pwm,
        bat,
        jnp.stack([0.0 * p[0], p[0], p[1]]),
        p[2],
        rotor_scales(p),
        differential_gain=p[13],
    )
    throttle = (
        jnp.sqrt(jnp.maximum(thrust, 1e-12) / vehicle.K_T) / vehicle.motor_gain
    )  # finite gradient at 0
    omega = rotor_speed_estimate(throttle, vehicle, data.dt)
    idx = jnp.asarray(data.idx)
    x = jax.tree_util.tree_map(lambda a: a[idx], dataclasses.replace(data.state, rotor_speed=omega))

    def deriv(xi: PlantState, ui: Array) -> PlantState:
        return plant_derivative(jnp.zeros(()), xi, ui, vehicle, no_disturbance(), jnp.zeros(3))

    d = jax.vmap(deriv)(x, throttle[idx])
    thrust_now = jnp.sum(vehicle.K_T * x.rotor_speed**2, axis=1)
    return {"accel": d.vel_E, "alpha": d.omega_B, "fz": -thrust_now / vehicle.mass}


def residual_groups(
    z: Array, data: list[FitData], pwms: list[Array], template: VehicleParams
) -> dict[str, Array]:
    """Unweighted residuals by group (linear acceleration, angular, specific force z)."""
    lin, ang, fz = [], [], []
    for d, pwm in zip(data, pwms):
        pred = predictions(z, d, pwm, template)
        ang.append((pred["alpha"] - d.alpha_B[d.idx]).ravel())
        if d.accel_E is not None:
            lin.append((pred["accel"] - d.accel_E[d.idx]).ravel())
        else:
            fz.append(pred["fz"] - d.specific_force_z[d.idx])
    out = {"angular": jnp.concatenate(ang)}
    if lin:
        out["linear"] = jnp.concatenate(lin)
    if fz:
        out["specific_force_z"] = jnp.concatenate(fz)
    return out


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The identified parameters and what the fit says about them."""

    params: np.ndarray
    """Physical parameters, in :data:`NAMES` order."""
    ci95: np.ndarray
    """Half-width of the 95 % confidence interval of each [same units]."""
    delay_s: float
    rms: dict[str, float]
    """Residual RMS by group (linear [m/s^2], angular [rad/s^2], specific force z [m/s^2])."""
    loss_by_delay: dict[float, float]
    data: list[FitData]
    iterations: int
    fixed: tuple[str, ...] = ()
    """Parameters held during the fit (their ``ci95`` is 0)."""


def _levenberg_marquardt(
    f: Any, jac: Any, z0: np.ndarray, args: tuple, iterations: int, free: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Minimise ``|f(z, *args)|^2`` over the ``free`` parameters; (z, Jacobian, cost, its)."""
    z = jnp.asarray(z0)
    r = f(z, *args)
    cost = float(r @ r)
    lam = 1e-3
    it = 0
    for it in range(1, iterations + 1):
        J = jac(z, *args) * jnp.asarray(free, float)
        g = J.T @ r
        H = J.T @ J
        improved = False
        for _ in range(10):
            step = jnp.linalg.solve(H + lam * jnp.diag(jnp.diag(H) + 1e-12), -g)
            r_new = f(z + step, *args)
            c_new = float(r_new @ r_new)
            if np.isfinite(c_new) and c_new < cost:
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
        rel = (cost - c_new) / max(cost, 1e-300)
        z, r, cost = z + step, r_new, c_new
        lam = max(lam / 10.0, 1e-9)
        if rel < 1e-7:
            break
    return np.asarray(z), np.asarray(jac(z, *args)), cost, it


@float64
def identify(
    records: list[FlightRecord],
    template: VehicleParams,
    iterations: int = 20,
    fixed: tuple[str, ...] | dict[str, float | None] = (),
    staged: bool = False,
) -> FitResult:
    """Fit the parameters of :data:`NAMES` (and the delay) to the logs.

    ``fixed`` names parameters held during the fit: a name alone (or mapped to ``None``)
    keeps its starting value (the template's), a name mapped to a value keeps that value
    (physical units of :data:`NAMES`). ``staged`` fits the rotor scales to the angular
    accelerations alone and every other free parameter to the linear ones (and the
    specific force) alone: with the inertia held, the noisy PWM differences then cannot pull
    the thrust map or the motor lag towards shrinking the predicted moments.

    The groups are weighted by their RMS at a first fit without delay; every delay of
    :data:`DELAYS_SAMPLES` is then fitted with those weights and the smallest loss wins
    (staged: the smallest loss of the angular accelerations).

    Raises
    ------
    SysidError
        If a log has too few usable samples, or ``fixed`` names an unknown parameter or a
        value out of its range.
    """
    fixed, p0 = _fixed_start(fixed, template)
    data = [fit_data(r) for r in records]
    z0 = to_free(p0)
    keys = sorted(
        residual_groups(jnp.asarray(z0), data, [jnp.asarray(d.pwm) for d in data], template)
    )

    def weighted(z: Array, pwms: list[Array], scale: Array, on: Array) -> Array:
        groups = residual_groups(z, data, pwms, template)
        return jnp.concatenate(
            [on[i] * groups[k] / (scale[i] * math.sqrt(groups[k].size)) for i, k in enumerate(keys)]
        )

    f = jax.jit(weighted)
    jac = jax.jit(jax.jacfwd(weighted))

    def rms_of(z: np.ndarray, pwms: list[Array]) -> Array:
        g = residual_groups(jnp.asarray(z), data, pwms, template)
        return jnp.array([float(jnp.sqrt(jnp.mean(g[k] ** 2))) for k in keys])

    free = np.array([n not in fixed for n in NAMES])
    everything = jnp.ones(len(keys))
    stages = _fit_stages_of(free, keys, staged)

    def fit_stages(z: np.ndarray, pwms: list[Array], scale: Array) -> tuple[np.ndarray, int]:
        its = 0
        for mask, on in stages:
            z, _, _, it = _levenberg_marquardt(f, jac, z, (pwms, scale, on), iterations, mask)
            its += it
        return z, its

    pwms0 = [jnp.asarray(d.pwm) for d in data]
    z1, _ = fit_stages(z0, pwms0, rms_of(z0, pwms0))
    scale = rms_of(z1, pwms0)
    best = None
    losses: dict[float, float] = {}
    dt = data[0].dt
    for delay in DELAYS_SAMPLES:
        pwms = [delayed(d.pwm, delay) for d in data]
        z, it = fit_stages(z1, pwms, scale)
        # staged, the delay is chosen where it shows: on the angular accelerations
        r_all = f(jnp.asarray(z), pwms, scale, stages[-1][1])
        cost = float(r_all @ r_all)
        losses[round(delay * dt, 6)] = cost
        if best is None or cost < best[0]:
            best = (cost, delay, z, pwms, it)
    cost, delay, z, pwms, it = best
    J = np.asarray(jac(jnp.asarray(z), pwms, scale, everything))
    r = np.asarray(f(jnp.asarray(z), pwms, scale, everything))
    groups = residual_groups(jnp.asarray(z), data, pwms, template)
    rms = {k: float(jnp.sqrt(jnp.mean(v**2))) for k, v in groups.items()}
    p = np.asarray(to_physical(jnp.asarray(z)))
    ci = _confidence_95(p, J, r, np.asarray(groups["angular"]), free)
    return FitResult(
        params=p,
        ci95=ci,
        delay_s=delay * dt,
        rms=rms,
        loss_by_delay=losses,
        data=data,
        iterations=it,
        fixed=tuple(n for n in NAMES if n in fixed),
    )


def _fixed_start(
    fixed: tuple[str, ...] | dict[str, float | None], template: VehicleParams
) -> tuple[dict[str, float | None], np.ndarray]:
    """Return the held parameters (name -> value or None) and the starting point (physical).

    Raises
    ------
    SysidError
        If ``fixed`` names an unknown parameter or a value out of its range.
    """
    fixed = dict(fixed) if isinstance(fixed, dict) else dict.fromkeys(fixed)
    unknown = sorted(set(fixed) - set(NAMES))
    if unknown:
        raise SysidError(f"cannot fix {', '.join(unknown)}: the parameters are {', '.join(NAMES)}")
    if not {"inertia_xx", "inertia_yy"} <= set(fixed):
        fixed.setdefault("command_differential_gain", 1.0)  # only kappa / I is seen
    p0 = np.array(to_physical(jnp.asarray(initial_guess(template))))
    for name, value in fixed.items():
        if value is None:
            continue
        if not math.isfinite(value) or (name in LOG_PARAMS and value <= FLOOR.get(name, 0.0)):
            raise SysidError(f"cannot fix {name} at {value!r}: out of its range")
        p0[NAMES.index(name)] = value
    return fixed, p0


def _fit_stages_of(free: np.ndarray, keys: list[str], staged: bool) -> list[tuple[Any, Any]]:
    """Return the (free-parameter mask, residual-group weights) of each fit stage."""
    if not staged:
        return [(free, jnp.ones(len(keys)))]
    # rotor scales from the angular group alone, everything else from the others
    is_scale = np.array(
        [n.startswith("rotor_scale") or n == "command_differential_gain" for n in NAMES]
    )
    angular = jnp.asarray([float(k == "angular") for k in keys])
    return [(free & ~is_scale, 1.0 - angular), (free & is_scale, angular)]


def _confidence_95(
    p: np.ndarray, J: np.ndarray, r: np.ndarray, angular: np.ndarray, free: np.ndarray
) -> np.ndarray:
    """Return the 95 % half-widths of the parameters ``p`` from the fit's Jacobian.

    The covariance of the free parameters is ``s^2 (J^T J)^-1`` (the weights divide each
    group by sqrt(size), undone for ``s^2``), inflated by the residuals' correlation length
    (samples to the autocorrelation's first zero, of the angular residual's x); held
    parameters get 0. Parameters fitted in log space get the interval of ``exp``.
    """
    n, k = r.size, p.size
    s2 = float(r @ r) / max(n - k, 1) * n
    Jf = (J * math.sqrt(n))[:, free]
    corr = _correlation_length(angular.reshape(-1, 3)[:, 0])
    cov = np.linalg.pinv(Jf.T @ Jf) * s2 * corr
    sd_free = np.zeros(k)
    sd_free[free] = np.sqrt(np.maximum(np.diag(cov), 0.0))
    is_log = np.array([nm in LOG_PARAMS for nm in NAMES])
    with np.errstate(over="ignore"):
        return np.where(
            is_log,
            (p - _floor()) * (np.exp(np.minimum(1.96 * sd_free, 50.0)) - 1.0),
            1.96 * sd_free,
        )


def _correlation_length(r: np.ndarray) -> float:
    """Return the samples to the first zero crossing of the autocorrelation of ``r`` (>= 1)."""
    r = r - r.mean()
    if r.size < 4 or not np.any(r):
        return 1.0
    ac = np.correlate(r[:2000], r[:2000], "full")[min(r.size, 2000) - 1 :]
    ac = ac / ac[0]
    neg = np.flatnonzero(ac <= 0.0)
    return float(max(1, neg[0] if neg.size else 1))


@float64
def fitted_predictions(result: FitResult, template: VehicleParams) -> list[dict[str, np.ndarray]]:
    """Measured and predicted accelerations per log, for the figures."""
    z = jnp.asarray(to_free(result.params))
    out = []
    n = int(round(result.delay_s / result.data[0].dt))
    for d in result.data:
        pred = predictions(z, d, delayed(d.pwm, n), template)
        out.append(
            {
                "t": d.t[d.idx],
                "alpha_pred": np.asarray(pred["alpha"]),
                "alpha_meas": d.alpha_B[d.idx],
                "accel_pred": None if d.accel_E is None else np.asarray(pred["accel"]),
                "accel_meas": None if d.accel_E is None else d.accel_E[d.idx],
                "fz_pred": np.asarray(pred["fz"]),
                "fz_meas": d.specific_force_z[d.idx],
            }
        )
    return out
