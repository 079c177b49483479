"""The closed loop: one control period as a list of stages, rolled out with ``lax.scan``.

A control period runs these stages, in order, over a typed carry (:class:`LoopCarry`)::

    reference    reference(t), with the feedforward the config asks for
    sensors      the sensor channel (quadctl.sim.sensing): delay line, noise or IMU
    controller   the law's update, with its rate hold (Perturbation.control_every)
    mixer        wrench -> rotor speeds -> throttle, under saturation
    actuators    faults: stuck rotors, speed cap (Perturbation.faults)
    then, ``substeps`` times (the throttle held: zero-order hold):
    environment  the disturbance channel (quadctl.sim.disturbances): step wrench, wind, ...
    plant        RK4 of the rigid body under those loads, ground, status, delay line

Each stage is a function of its own typed state; which stages a run has is read from its
inputs' structure (:class:`FlightInputs`, :class:`StagePlan`) when the loop is traced, so a
perturbation a run does not have is absent from the compiled program (no run-time branch),
and the nominal loop is the thesis loop, bit for bit. The scan emits one log record every
``log_every`` controller updates (decimation), so long and batched runs stay small. The
first event that is not OK (diverged, singular, hit the ground) freezes the state and is
recorded with its time, so no NaN reaches the log.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array
from jax.flatten_util import ravel_pytree

from quadctl.actuators.faults import faulty_throttle, rotor_effectiveness
from quadctl.actuators.mixer import mix
from quadctl.actuators.motor import throttle_command
from quadctl.controllers.base import Controller
from quadctl.core.lie import quat_wxyz_rotate, quat_wxyz_to_R
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import Measurement, Reference
from quadctl.core.status import Status
from quadctl.dynamics.rigid_body import ground_projection, loaded_derivative
from quadctl.dynamics.state import PlantState
from quadctl.references.feedforward import feedforward
from quadctl.sensors.sensors import SensorNoise, delay_init, delay_push
from quadctl.sim.config import SimConfig, SimError
from quadctl.sim.disturbances import DisturbanceStage, Loads, as_records, disturbance_stage
from quadctl.sim.integrators import rk4_step
from quadctl.sim.perturbation import Perturbation
from quadctl.sim.sensing import SensorReading, SensorStage, delayed_state, sensor_stage
from quadctl.vehicle.derived import prepare_vehicle
from quadctl.vehicle.params import VehicleParams

_OK = int(Status.OK)
_DIVERGED = int(Status.DIVERGED)
_HIT_GROUND = int(Status.HIT_GROUND)


@pytree_dataclass
class FlightInputs:
    """Everything one flight is given (each may carry a leading batch axis in a batch)."""

    x0: PlantState
    """Initial plant state."""
    vehicle: VehicleParams
    """The flown vehicle (prepared once per rollout: :func:`prepare_vehicle`)."""
    gains: Any
    """The controller's gain record."""
    reference: Any
    """A reference pytree with ``at(t) -> Reference``."""
    disturbance: Any
    """The disturbance channel's records: one registered record (a ``Disturbance``, ...)
    or a tuple of them (:mod:`quadctl.sim.disturbances`)."""
    noise: SensorNoise
    """Standard deviations of the simple sensor noise (read when the run is noisy)."""
    key: Array
    """PRNG key of the run (the sensor noise, the turbulence)."""
    perturbation: Perturbation | None = None
    """Wind, faults, IMU, run-time delay and rate, software model (None: nominal)."""


INPUT_NAMES = tuple(f.name for f in dataclasses.fields(FlightInputs))
"""The fields of :class:`FlightInputs`, the names a batch can be vectorised over."""


@pytree_dataclass
class HeldCommand:
    """State of the controller's rate hold: the last command, held between its updates."""

    wrench: Array
    """(T, L, M, N) [N, N m], (4,)."""
    euler_des: Array
    """Attitude set-point (roll, pitch, yaw) [rad], (3,)."""


@pytree_dataclass
class LoopCarry:
    """Loop state carried by the scan: the plant's, then one field per stage's state."""

    x: PlantState
    """True plant state."""
    ctrl: Any
    """The controller's own state (the structure its ``init`` returns)."""
    line: Array
    """Delay line of the sensors, (D, 13) (:func:`quadctl.sensors.sensors.delay_init`)."""
    status: Array
    """Run status code, int32 () (:class:`quadctl.core.status.Status`)."""
    t_event: Array
    """Time of the first event that is not OK [s], () (inf: none)."""
    step: Array
    """Physics step, int32 () (shared by a batch)."""
    sat_time: Array
    """Time spent with the mixer saturated [s], ()."""
    sensors: Any
    """The sensor stage's state (:mod:`quadctl.sim.sensing`; ``()`` for ideal sensors)."""
    hold: HeldCommand | None
    """The rate hold's state (None: the controller runs at the config's rate)."""
    environment: tuple[Any, ...]
    """Each disturbance stage's state, in the order of :attr:`StagePlan.disturbances`."""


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


@dataclasses.dataclass(frozen=True)
class StagePlan:
    """The stages of a run, read from its inputs' structure when the loop is traced.

    Which stages there are is static (the inputs' pytree structure and types); the records
    they read are the run's values (traced).
    """

    sensors: SensorStage
    """The sensor channel's stage."""
    sensor_record: Any
    """Its parameters: ``SensorModel``, ``SensorNoise`` or None (ideal)."""
    disturbances: tuple[DisturbanceStage, ...]
    """The disturbance channel's stages, one per record of :attr:`records`."""
    records: tuple[Any, ...]
    """The disturbance records: the ``disturbance`` input's, then the perturbation's."""
    perturbation: Perturbation
    """The run's perturbation (``Perturbation()`` when none)."""

    @property
    def held(self) -> bool:
        """Whether the controller runs at a per-run rate (the rate hold stage)."""
        return self.perturbation.control_every is not None


def plan_stages(inputs: FlightInputs, cfg: SimConfig, with_noise: bool) -> StagePlan:
    """Return the run's stages (see :class:`StagePlan`).

    Raises
    ------
    SimError
        A turbulent wind without its discretised filters, or a per-run controller rate in a
        loop whose controller does not run at every physics step.
    """
    pert = Perturbation() if inputs.perturbation is None else inputs.perturbation
    if pert.turbulent and pert.dryden is None:  # discretised on the host only
        raise SimError(
            "a turbulent wind needs its Dryden filters discretised before the run: "
            "quadctl.sim.perturbation.with_dryden(perturbation, dt)"
        )
    if pert.control_every is not None and cfg.substeps != 1:
        raise SimError(
            "a per-run controller rate (Perturbation.control_every) needs the controller "
            f"at every physics step (control_dt = dt), got {cfg.substeps} steps per update"
        )
    records = as_records(inputs.disturbance) + pert.disturbances()
    sensor_record = pert.sensors if pert.sensors is not None else inputs.noise
    return StagePlan(
        sensors=sensor_stage(pert.sensors, with_noise, cfg),
        sensor_record=sensor_record if pert.sensors is not None or with_noise else None,
        disturbances=tuple(disturbance_stage(r) for r in records),
        records=records,
        perturbation=pert,
    )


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


def software_vehicle(inputs: FlightInputs) -> VehicleParams:
    """Return the vehicle the flight software knows: ``Perturbation.model`` or the flown one."""
    pert = inputs.perturbation
    return inputs.vehicle if pert is None or pert.model is None else pert.model


# ----- the stages of a control period -------------------------------------------------------
def reference_stage(reference: Any, t: Array, cfg: SimConfig) -> tuple[Reference, Reference]:
    """Return the reference at ``t`` [s] and what the controller is given of it."""
    ref = reference.at(t)
    return ref, feedforward(ref, cfg.feedforward)


class Command(NamedTuple):
    """What the controller stage hands on."""

    wrench: Array
    """(T, L, M, N) [N, N m], (4,) (zeros when the law's output was not finite)."""
    euler_des: Array
    """Attitude set-point [rad], (3,)."""
    status: Array
    """The law's status, int32 () (DIVERGED for a non-finite output)."""
    state: Any
    """The law's new state."""


def controller_stage(
    controller: Controller,
    cfg: SimConfig,
    plan: StagePlan,
    c: LoopCarry,
    t: Array,
    meas: Measurement,
    ref: Reference,
    gains: Any,
    software: VehicleParams,
) -> tuple[Command, HeldCommand | None]:
    """Run the law's update (its contract checked), then its rate hold (and its new state)."""
    every = plan.perturbation.control_every
    out = controller.update(
        t,
        meas,
        ref,
        c.ctrl,
        gains,
        software,
        dt=every * cfg.control_period if plan.held else cfg.control_period,
        attitude_only=cfg.attitude_only,
    )
    # the contract: a finite wrench and set-point. A non-finite output ends the run as
    # DIVERGED, and zeros stand in for it, so no NaN reaches the mixer or the log.
    finite_out = jnp.all(jnp.isfinite(out.wrench)) & jnp.all(jnp.isfinite(out.euler_des))
    cmd = Command(
        wrench=jnp.where(finite_out, out.wrench, 0.0),
        euler_des=jnp.where(finite_out, out.euler_des, 0.0),
        status=jnp.where(finite_out, out.status, _DIVERGED),
        state=out.state,
    )
    if not plan.held:
        return cmd, c.hold
    return rate_hold(cmd, c, every)


def rate_hold(cmd: Command, c: LoopCarry, every: Array) -> tuple[Command, HeldCommand]:
    """Hold the command of a slower controller: it updates every ``every`` physics steps."""
    update = (c.step % every) == 0
    wrench = jnp.where(update, cmd.wrench, c.hold.wrench)
    euler_des = jnp.where(update, cmd.euler_des, c.hold.euler_des)
    held = Command(
        wrench=wrench,
        euler_des=euler_des,
        status=jnp.where(update, cmd.status, _OK),
        state=_tree_where(update, cmd.state, c.ctrl),
    )
    return held, HeldCommand(wrench=wrench, euler_des=euler_des)


def mixer_stage(wrench: Array, software: VehicleParams, cfg: SimConfig) -> tuple[Array, Array]:
    """Return the throttle (4,) [-] of a wrench and whether the mixer saturated (bool)."""
    rotor_cmd, saturated = mix(wrench, software, cfg.mixer_priority)
    return throttle_command(rotor_cmd, software), saturated


def actuator_stage(plan: StagePlan, t: Array, throttle: Array, vehicle: VehicleParams) -> Array:
    """Return the throttle the motors receive: the faults' stuck rotors and speed cap."""
    faults = plan.perturbation.faults
    return throttle if faults is None else faulty_throttle(t, throttle, faults, vehicle)


def environment_stage(
    plan: StagePlan, states: tuple[Any, ...], t: Array, step: Array
) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """Return what each disturbance holds over the physics step at ``t``, and its new state."""
    parts = zip(plan.disturbances, plan.records, states)
    return _held(plan, states, t), tuple(st.advance(rec, s, step) for st, rec, s in parts)


def _held(plan: StagePlan, states: tuple[Any, ...], t: Array) -> tuple[Any, ...]:
    return tuple(st.hold(rec, s, t) for st, rec, s in zip(plan.disturbances, plan.records, states))


def _loads(
    plan: StagePlan,
    held: tuple[Any, ...],
    t: Array,
    x: PlantState,
    vehicle: VehicleParams,
    to_body: Callable[[Array], Array],
) -> Loads:
    total = Loads()
    for st, rec, h in zip(plan.disturbances, plan.records, held):
        total = total + st.loads(rec, h, t, x, vehicle, to_body)
    return total


def plant_stage(
    plan: StagePlan,
    cfg: SimConfig,
    x: PlantState,
    throttle: Array,
    vehicle: VehicleParams,
    held: tuple[Any, ...],
    t: Array,
) -> tuple[PlantState, Array]:
    """One RK4 step of the plant under the disturbances' loads, then the ground projection.

    Returns the new state and the downward speed of a ground impact [m/s] (0: none).
    """
    faults = plan.perturbation.faults
    eff = None if faults is None else rotor_effectiveness(t, faults)  # held over the step
    # RK4 on the state as one flat vector: one fused kernel per stage update instead of
    # one per state leaf (XLA:CPU pays a fixed cost per kernel).
    x_flat, unravel = ravel_pytree(x)

    def f_flat(tt: Array, xf: Array) -> Array:
        xx = unravel(xf)

        def to_body(v: Array) -> Array:  # R^T v: the rotation of the conjugate quaternion
            return quat_wxyz_rotate(xx.quat_wxyz * jnp.array([1.0, -1.0, -1.0, -1.0]), v)

        def external() -> tuple[Array | None, Array | None, Array | None]:
            loads = _loads(plan, held, tt, xx, vehicle, to_body)
            return loads.force_E, loads.force_B, loads.torque_B

        external_loads = external if plan.disturbances else None
        return ravel_pytree(loaded_derivative(xx, throttle, vehicle, external_loads, eff))[0]

    return ground_projection(unravel(rk4_step(f_flat, t, x_flat, cfg.dt)))


def specific_force_B(plan: StagePlan, c: LoopCarry, t: Array, vehicle: VehicleParams) -> Array:
    """Return the true specific force now, body axes [m/s^2]: non-gravity forces / m."""
    x = c.x
    R = quat_wxyz_to_R(x.quat_wxyz)
    omega2 = x.rotor_speed**2
    faults = plan.perturbation.faults
    if faults is not None:
        omega2 = rotor_effectiveness(t, faults) * omega2
    force_B = jnp.array([0.0, 0.0, -vehicle.K_T * jnp.sum(omega2)])

    def to_body(v: Array) -> Array:
        return R.T @ v

    held = _held(plan, c.environment, t)
    for st, rec, h in zip(plan.disturbances, plan.records, held):
        loads = st.loads(rec, h, t, x, vehicle, to_body)
        if loads.force_B is not None:
            force_B = force_B + loads.force_B
        if loads.force_E is not None:
            force_B = force_B + to_body(loads.force_E)
    return force_B / vehicle.mass


# ----- the period and the rollouts ----------------------------------------------------------
def build_period(controller: Controller, cfg: SimConfig, with_noise: bool) -> Any:
    """Return ``period(carry, inputs) -> (LoopCarry, LogRecord)``: one control period.

    The function is pure (not jitted) and is the exact step the rollout scans: the stages
    of the module docstring, the physics ones ``cfg.substeps`` times with the throttle held.
    ``inputs`` is a prepared :class:`FlightInputs` (:func:`prepare_inputs`); the
    linearisation (:mod:`quadctl.tuning.linearise`) differentiates the period.
    """
    dt = cfg.dt
    n_sub = cfg.substeps
    d_buf = cfg.delay_buffer_steps  # == the delay unless a larger delay line was asked for

    def physics_step(
        c: LoopCarry, plan: StagePlan, throttle: Array, vehicle: VehicleParams, t: Array
    ) -> LoopCarry:
        held, environment = environment_stage(plan, c.environment, t, c.step)
        x_new, impact = plant_stage(plan, cfg, c.x, throttle, vehicle, held, t)
        bad = _is_bad(x_new, cfg)
        hit = impact > cfg.impact_speed
        running = c.status == _OK
        event = jnp.where(bad, _DIVERGED, jnp.where(hit, _HIT_GROUND, _OK))
        status = jnp.where(running, event, c.status).astype(jnp.int32)
        x = _tree_where(running & ~bad, x_new, c.x)
        t_event = jnp.where(running & (event != _OK), t + dt, c.t_event)
        line = delay_push(c.line, c.x, d_buf, c.step)  # the ring holds x_{k-D} .. x_{k-1} at step k
        return dataclasses.replace(
            c,
            x=x,
            line=line,
            status=status,
            t_event=t_event,
            step=c.step + 1,
            environment=environment,
        )

    def period(c: LoopCarry, inputs: FlightInputs) -> tuple[LoopCarry, LogRecord]:
        plan = plan_stages(inputs, cfg, with_noise)
        pert = plan.perturbation
        vehicle, software = inputs.vehicle, software_vehicle(inputs)
        t = c.step * dt
        ref, ref_ff = reference_stage(inputs.reference, t, cfg)
        reading = SensorReading(
            line=c.line,
            x=c.x,
            step=c.step,
            delayed=delayed_state(
                c.line, c.x, c.step, t, cfg, pert.delay_steps, pert.faults, pert.dynamic_delay
            ),
            specific_force_B=lambda: specific_force_B(plan, c, t, vehicle),
        )
        meas, sensors = plan.sensors.measure(plan.sensor_record, c.sensors, reading)
        cmd, hold = controller_stage(
            controller, cfg, plan, c, t, meas, ref_ff, inputs.gains, software
        )
        running = c.status == _OK
        ctrl_bad = cmd.status != _OK
        status = jnp.where(running, cmd.status, c.status).astype(jnp.int32)
        throttle, saturated = mixer_stage(cmd.wrench, software, cfg)
        throttle = actuator_stage(plan, t, throttle, vehicle)
        c = dataclasses.replace(
            c,
            ctrl=_tree_where(running & ~ctrl_bad, cmd.state, c.ctrl),
            status=status,
            t_event=jnp.where(running & ctrl_bad, t, c.t_event),
            sat_time=c.sat_time + jnp.where(running & saturated, cfg.control_period, 0.0),
            sensors=sensors,
            hold=hold,
        )
        rec = LogRecord(
            t=t,
            x=c.x,
            meas=meas,
            ref_pos_E=ref.pos_E,
            ref_vel_E=ref.vel_E,
            ref_euler=ref.euler,
            euler_des=cmd.euler_des,
            wrench=cmd.wrench,
            throttle=throttle,
            saturation=saturated.astype(float),
            status=status,
        )
        if n_sub == 1:
            c = physics_step(c, plan, throttle, vehicle, t)
        else:  # a loop, not Python unrolling: XLA:CPU runs large unrolled bodies slowly
            c = jax.lax.fori_loop(
                0, n_sub, lambda i, cc: physics_step(cc, plan, throttle, vehicle, t + i * dt), c
            )
        return c, rec

    return period


def initial_carry(
    controller: Controller, cfg: SimConfig, inputs: FlightInputs, with_noise: bool = False
) -> LoopCarry:
    """Return the loop state at t = 0: controller reset, delay line full of ``x0``, status OK.

    Each stage starts from its own state, drawn from ``inputs.key`` where it is random (the
    sensor biases, the stationary turbulence); ``inputs`` is prepared (:func:`prepare_inputs`).
    """
    plan = plan_stages(inputs, cfg, with_noise)
    x0, key = inputs.x0, inputs.key
    hold = None
    if plan.held:  # set at step 0 (0 % k == 0), before any read
        hold = HeldCommand(wrench=jnp.zeros(4), euler_des=jnp.zeros(3))
    return LoopCarry(
        x=x0,
        ctrl=controller.init(inputs.gains, software_vehicle(inputs)),
        line=delay_init(x0, cfg.delay_buffer_steps),
        status=jnp.int32(_OK),
        t_event=jnp.asarray(jnp.inf),
        step=jnp.int32(0),
        sat_time=jnp.zeros(()),
        sensors=plan.sensors.init(plan.sensor_record, x0, key),
        hold=hold,
        environment=tuple(st.init(r, key) for st, r in zip(plan.disturbances, plan.records)),
    )


def _prepared_perturbation(pert: Perturbation | None, prepare: Any) -> Perturbation | None:
    if pert is None or pert.model is None:
        return pert
    return dataclasses.replace(pert, model=prepare(pert.model))


def prepare_inputs(inputs: FlightInputs) -> FlightInputs:
    """Return ``inputs`` with the flown and the software vehicle prepared once."""
    return dataclasses.replace(
        inputs,
        vehicle=prepare_vehicle(inputs.vehicle),
        perturbation=_prepared_perturbation(inputs.perturbation, prepare_vehicle),
    )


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


def build_rollout(
    controller: Controller, cfg: SimConfig, with_noise: bool, checkpoint: bool = False
) -> Callable[[FlightInputs], tuple[LoopCarry, LogRecord]]:
    """Return ``rollout(inputs: FlightInputs) -> (final LoopCarry, LogRecord)``.

    The function is pure (not yet jitted); the log arrays have leading length
    ``cfg.n_log``. It scans :func:`build_period`. Without a perturbation the loop is the
    nominal one, bit for bit. ``checkpoint``: each log sample's periods under
    ``jax.checkpoint`` (reverse-mode gradients keep the carry per sample and recompute the
    rest; the values are the same).
    """
    period = build_period(controller, cfg, with_noise)

    def rollout(inputs: FlightInputs) -> tuple[LoopCarry, LogRecord]:
        inputs = prepare_inputs(inputs)
        c0 = initial_carry(controller, cfg, inputs, with_noise)

        def step(c: LoopCarry) -> tuple[LoopCarry, Array, Array]:
            c, rec = period(c, inputs)
            return c, *_flat_record(rec, unravel_box)

        unravel_box: list[Any] = []  # filled while the period is traced (once)
        block = logged_block(step, cfg.log_every)
        body = jax.checkpoint(block) if checkpoint else block
        carry, (rows, sat) = jax.lax.scan(body, c0, None, length=cfg.n_log)
        log = jax.vmap(unravel_box[0])(rows)
        return carry, log._replace(saturation=sat / cfg.log_every)

    return rollout


def batch_axes(batched: tuple[str, ...], axis: int | None = 0) -> FlightInputs:
    """Return the :class:`FlightInputs` of vmap axes: ``axis`` for ``batched``, else None."""
    return FlightInputs(**{n: (axis if n in batched else None) for n in INPUT_NAMES})


def batch_size(inputs: FlightInputs, batched: tuple[str, ...]) -> int:
    """Return the leading length of the first batched input's first leaf."""
    return next(
        int(jnp.shape(leaf)[0])
        for n in INPUT_NAMES
        if n in batched
        for leaf in jax.tree_util.tree_leaves(getattr(inputs, n))
    )


def _map_fields(fn: Any, tree: Any, names: Any) -> Any:
    """``tree`` with ``fn`` mapped over the leaves of its fields ``names``."""
    return dataclasses.replace(
        tree, **{n: jax.tree_util.tree_map(fn, getattr(tree, n)) for n in names}
    )


def build_batched_rollout(
    controller: Controller,
    cfg: SimConfig,
    with_noise: bool,
    batched: tuple[str, ...],
    vehicles_last: bool = False,
) -> Callable[[FlightInputs], tuple[LoopCarry, LogRecord]]:
    """Return the rollout of :func:`build_rollout` over a batch of vehicles.

    The fields ``batched`` of its :class:`FlightInputs` carry a leading batch axis. Same
    result as ``jax.vmap`` of :func:`build_rollout` (final carry leaves ``(B, ...)``, log
    leaves ``(B, n_log, ...)``), computed differently: ONE scan over time whose body is the
    period (:func:`build_period`) vectorised over the vehicles (``jax.vmap`` of the step
    inside the scan, not of the scan), so JAX batches the step once instead of a whole scan
    per fixed-point iteration over the carry. The step counter is shared by the batch (not
    batched): the reference, the delay line's slot and the log time are computed once per
    step for all vehicles. ``vehicles_last``: the carry and the batched inputs hold the
    vehicles on their last (contiguous) axis, so each component of a 3-vector is one
    contiguous row of the batch (docs/benchmarks.md, "Batch layout").
    """
    period = build_period(controller, cfg, with_noise)
    ax = -1 if vehicles_last else 0
    axes = batch_axes(batched, ax)
    per_vehicle = tuple(f.name for f in dataclasses.fields(LoopCarry) if f.name != "step")

    def rollout(inputs: FlightInputs) -> tuple[LoopCarry, LogRecord]:
        size = batch_size(inputs, batched)
        if vehicles_last:  # once per rollout: every batched input vehicle-last
            inputs = _map_fields(lambda a: jnp.moveaxis(a, 0, -1), inputs, batched)
        inputs = dataclasses.replace(
            inputs,
            vehicle=jax.vmap(prepare_vehicle, in_axes=ax, out_axes=ax)(inputs.vehicle)
            if "vehicle" in batched
            else prepare_vehicle(inputs.vehicle),
            perturbation=_prepared_perturbation(
                inputs.perturbation,
                jax.vmap(prepare_vehicle, in_axes=ax, out_axes=ax)
                if "perturbation" in batched
                else prepare_vehicle,
            ),
        )
        c0 = jax.vmap(
            lambda inp: initial_carry(controller, cfg, inp, with_noise),
            in_axes=(axes,),
            out_axes=ax,
            axis_size=size,
        )(inputs)
        c0 = dataclasses.replace(c0, step=jnp.int32(0))  # shared by the whole batch
        carry_ax = dataclasses.replace(c0, **{f: ax for f in per_vehicle}, step=None)
        unravel_box: list[Any] = []  # filled while the period is traced (once)

        def one(c: LoopCarry, inp: FlightInputs) -> tuple[LoopCarry, Array, Array]:
            c, rec = period(c, inp)
            return c, *_flat_record(rec, unravel_box)

        vperiod = jax.vmap(one, in_axes=(carry_ax, axes), out_axes=(carry_ax, 0, 0))
        block = logged_block(lambda c: vperiod(c, inputs), cfg.log_every)
        carry, (rows, sat) = jax.lax.scan(block, c0, None, length=cfg.n_log)
        unravel = jax.vmap(jax.vmap(unravel_box[0]))
        log = unravel(jnp.swapaxes(rows, 0, 1))
        log = log._replace(saturation=jnp.swapaxes(sat, 0, 1) / cfg.log_every)
        carry = dataclasses.replace(carry, step=jnp.broadcast_to(carry.step, (size,)))
        if vehicles_last:
            carry = _map_fields(lambda a: jnp.moveaxis(a, -1, 0), carry, per_vehicle)
        return carry, log

    return rollout
