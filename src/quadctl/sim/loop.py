"""The closed loop as one pure function, rolled out with ``lax.scan``.

Data flow (docs/design.md, section 7)::

    reference(t) -> controller -> (T, L, M, N) -> mixer -> throttle -> motors -> rotor speeds
      -> forces/moments (+ gravity, damping, disturbance, ground) -> rigid body -> state
      -> sensors (delay, noise) -> controller

The controller runs every ``substeps`` physics steps and its throttle is held in between
(zero-order hold); the plant is integrated with RK4. The scan emits one log record every
``log_every`` controller updates (decimation), so long and batched runs stay small.
The first event that is not OK (diverged, singular, hit the ground) freezes the state
and is recorded with its time, so no NaN reaches the log.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array
from jax.flatten_util import ravel_pytree

from quadctl.actuators.faults import faulty_throttle, rotor_effectiveness, sensor_delay_steps
from quadctl.actuators.mixer import mix
from quadctl.actuators.motor import throttle_command
from quadctl.controllers.base import Controller
from quadctl.core.lie import quat_wxyz_to_R
from quadctl.core.signals import Measurement
from quadctl.core.status import Status
from quadctl.dynamics.aero import aero_force_B
from quadctl.dynamics.rigid_body import Disturbance, ground_projection, plant_derivative
from quadctl.dynamics.state import PlantState
from quadctl.dynamics.wind import wind_init, wind_step, wind_velocity
from quadctl.references.feedforward import feedforward
from quadctl.sensors.imu import sensors_init, sensors_measure
from quadctl.sensors.sensors import (
    SensorNoise,
    delay_init,
    delay_output,
    delay_push,
    delay_read,
    measure,
)
from quadctl.sim.config import SimConfig, SimError
from quadctl.sim.integrators import rk4_step
from quadctl.sim.perturbation import Perturbation
from quadctl.vehicle.derived import prepare_vehicle

_OK = int(Status.OK)
_DIVERGED = int(Status.DIVERGED)
_HIT_GROUND = int(Status.HIT_GROUND)


class Carry(NamedTuple):
    """Loop state carried by the scan."""

    x: PlantState
    ctrl: Any
    line: Measurement
    status: Array
    t_event: Array
    step: Array
    key: Array
    bias: tuple[Array, Array]
    sat_time: Array
    aux: Any = ()
    """State of the perturbations (``Perturbation``): Dryden filter state and its key."""


class LogRecord(NamedTuple):
    """One log sample (time-major after the scan)."""

    t: Array
    x: PlantState
    meas: Measurement
    ref_pos_E: Array
    ref_vel_E: Array
    ref_euler: Array
    euler_des: Array
    wrench: Array
    throttle: Array
    saturation: Array
    status: Array


def _tree_where(cond: Array, a: Any, b: Any) -> Any:
    return jax.tree_util.tree_map(lambda u, v: jnp.where(cond, u, v), a, b)


def _is_bad(x: PlantState, cfg: SimConfig) -> Array:
    # One fused comparison and reduction instead of one reduction per leaf and limit
    # (XLA:CPU pays a fixed cost per kernel): a component is bad when ``|a| <= limit`` is
    # False, which is also the case for NaN; the largest finite float bounds the leaves
    # without a limit of their own, so +-inf is caught there too.
    big = float(jnp.finfo(x.pos_E.dtype).max)
    limits = (cfg.max_distance, cfg.max_speed, big, cfg.max_rate, big)
    leaves = (x.pos_E, x.vel_E, x.quat_wxyz, x.omega_B, x.rotor_speed)
    a = jnp.concatenate([jnp.abs(jnp.ravel(leaf)) for leaf in leaves])
    lim = jnp.concatenate([jnp.full(jnp.size(leaf), lim) for leaf, lim in zip(leaves, limits)])
    return jnp.any(~(a <= lim))


def build_period(controller: Controller, cfg: SimConfig, with_noise: bool) -> Any:
    """Return ``period(carry, vehicle, gains, reference, disturbance, noise, env=None)``.

    It advances the loop by one control period.

    The function is pure (not jitted) and is the exact step the rollout scans: sensors
    (delay line), controller update, mixer, throttle, then ``cfg.substeps`` RK4 physics
    steps with the throttle held (zero-order hold). It returns ``(Carry, LogRecord)``;
    the linearisation (:mod:`quadctl.tuning.linearise`) differentiates it. ``env`` is
    ``(Perturbation, DrydenDiscrete | None)`` from :func:`perturbation_env` (default: none).
    """
    dt = cfg.dt
    n_sub = cfg.substeps
    d = cfg.delay_steps
    d_buf = cfg.delay_buffer_steps  # == d unless a larger delay line was asked for

    def physics_step(
        c: Carry, throttle: Array, vehicle: Any, dist: Disturbance, t: Array, env: Any = None
    ) -> Carry:
        pert, disc = env if env is not None else (Perturbation(), None)
        extra: tuple[Any, ...] = ()
        aux = c.aux
        if pert.wind is not None or pert.faults is not None:
            wind_E = None
            if pert.wind is not None:
                wind_E = wind_velocity(t, aux["wind"], pert.wind, disc)  # held over the step
                aux = {
                    **aux,
                    "wind": wind_step(
                        aux["wind"], disc, jax.random.fold_in(aux["wind_key"], c.step)
                    ),
                }
            eff = None if pert.faults is None else rotor_effectiveness(t, pert.faults)
            extra = (wind_E, eff)
        # RK4 on the state as one flat vector: one fused kernel per stage update instead of
        # one per state leaf (XLA:CPU pays a fixed cost per kernel).
        x_flat, unravel = ravel_pytree(c.x)

        def f_flat(tt: Array, xf: Array, *args: Any) -> Array:
            return ravel_pytree(plant_derivative(tt, unravel(xf), *args))[0]

        x_new = unravel(rk4_step(f_flat, t, x_flat, dt, throttle, vehicle, dist, *extra))
        x_new, impact = ground_projection(x_new)
        bad = _is_bad(x_new, cfg)
        hit = impact > cfg.impact_speed
        running = c.status == _OK
        event = jnp.where(bad, _DIVERGED, jnp.where(hit, _HIT_GROUND, _OK))
        status = jnp.where(running, event, c.status).astype(jnp.int32)
        keep_new = running & ~bad
        x = _tree_where(keep_new, x_new, c.x)
        t_event = jnp.where(running & (event != _OK), t + dt, c.t_event)
        line = delay_push(c.line, c.x, d_buf, c.step)  # the ring holds x_{k-D} .. x_{k-1} at step k
        return c._replace(x=x, line=line, status=status, t_event=t_event, step=c.step + 1, aux=aux)

    def tick(
        c: Carry,
        vehicle: Any,
        gains: Any,
        reference: Any,
        dist: Disturbance,
        noise: Any,
        env: Any = None,
    ) -> tuple[Carry, LogRecord]:
        t = c.step * dt
        pert = env[0] if env is not None else Perturbation()
        key, sub = jax.random.split(c.key) if with_noise else (c.key, c.key)
        delayed = None
        if pert.dynamic_delay or d_buf != d:
            delay = d if pert.delay_steps is None else pert.delay_steps
            if pert.faults is not None:
                delay = sensor_delay_steps(t, delay, pert.faults)
            delayed = delay_read(c.line, c.x, d_buf, delay, c.step)
        if pert.sensors is None:
            meas = measure(
                c.line, c.x, d, noise if with_noise else None, sub, c.bias, delayed, step=c.step
            )
        else:  # IMU + motion capture (quadctl.sensors.imu) instead of the simple noise
            model = pert.sensors
            imu = delay_output(c.line, c.x, d, c.step) if delayed is None else delayed
            mocap = delay_read(c.line, c.x, d_buf, model.mocap_latency_steps, c.step)
            fresh = (c.step % model.mocap_period_steps) < n_sub
            f_B = _specific_force_B(t, c, vehicle, dist, env)
            skey = jax.random.fold_in(c.aux["sens_key"], c.step)
            meas, sens = sensors_measure(
                model, c.aux["sens"], imu, mocap, f_B, fresh, cfg.control_period, skey
            )
            c = c._replace(aux={**c.aux, "sens": sens})
        ref = reference.at(t)
        held = pert.control_every is not None
        software = vehicle if pert.model is None else pert.model  # what the controller knows
        out = controller.update(
            t,
            meas,
            feedforward(ref, cfg.feedforward),
            c.ctrl,
            gains,
            software,
            dt=pert.control_every * cfg.control_period if held else cfg.control_period,
            attitude_only=cfg.attitude_only,
        )
        running = c.status == _OK
        # the contract: a finite wrench and set-point. A non-finite output ends the run as
        # DIVERGED, and zeros stand in for it, so no NaN reaches the mixer or the log.
        finite_out = jnp.all(jnp.isfinite(out.wrench)) & jnp.all(jnp.isfinite(out.euler_des))
        wrench = jnp.where(finite_out, out.wrench, 0.0)
        euler_des = jnp.where(finite_out, out.euler_des, 0.0)
        ctrl_status = jnp.where(finite_out, out.status, _DIVERGED)
        if held:  # a slower controller: update every k steps, hold the last wrench between
            update = (c.step % pert.control_every) == 0
            wrench = jnp.where(update, wrench, c.aux["held"][0])
            euler_des = jnp.where(update, euler_des, c.aux["held"][1])
            ctrl_status = jnp.where(update, ctrl_status, _OK)
            out = dataclasses.replace(out, state=_tree_where(update, out.state, c.ctrl))
            c = c._replace(aux={**c.aux, "held": (wrench, euler_des)})
        ctrl_bad = ctrl_status != _OK
        status = jnp.where(running, ctrl_status, c.status).astype(jnp.int32)
        t_event = jnp.where(running & ctrl_bad, t, c.t_event)
        ctrl = _tree_where(running & ~ctrl_bad, out.state, c.ctrl)
        rotor_cmd, saturated = mix(wrench, software, cfg.mixer_priority)
        throttle = throttle_command(rotor_cmd, software)
        if pert.faults is not None:
            throttle = faulty_throttle(t, throttle, pert.faults, vehicle)
        c = c._replace(ctrl=ctrl, status=status, t_event=t_event, key=key)
        c = c._replace(
            sat_time=c.sat_time + jnp.where(running & saturated, cfg.control_period, 0.0)
        )
        rec = LogRecord(
            t=t,
            x=c.x,
            meas=meas,
            ref_pos_E=ref.pos_E,
            ref_vel_E=ref.vel_E,
            ref_euler=ref.euler,
            euler_des=euler_des,
            wrench=wrench,
            throttle=throttle,
            saturation=saturated.astype(float),
            status=status,
        )
        if n_sub == 1:
            c = physics_step(c, throttle, vehicle, dist, t, env)
        else:  # a loop, not Python unrolling: XLA:CPU runs large unrolled bodies slowly
            c = jax.lax.fori_loop(
                0,
                n_sub,
                lambda i, cc: physics_step(cc, throttle, vehicle, dist, t + i * dt, env),
                c,
            )
        return c, rec

    return tick


def _specific_force_B(t: Array, c: Carry, vehicle: Any, dist: Disturbance, env: Any) -> Array:
    """Return the true specific force now, body axes [m/s^2]: non-gravity forces / m."""
    pert, disc = env
    x = c.x
    R = quat_wxyz_to_R(x.quat_wxyz)
    omega2 = x.rotor_speed**2
    if pert.faults is not None:
        omega2 = rotor_effectiveness(t, pert.faults) * omega2
    thrust = vehicle.K_T * jnp.sum(omega2)
    f_dist_E, f_dist_B, _ = dist.at(t)
    force_B = jnp.array([0.0, 0.0, -thrust]) + f_dist_B + R.T @ f_dist_E
    if pert.wind is not None:
        wind_E = wind_velocity(t, c.aux["wind"], pert.wind, disc)
        force_B = force_B + aero_force_B(R.T @ (x.vel_E - wind_E), x.rotor_speed, vehicle)
    return force_B / vehicle.mass


def initial_carry(
    controller: Controller,
    cfg: SimConfig,
    x0: PlantState,
    vehicle: Any,
    gains: Any,
    key: Array,
    bias: tuple[Array, Array] = (jnp.zeros(3), jnp.zeros(3)),
    aux: Any = (),
) -> Carry:
    """Return the loop state at t = 0: controller reset, delay line full of ``x0``, status OK.

    ``aux`` is the perturbations' initial state (:func:`perturbation_env`).
    """
    return Carry(
        x=x0,
        ctrl=controller.init(gains, vehicle),
        line=delay_init(x0, cfg.delay_buffer_steps),
        status=jnp.int32(_OK),
        t_event=jnp.asarray(jnp.inf),
        step=jnp.int32(0),
        key=key,
        bias=bias,
        sat_time=jnp.zeros(()),
        aux=aux,
    )


def perturbation_env(
    perturbation: Perturbation | None, cfg: SimConfig, key: Array, x0: PlantState | None = None
) -> tuple[Any, Any]:
    """Prepare a run's perturbations: ``(env, aux0)`` for :func:`build_period` and the carry.

    ``env = (perturbation, DrydenDiscrete | None)`` (the turbulence filters, discretised on
    the host beforehand: ``Perturbation.dryden``); ``aux0`` their initial state: the
    stationary Dryden state and the key of the turbulence noise, derived from ``key``
    independently of the sensor noise; the IMU/motion-capture state (needs ``x0``) and its
    key.
    """
    pert = Perturbation() if perturbation is None else perturbation
    aux: Any = ()
    disc = None
    if pert.wind is not None:
        wind_key = jax.random.fold_in(key, 0x57494E44)
        if pert.wind.turbulence:
            if pert.dryden is None:  # discretised on the host only (Perturbation.dryden)
                raise SimError(
                    "a turbulent wind needs its Dryden filters discretised before the run: "
                    "quadctl.sim.perturbation.with_dryden(perturbation, dt)"
                )
            disc = pert.dryden
        aux = {"wind": wind_init(disc, jax.random.fold_in(key, 0x57494E45)), "wind_key": wind_key}
    if pert.sensors is not None:
        if x0 is None:
            raise ValueError("perturbation_env needs x0 for a sensor model")
        m0 = delay_output(delay_init(x0, 0), x0, 0, 0)
        aux = {
            **(aux or {}),
            "sens": sensors_init(pert.sensors, m0, jax.random.fold_in(key, 0x53454E53)),
            "sens_key": jax.random.fold_in(key, 0x53454E54),
        }
    if pert.control_every is not None:
        if cfg.substeps != 1:
            raise SimError(
                "a per-run controller rate (Perturbation.control_every) needs the controller "
                f"at every physics step (control_dt = dt), got {cfg.substeps} steps per update"
            )
        held0 = (jnp.zeros(4), jnp.zeros(3))  # set at step 0 (0 % k == 0), before any read
        aux = {**(aux or {}), "held": held0}
    return (pert, disc), aux


def _flat_record(rec: LogRecord, unravel_box: list[Any]) -> tuple[Array, Array]:
    """Return ``(row, saturation)``: the record as one flat row (its saturation zeroed).

    XLA:CPU pays per output buffer and step, so one concatenated row is much cheaper than
    one buffer per logged leaf; the saturation is returned apart, to be averaged over the
    log interval. ``unravel_box`` receives the function that rebuilds the record.
    """
    flat, unravel = ravel_pytree(rec._replace(saturation=jnp.zeros_like(rec.saturation)))
    unravel_box[:] = [unravel]
    return flat, rec.saturation


def logged_block(step: Any, log_every: int) -> Any:
    """Return ``block(carry, _) -> (carry, (row, saturation_sum))`` for ``lax.scan``.

    ``step(carry) -> (carry, row, saturation)`` advances one control period. The block
    runs ``log_every`` periods in one ``fori_loop`` and keeps the first period's row and
    the sum of the saturations: ONE traced and compiled copy of the period (peeling the
    first period off the loop would compile it twice). The row's shape comes from the same
    trace (``step`` is wrapped in ``jax.jit``, whose trace cache answers the second call).
    """
    step = jax.jit(step)

    def block(c: Any, _: Any) -> tuple[Any, tuple[Array, Array]]:
        if log_every == 1:
            c, row, sat = step(c)
            return c, (row, sat)
        _, row_like, sat_like = jax.eval_shape(step, c)

        def body(i: Any, cs: tuple[Any, Array, Array]) -> tuple[Any, Array, Array]:
            cc, first, sat_sum = cs
            cc, row, sat = step(cc)
            return cc, jnp.where(i == 0, row, first), sat_sum + sat

        first0 = jnp.zeros(row_like.shape, row_like.dtype)
        sat0 = jnp.zeros(sat_like.shape, sat_like.dtype)
        c, first, sat_sum = jax.lax.fori_loop(0, log_every, body, (c, first0, sat0))
        return c, (first, sat_sum)

    return block


def _prepared_model(perturbation: Perturbation | None) -> Perturbation | None:
    """``perturbation`` with its software vehicle (``Perturbation.model``) prepared once."""
    if perturbation is None or perturbation.model is None:
        return perturbation
    return dataclasses.replace(perturbation, model=prepare_vehicle(perturbation.model))


def _software(vehicle: Any, perturbation: Perturbation | None) -> Any:
    """Return the vehicle the flight software knows: ``Perturbation.model`` or the flown one."""
    if perturbation is None or perturbation.model is None:
        return vehicle
    return perturbation.model


def _start(
    controller: Controller,
    cfg: SimConfig,
    with_noise: bool,
    x0: PlantState,
    vehicle: Any,
    gains: Any,
    noise: Any,
    key: Array,
    perturbation: Perturbation | None,
) -> tuple[Any, Carry]:
    """Return ``(env, carry at t = 0)`` of one vehicle's run.

    ``env`` and the perturbations' state come from :func:`perturbation_env`; with noise,
    the gyro and attitude biases are drawn from ``key`` (the rest of it seeds the noise).
    """
    env, aux0 = perturbation_env(perturbation, cfg, key, x0)
    if with_noise:
        key, kb1, kb2 = jax.random.split(key, 3)
        bias = (
            noise.gyro_bias_std * jax.random.normal(kb1, (3,)),
            noise.att_bias_std * jax.random.normal(kb2, (3,)),
        )
    else:
        bias = (jnp.zeros(3), jnp.zeros(3))
    software = _software(vehicle, perturbation)
    return env, initial_carry(controller, cfg, x0, software, gains, key, bias, aux0)


def build_rollout(
    controller: Controller, cfg: SimConfig, with_noise: bool, checkpoint: bool = False
) -> Any:
    """Return ``rollout(x0, vehicle, gains, reference, disturbance, noise, key, perturbation)``.

    The function is pure (not yet jitted): it returns ``(final Carry, LogRecord)`` with
    log arrays of leading length ``cfg.n_log``. ``reference`` is any pytree with a method
    ``at(t) -> Reference``. It scans :func:`build_period`. ``perturbation`` (a
    :class:`Perturbation`, optional) adds wind and drag, faults and a run-time sensor delay;
    without it the loop is the nominal one, bit for bit. ``checkpoint``: each log sample's
    periods under ``jax.checkpoint`` (reverse-mode gradients keep the carry per sample
    and recompute the rest; the values are the same).
    """
    tick = build_period(controller, cfg, with_noise)

    def rollout(
        x0: PlantState,
        vehicle: Any,
        gains: Any,
        reference: Any,
        dist: Disturbance,
        noise: Any,
        key: Array,
        perturbation: Perturbation | None = None,
    ) -> tuple[Carry, LogRecord]:
        perturbation = _prepared_model(perturbation)
        vehicle = prepare_vehicle(vehicle)  # mixer, damping, ... once, not every step
        env, c0 = _start(controller, cfg, with_noise, x0, vehicle, gains, noise, key, perturbation)

        def step(c: Carry) -> tuple[Carry, Array, Array]:
            c, rec = tick(c, vehicle, gains, reference, dist, noise, env)
            return c, *_flat_record(rec, unravel_box)

        unravel_box: list[Any] = []  # filled while the period is traced (once)
        block = logged_block(step, cfg.log_every)
        body = jax.checkpoint(block) if checkpoint else block
        carry, (rows, sat) = jax.lax.scan(body, c0, None, length=cfg.n_log)
        log = jax.vmap(unravel_box[0])(rows)
        return carry, log._replace(saturation=sat / cfg.log_every)

    return rollout


def default_noise() -> SensorNoise:
    """Noise-free sensors (the thesis scenarios)."""
    return SensorNoise()


def build_batched_rollout(
    controller: Controller,
    cfg: SimConfig,
    with_noise: bool,
    is_batched: tuple[bool, ...],
    vehicles_last: bool = False,
) -> Any:
    """Return the rollout of :func:`build_rollout` over a batch of vehicles.

    Same arguments (``x0, vehicle, gains, reference, disturbance, noise, key,
    perturbation``); those flagged in ``is_batched`` carry a leading batch axis. Same result
    as ``jax.vmap`` of :func:`build_rollout` (final ``Carry`` leaves ``(B, ...)``, log leaves
    ``(B, n_log, ...)``), computed differently: ONE scan over time whose body is the period
    (:func:`build_period`) vectorised over the vehicles (``jax.vmap`` of the step inside the
    scan, not of the scan), so JAX batches the step once instead of a whole scan per
    fixed-point iteration over the carry. The step counter is shared by the batch (not
    batched): the reference, the delay line's slot and the log time are computed once per
    step for all vehicles. ``vehicles_last``: the carry and the batched inputs hold the
    vehicles on their last (contiguous) axis, so each component of a 3-vector is one
    contiguous row of the batch (docs/benchmarks.md, "Batch layout").
    """
    tick = build_period(controller, cfg, with_noise)
    ax = -1 if vehicles_last else 0

    def rollout(*args: Any) -> tuple[Carry, LogRecord]:
        x0, vehicle, gains, reference, dist, noise, key, perturbation = args
        size = next(
            int(jnp.shape(leaf)[0])
            for a, b in zip(args, is_batched)
            if b
            for leaf in jax.tree_util.tree_leaves(a)
        )
        if vehicles_last:  # once per rollout: every batched input vehicle-last
            args = tuple(
                jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), a) if b else a
                for a, b in zip(args, is_batched)
            )
            x0, vehicle, gains, reference, dist, noise, key, perturbation = args
        axes = tuple(ax if b else None for b in is_batched)
        x_ax, veh_ax, gains_ax, ref_ax, dist_ax, noise_ax, key_ax, pert_ax = axes
        vehicle = (
            jax.vmap(prepare_vehicle, in_axes=veh_ax, out_axes=veh_ax)(vehicle)
            if is_batched[1]
            else prepare_vehicle(vehicle)
        )
        if perturbation is not None and perturbation.model is not None:
            model = perturbation.model
            model = (
                jax.vmap(prepare_vehicle, in_axes=pert_ax, out_axes=pert_ax)(model)
                if is_batched[7]
                else prepare_vehicle(model)
            )
            perturbation = dataclasses.replace(perturbation, model=model)

        def setup(x0: Any, vehicle: Any, gains: Any, noise: Any, key: Array, pert: Any) -> Carry:
            return _start(controller, cfg, with_noise, x0, vehicle, gains, noise, key, pert)[1]

        c0 = jax.vmap(
            setup,
            in_axes=(x_ax, veh_ax, gains_ax, noise_ax, key_ax, pert_ax),
            out_axes=ax,
            axis_size=size,
        )(x0, vehicle, gains, noise, key, perturbation)
        c0 = c0._replace(step=jnp.int32(0))  # shared by the whole batch
        carry_ax = c0._replace(**{f: ax for f in Carry._fields if f != "step"}, step=None)
        pert = Perturbation() if perturbation is None else perturbation
        env = (pert, pert.dryden)
        unravel_box: list[Any] = []  # filled while the period is traced (once)

        def one(c: Carry, veh: Any, g: Any, ref: Any, d: Any, n: Any, e: Any) -> Any:
            c, rec = tick(c, veh, g, ref, d, n, e)
            return c, *_flat_record(rec, unravel_box)

        vtick = jax.vmap(
            one,
            in_axes=(carry_ax, veh_ax, gains_ax, ref_ax, dist_ax, noise_ax, (pert_ax, pert_ax)),
            out_axes=(carry_ax, 0, 0),
        )
        block = logged_block(
            lambda c: vtick(c, vehicle, gains, reference, dist, noise, env), cfg.log_every
        )
        carry, (rows, sat) = jax.lax.scan(block, c0, None, length=cfg.n_log)
        unravel = jax.vmap(jax.vmap(unravel_box[0]))
        log = unravel(jnp.swapaxes(rows, 0, 1))
        log = log._replace(saturation=jnp.swapaxes(sat, 0, 1) / cfg.log_every)
        carry = carry._replace(step=jnp.broadcast_to(carry.step, (size,)))
        if vehicles_last:
            carry = carry._replace(
                **{
                    f: jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), getattr(carry, f))
                    for f in Carry._fields
                    if f != "step"
                }
            )
        return carry, log

    return rollout
