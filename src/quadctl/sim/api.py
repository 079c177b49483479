"""``simulate`` and ``simulate_batch``: the public entry points of the simulator.

Both run in float64 (inside ``jax.enable_x64(True)``, so importing quadctl changes no
global JAX setting), or in float32 when ``SimConfig.precision == "float32"`` (inside
``jax.enable_x64(False)``, every input cast to float32: a deliberate override of the
float64 the constructors produce) and reuse one compiled rollout per (controller, config, batch
layout).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from quadctl.controllers import get_controller
from quadctl.controllers.base import Controller
from quadctl.controllers.gains import gains_to_dict, validate_gains
from quadctl.core.errors import QuadctlError
from quadctl.core.lie import quats_to_euler_zyx, unwrap_time
from quadctl.dynamics.rigid_body import Disturbance, no_disturbance
from quadctl.dynamics.state import PlantState, flying_start
from quadctl.runtime.export_cache import ExportedFunction
from quadctl.sensors.sensors import SensorNoise
from quadctl.sim.assess import DEFAULT_CRITERIA, ControlCriteria, with_assessment
from quadctl.sim.config import SimConfig, check_work
from quadctl.sim.loop import (
    INPUT_NAMES,
    FlightInputs,
    batch_axes,
    batch_size,
    build_batched_rollout,
    build_rollout,
)
from quadctl.sim.perturbation import Perturbation, with_dryden
from quadctl.sim.result import SimResult
from quadctl.vehicle.params import VehicleParams, list_presets, load_vehicle

_ARGS = INPUT_NAMES
"""The names a batch can be vectorised over: the fields of :class:`FlightInputs`."""


DEFAULT_CHUNK = 250
"""Vehicles per device flown at a time by :func:`simulate_batch` (``chunk=None``).

A batch larger than this is flown as a loop over chunks of this many vehicles (``jax.lax.map``
over chunks, each one scan over time of the vectorised step) whose working set stays in the
CPU's cache, instead of all vehicles at once. docs/benchmarks.md ("Batch layout") has the
measurement behind the value."""


BATCH_LAYOUTS = ("vehicles-first", "vehicles-last", "vmap-of-scan")
"""How a batch is laid out (:func:`compiled_rollout`): one scan over time whose step is
vectorised over the vehicles, held on the last (contiguous) or first axis of every carried
array (:func:`quadctl.sim.loop.build_batched_rollout`); or ``jax.vmap`` of the whole
single-vehicle rollout (the reference the others are tested against). The first is the
default: JAX's batching rules move the vehicle axis to the front of most operations
anyway, so the vehicles-last carry costs transposes (docs/benchmarks.md, "Batch layout")."""


@functools.lru_cache(maxsize=64)
def compiled_rollout(
    controller: Controller,
    cfg: SimConfig,
    with_noise: bool,
    batched: tuple[str, ...] = (),
    chunk: int = 0,
    devices: int = 1,
    layout: str = "vehicles-first",
) -> Any:
    """Return the jitted ``rollout(FlightInputs)`` for a controller and config.

    ``batched`` names which fields of the :class:`quadctl.sim.loop.FlightInputs` (``x0,
    vehicle, gains, reference, disturbance, noise, key, perturbation``) carry a leading
    batch axis. ``chunk > 0`` flies the batch (each device's
    share of it) ``chunk`` vehicles at a time (a ``jax.lax.map`` over chunks); ``0`` flies it
    all at once. ``layout``: one of :data:`BATCH_LAYOUTS`. The caller places the arguments
    split over ``devices`` local devices (see :func:`_shard_batch`); the batch then runs one
    share per device (``jax.shard_map``). Cached: a second call with the same settings
    reuses the compiled function (JAX compiles once per new argument shape).
    """
    from quadctl.runtime.compilation_cache import enable_compilation_cache

    enable_compilation_cache()  # before the first compilation (opt-out: QUADCTL_CACHE_DIR=off)
    if not batched:
        return jax.jit(build_rollout(controller, cfg, with_noise))
    unknown = set(batched) - set(_ARGS)
    if unknown:
        raise QuadctlError(f"cannot batch over {sorted(unknown)}; choose from {_ARGS}")
    if layout not in BATCH_LAYOUTS:
        raise QuadctlError(f"unknown batch layout {layout!r}; choose from {BATCH_LAYOUTS}")
    batched = tuple(batched)
    if layout == "vmap-of-scan":
        fn = jax.vmap(build_rollout(controller, cfg, with_noise), in_axes=(batch_axes(batched),))
    else:
        fn = build_batched_rollout(
            controller, cfg, with_noise, batched, vehicles_last=layout == "vehicles-last"
        )
    fn = _chunked(fn, batched, chunk)
    if devices > 1:
        fn = _per_device(fn, batched, devices)
    return jax.jit(fn)


def _chunked(fn: Any, batched: tuple[str, ...], chunk: int) -> Any:
    """``fn`` (batched) flown ``chunk`` vehicles at a time: a ``jax.lax.map`` over chunks.

    A batch of ``n`` becomes ``ceil(n / chunk)`` chunks of equal size, the last padded with
    copies of the last vehicle (flown and dropped); ``chunk <= 0``: ``fn`` itself.
    """
    if chunk <= 0:
        return fn

    def chunked(inputs: FlightInputs) -> Any:
        n = batch_size(inputs, batched)
        count = -(-n // chunk)
        size = -(-n // count)
        pad = count * size - n
        if count == 1:
            return fn(inputs)

        def split(a: Any) -> Any:
            if pad:
                a = jnp.concatenate([a, jnp.broadcast_to(a[-1:], (pad,) + a.shape[1:])])
            return a.reshape((count, size) + a.shape[1:])

        chunks = {n: jax.tree_util.tree_map(split, getattr(inputs, n)) for n in batched}

        def one(chunk_fields: dict[str, Any]) -> Any:
            return fn(dataclasses.replace(inputs, **chunk_fields))

        out = jax.lax.map(one, chunks)
        return jax.tree_util.tree_map(lambda a: a.reshape((count * size,) + a.shape[2:])[:n], out)

    return chunked


def _per_device(fn: Any, batched: tuple[str, ...], devices: int) -> Any:
    """``fn`` run on each device's share of the batch axis (``jax.shard_map``)."""
    from jax.sharding import Mesh, PartitionSpec

    mesh = Mesh(np.array(jax.local_devices()[:devices]), ("batch",))
    specs = FlightInputs(
        **{n: PartitionSpec("batch") if n in batched else PartitionSpec() for n in _ARGS}
    )
    return jax.shard_map(
        fn, mesh=mesh, in_specs=(specs,), out_specs=PartitionSpec("batch"), check_vma=False
    )


def _batch_size(inputs: FlightInputs, batched: tuple[str, ...]) -> int | None:
    for name in _ARGS:
        if name in batched:
            leaves = jax.tree_util.tree_leaves(getattr(inputs, name))
            if leaves:
                return int(np.shape(leaves[0])[0])
    return None


def _shard_count(n: int | None) -> int:
    """Return how many local devices a batch of ``n`` is split over (1: not split).

    All devices (e.g. several CPU host devices, see
    :func:`quadctl.runtime.xla_flags.enable_fast_cpu_loops`) when ``n`` divides evenly over them;
    XLA then runs one share per device, i.e. per core.
    """
    count = len(jax.local_devices())
    return count if count > 1 and n is not None and n % count == 0 else 1


def batch_layout(n: int, chunk: int | None = None) -> tuple[int, int]:
    """Return ``(chunk, devices)`` for a batch of ``n`` vehicles as :func:`simulate_batch` flies it.

    ``devices``: the local devices the batch is split over; ``chunk``: vehicles per device
    flown at a time (0: all at once). ``chunk=None`` asks for :data:`DEFAULT_CHUNK`.
    """
    devices = _shard_count(n)
    per_device = DEFAULT_CHUNK if chunk is None else int(chunk)
    return (per_device if 0 < per_device < n // devices else 0), devices


def _shard_batch(inputs: FlightInputs, batched: tuple[str, ...], devices: int) -> FlightInputs:
    """Place the batch axis split over ``devices`` local devices, the rest replicated."""
    if devices < 2:
        return inputs
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.local_devices()[:devices]), ("batch",))
    split = NamedSharding(mesh, PartitionSpec("batch"))
    whole = NamedSharding(mesh, PartitionSpec())
    placed = {}
    for name in _ARGS:
        sharding = split if name in batched else whole
        placed[name] = jax.tree_util.tree_map(
            lambda leaf, s=sharding: jax.device_put(leaf, s), getattr(inputs, name)
        )
    return FlightInputs(**placed)


@functools.lru_cache(maxsize=1)
def _no_disturbance_np() -> Disturbance:
    """:func:`no_disturbance` as numpy arrays, built once (no eager JAX work per call)."""
    return jax.tree_util.tree_map(np.asarray, no_disturbance())


def _flying_start_fields(vehicle: VehicleParams, reference: Any) -> tuple[Any, ...]:
    x0 = flying_start(vehicle, reference)
    return tuple(getattr(x0, f.name) for f in dataclasses.fields(PlantState))


_flying_start_exported = ExportedFunction(_flying_start_fields, "flying_start", exportable=True)


def _flying_start(vehicle: VehicleParams, reference: Any) -> PlantState:
    """Return :func:`flying_start`, compiled once per reference type and exported.

    No tracing in a process with a filled cache (evaluating ``reference.at`` op by op costs
    more than a whole short flight).
    """
    return PlantState(*_flying_start_exported(vehicle, reference))


def _check_finite(tree: Any, what: str) -> None:
    if all(
        np.asarray(a).dtype.kind != "f" or np.isfinite(a).all()
        for a in jax.tree_util.tree_leaves(tree)
    ):
        return
    for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
        a = np.asarray(leaf)
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise QuadctlError(f"{what}: non-finite value in {jax.tree_util.keystr(path)}")


def _as_float(tree: Any, dtype: Any) -> Any:
    """Cast floating leaves to ``dtype`` (float64, or float32 in the float32 mode)."""

    def cast(a: Any) -> Any:
        # numpy stays numpy (the compiled rollout takes it as is; one device transfer per
        # call instead of one eager JAX operation per leaf); JAX arrays change only if needed
        if type(a) is np.ndarray:  # the usual leaf, quickly
            return a.astype(dtype) if a.dtype.kind == "f" and a.dtype != dtype else a
        if isinstance(a, jax.Array):
            floating = jnp.issubdtype(a.dtype, jnp.floating)
            return a.astype(dtype) if floating and a.dtype != dtype else a
        a = np.asarray(a)
        return a.astype(dtype, copy=False) if np.issubdtype(a.dtype, np.floating) else a

    return jax.tree_util.tree_map(cast, tree)


def _as_f64(tree: Any) -> Any:
    """Cast floating leaves to float64 (inputs built outside the x64 context are float32)."""
    return _as_float(tree, jnp.float64)


def _dtype(cfg: SimConfig) -> Any:
    return np.float32 if cfg.precision == "float32" else np.float64


_PACKED = (
    ("t", 1),
    ("pos_E", 3),
    ("vel_E", 3),
    ("quat_wxyz", 4),
    ("omega_B", 3),
    ("rotor_speed", 4),
    ("meas_pos_E", 3),
    ("meas_vel_E", 3),
    ("meas_quat_wxyz", 4),
    ("meas_omega_B", 3),
    ("ref_pos_E", 3),
    ("ref_vel_E", 3),
    ("ref_euler", 3),
    ("euler_des", 3),
    ("wrench", 4),
    ("throttle", 4),
    ("saturation", 1),
)
"""Columns of a single run's packed log row (:func:`_single_run`): field, width."""
_DERIVED = (("euler", 3), ("meas_euler", 3), ("set_point_error_deg", 1))
"""Columns the float64 single run adds: Euler angles (wrapped) and the set-point error."""


def _over_leading(fn: Any, a: Any, width: int) -> Any:
    """``fn`` of one sample (last axis) vmapped over every leading axis of ``a``."""
    flat = jnp.reshape(a, (-1, a.shape[-1]))
    return jnp.reshape(jax.vmap(fn)(flat), a.shape[:-1] + (width,))


def _log_fields(carry: Any, log: Any, cfg: SimConfig) -> tuple[dict[str, Any], tuple[Any, ...]]:
    """Return the logged fields a :class:`SimResult` holds and the run summary, traced.

    In float64, the Euler angles of the true and measured attitude and the attitude error
    angle the status judgement reads (:func:`quadctl.sim.assess.set_point_error_deg`) are
    computed here too (the same functions, vmapped), instead of by separate host calls
    (each a compilation of its own in a new process). The summary is (status, t_event,
    saturation time).
    """
    from quadctl.core.lie import euler_zyx_to_quat_wxyz, quat_wxyz_to_euler_zyx

    x, m = log.x, log.meas
    fields = {
        "t": log.t,
        "pos_E": x.pos_E,
        "vel_E": x.vel_E,
        "quat_wxyz": x.quat_wxyz,
        "omega_B": x.omega_B,
        "rotor_speed": x.rotor_speed,
        "meas_pos_E": m.pos_E,
        "meas_vel_E": m.vel_E,
        "meas_quat_wxyz": m.quat_wxyz,
        "meas_omega_B": m.omega_B,
        "ref_pos_E": log.ref_pos_E,
        "ref_vel_E": log.ref_vel_E,
        "ref_euler": log.ref_euler,
        "euler_des": log.euler_des,
        "wrench": log.wrench,
        "throttle": log.throttle,
        "saturation": log.saturation,
    }
    if cfg.precision == "float64":
        fields["euler"] = _over_leading(quat_wxyz_to_euler_zyx, x.quat_wxyz, 3)
        fields["meas_euler"] = _over_leading(quat_wxyz_to_euler_zyx, m.quat_wxyz, 3)
        des = log.ref_euler if cfg.attitude_only else log.euler_des
        q_ref = _over_leading(euler_zyx_to_quat_wxyz, des, 4)
        dot = jnp.abs(jnp.sum(q_ref * x.quat_wxyz, axis=-1))  # assess.attitude_error_angle
        fields["set_point_error_deg"] = jnp.degrees(2.0 * jnp.arccos(jnp.clip(dot, 0.0, 1.0)))
    return fields, (carry.status, carry.t_event, carry.sat_time)


def _layout(cfg: SimConfig) -> tuple[tuple[str, int], ...]:
    return _PACKED + (_DERIVED if cfg.precision == "float64" else ())


def _log_columns(carry: Any, log: Any, cfg: SimConfig) -> tuple[Any, Any]:
    """One run's log as one (k, N) array (a row per column) and its summary.

    Traced inside the compiled call (:func:`_log_fields`), so the host gets one array
    instead of one per field. The summary is (status, t_event, sat_time), in the log's dtype.
    """
    fields, (status, t_event, sat_time) = _log_fields(carry, log, cfg)
    dtype = log.x.pos_E.dtype
    n = log.t.shape[0]
    # one row per column (k, N): each field is then a contiguous block, read as its transpose
    cols = [jnp.reshape(fields[k], (n, w)).T.astype(dtype) for k, w in _layout(cfg)]
    return jnp.concatenate(cols), jnp.stack([status.astype(dtype), t_event, sat_time])


def _batch_outputs(carry: Any, log: Any, cfg: SimConfig) -> tuple[Any, ...]:
    """Return a batch's fields (in :func:`_layout` order) and summary as a flat tuple."""
    fields, summary = _log_fields(carry, log, cfg)
    return tuple(fields[k] for k, _ in _layout(cfg)) + summary


def _result(
    cols: dict[str, np.ndarray], summary: Any, meta: dict[str, Any]
) -> tuple[SimResult, np.ndarray | None]:
    """Return the :class:`SimResult` of the call's fields and the set-point error (or None)."""
    att = cols.pop("set_point_error_deg", None)
    if cols["t"].ndim == 2:
        cols["t"] = cols["t"][0]
    if "euler" not in cols:
        cols["euler"] = quats_to_euler_zyx(cols["quat_wxyz"])
        cols["meas_euler"] = quats_to_euler_zyx(cols["meas_quat_wxyz"])
    cols["euler"] = unwrap_time(cols["euler"])
    cols["meas_euler"] = unwrap_time(cols["meas_euler"])
    status, t_event, sat_time = (np.asarray(v) for v in summary)
    result = SimResult(
        **cols, status=status.astype(np.int32), t_event=t_event, saturation_time=sat_time, meta=meta
    )
    return result, att


@functools.lru_cache(maxsize=1)
def _shipped() -> dict[str, Controller]:
    from quadctl.controllers import _registry

    return _registry()


@functools.lru_cache(maxsize=64)
def _single_run(controller: Controller, cfg: SimConfig, with_noise: bool) -> Any:
    """Return the single run's compiled call: the rollout and its packed log (one output).

    Its argument is :func:`compiled_rollout`'s, with the seed instead of the key and
    (float64) ``x0=None`` for a flying start (:func:`flying_start`, computed inside).

    An :class:`quadctl.runtime.export_cache.ExportedFunction` around :func:`compiled_rollout`:
    exported to the cache folder when the controller is a shipped one (its code is then
    quadctl's source), so a later process runs it without tracing.
    """
    rollout = compiled_rollout(controller, cfg, with_noise)

    def run(inputs: FlightInputs) -> Any:
        x0 = inputs.x0
        if x0 is None:
            x0 = flying_start(inputs.vehicle, inputs.reference)
        key = jax.random.PRNGKey(inputs.key)  # traced: no eager JAX work per process
        return _log_columns(*rollout(dataclasses.replace(inputs, x0=x0, key=key)), cfg)

    shipped = _shipped().get(controller.name) == controller
    key = f"single {controller.name} {cfg!r} noise={with_noise}"
    return ExportedFunction(run, key, exportable=shipped)


def _unpack(packed: Any, summary: Any, meta: dict[str, Any]) -> tuple[SimResult, Any]:
    """Return the :class:`SimResult` of a packed single run and its set-point error (or None).

    The time histories are views of the one transferred array (no copies).
    """
    packed, summary = jax.device_get((packed, summary))  # one transfer of each
    derived = packed.shape[0] > sum(w for _, w in _PACKED)
    cols: dict[str, np.ndarray] = {}
    i = 0
    for name, w in _PACKED + (_DERIVED if derived else ()):
        cols[name] = packed[i] if w == 1 else packed[i : i + w].T
        i += w
    return _result(cols, summary, meta)


@functools.lru_cache(maxsize=64)
def _batch_run(
    controller: Controller,
    cfg: SimConfig,
    with_noise: bool,
    batched: tuple[str, ...],
    chunk: int,
    devices: int,
) -> Any:
    """Return a batch's compiled call (:func:`compiled_rollout`, then :func:`_batch_outputs`).

    Its argument is :func:`compiled_rollout`'s with the seed (or array of seeds, ``key``
    batched) instead of the key.

    Exported like :func:`_single_run` when the controller is a shipped one.
    """
    rollout = compiled_rollout(controller, cfg, with_noise, batched, chunk, devices)
    make_key = jax.vmap(jax.random.PRNGKey) if "key" in batched else jax.random.PRNGKey

    def run(inputs: FlightInputs) -> tuple[Any, ...]:
        inputs = dataclasses.replace(inputs, key=make_key(inputs.key))  # seed(s) to key(s)
        return _batch_outputs(*rollout(inputs), cfg)

    shipped = _shipped().get(controller.name) == controller
    key = f"batch {controller.name} {cfg!r} noise={with_noise} {batched} {chunk} {devices}"
    return ExportedFunction(run, key, exportable=shipped)


def _first(tree: Any) -> Any:
    return jax.tree_util.tree_map(
        lambda a: a[0] if hasattr(a, "shape") else jnp.asarray(a)[0], tree
    )


def _shapes(tree: Any) -> Any:
    return jax.tree_util.tree_map(lambda a: (tuple(np.shape(a)), jnp.result_type(a).kind), tree)


_CONTRACT_CHECKED: set[Any] = set()
"""Signatures (controller, rate, mode, tree structure, shapes and dtypes) already checked."""


def _signature(tree: Any) -> Any:
    leaves, treedef = jax.tree_util.tree_flatten(tree)

    def dtype(a: Any) -> str:
        return str(a.dtype) if hasattr(a, "dtype") else type(a).__name__

    return treedef, tuple((np.shape(a), dtype(a)) for a in leaves)


def check_contract(
    ctrl: Controller,
    vehicle: VehicleParams,
    gains: Any,
    x0: PlantState,
    reference: Any,
    cfg: SimConfig,
) -> None:
    """Trace one update of ``ctrl`` abstractly (``jax.eval_shape``) and check the contract.

    The update must return a ``ControlOutput`` whose wrench is a float array of shape (4,),
    ``euler_des`` a float array of shape (3,), ``status`` an integer scalar, and whose state
    has the structure and shapes of ``init``'s. Arguments are single (unbatched) values.
    The check depends only on the arguments' structure, shapes and dtypes, so a signature
    that passed once is not traced again (tracing the law costs more than a short flight).

    Raises
    ------
    ControllerError
        If ``init`` or ``update`` raises (also ``SystemExit``) or the output breaks the
        contract; one line naming the controller.
    """
    try:
        key = (
            ctrl,
            cfg.control_period,
            cfg.attitude_only,
            _signature((gains, vehicle, x0, reference)),
        )
        hash(key)
    except TypeError:  # unhashable static data in a user's pytree: check every time
        key = None
    if key is not None and key in _CONTRACT_CHECKED:
        return
    _check_contract_traced(ctrl, vehicle, gains, x0, reference, cfg)
    if key is not None:
        if len(_CONTRACT_CHECKED) >= 4096:  # bounded, like the compiled rollouts' cache
            _CONTRACT_CHECKED.clear()
        _CONTRACT_CHECKED.add(key)


def _check_contract_traced(
    ctrl: Controller,
    vehicle: VehicleParams,
    gains: Any,
    x0: PlantState,
    reference: Any,
    cfg: SimConfig,
) -> None:
    from quadctl.controllers.base import ControllerError
    from quadctl.core.signals import ControlOutput, Measurement

    name = ctrl.name

    def one(g: Any, veh: VehicleParams, x: PlantState, ref: Any) -> Any:
        meas = Measurement(pos_E=x.pos_E, vel_E=x.vel_E, quat_wxyz=x.quat_wxyz, omega_B=x.omega_B)
        state = ctrl.init(g, veh)
        out = ctrl.update(
            jnp.asarray(0.0),
            meas,
            ref.at(jnp.asarray(0.0)),
            state,
            g,
            veh,
            dt=cfg.control_period,
            attitude_only=cfg.attitude_only,
        )
        return state, out

    try:
        state, out = jax.eval_shape(one, gains, vehicle, x0, reference)
    except (KeyboardInterrupt, MemoryError):
        raise
    except BaseException as exc:  # a user's law: one line, never a JAX traceback
        what = "called sys.exit" if isinstance(exc, SystemExit) else f"raised {type(exc).__name__}"
        text = str(exc).strip().splitlines()
        detail = f": {text[0][:200]}" if text else ""
        raise ControllerError(f"controller '{name}': init() or update() {what}{detail}") from None
    if not isinstance(out, ControlOutput):
        raise ControllerError(
            f"controller '{name}': update() must return a ControlOutput, got {type(out).__name__}"
        )
    for field, shape, kinds in (
        ("wrench", (4,), "f"),
        ("euler_des", (3,), "f"),
        ("status", (), "iu"),
    ):
        leaf = getattr(out, field)
        got = tuple(getattr(leaf, "shape", ()))
        kind = np.dtype(getattr(leaf, "dtype", np.float64)).kind
        if got != shape or kind not in kinds:
            want = "an integer scalar" if field == "status" else f"a float array of shape {shape}"
            raise ControllerError(
                f"controller '{name}': update() returned {field} of shape {got} and dtype "
                f"{getattr(leaf, 'dtype', '?')}; the contract is {want}"
            )
    if _shapes(out.state) != _shapes(state):
        raise ControllerError(
            f"controller '{name}': update() returned a state that does not match init()'s "
            "structure and shapes"
        )


@functools.lru_cache(maxsize=8)
def _preset_vehicle_cached(name: str) -> VehicleParams:
    return load_vehicle(name)


def _preset_vehicle(name: str) -> VehicleParams:
    """Return a shipped preset, parsed once per process (a copy: its array leaves are mutable)."""
    return jax.tree_util.tree_map(np.copy, _preset_vehicle_cached(name))


@functools.lru_cache(maxsize=1)
def _preset_names() -> tuple[str, ...]:
    """Return the shipped vehicle presets (package data: listed once per process)."""
    return tuple(list_presets())


@functools.lru_cache(maxsize=64)
def _config_dict(cfg: SimConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def _prepare(
    controller: str | Controller, vehicle: str | VehicleParams, gains: Any
) -> tuple[Controller, VehicleParams, Any]:
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    if isinstance(vehicle, str) and vehicle in _preset_names():
        veh = _preset_vehicle(vehicle)
    else:
        veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    g = (
        _default_gains(ctrl, str(veh.name), gains)
        if gains is None or isinstance(gains, str)
        else gains
    )
    return ctrl, veh, g


def _default_gains(ctrl: Controller, vehicle_name: str, given: str | None) -> Any:
    """Return the gain set a run flies when ``gains`` is None or a name, as ``quadctl simulate``.

    None: the shipped tuned set ``<controller>-tuned`` on ``flyart``, else the preset;
    ``"thesis"``: the preset (the thesis tables); any other string: a shipped gain preset
    name or a gains file (:func:`quadctl.controllers.gain_presets.default_gains_name`).
    """
    from quadctl.controllers.gain_presets import default_gains_name, resolve_gains_path

    name = default_gains_name(ctrl.name, vehicle_name, given)
    if name is None:
        return ctrl.default_gains()
    if given is None and _registered(ctrl.name) is not ctrl:
        return ctrl.default_gains()  # a user's record that shadows no shipped tuned set
    return _load_gains_cached(ctrl.name, str(resolve_gains_path(name)))


def _registered(name: str) -> Controller | None:
    """Return the registered controller called ``name``, or None."""
    try:
        return get_controller(name)
    except QuadctlError:
        return None


@functools.lru_cache(maxsize=64)
def _load_gains_cached(controller: str, path: str) -> Any:
    """Read a gains file once per process (gain leaves are immutable numpy scalars)."""
    from quadctl.controllers.gains import load_gains

    return load_gains(controller, path)


def simulate(
    controller: str | Controller,
    reference: Any,
    *,
    vehicle: str | VehicleParams = "flyart",
    gains: Any = None,
    x0: PlantState | None = None,
    config: SimConfig | None = None,
    disturbance: Any = None,
    noise: SensorNoise | None = None,
    seed: int = 0,
    meta: dict[str, Any] | None = None,
    perturbation: Perturbation | None = None,
    criteria: ControlCriteria | None = None,
) -> SimResult:
    """Fly one closed-loop run.

    Parameters
    ----------
    controller
        Registry name (``quadctl controllers`` lists them) or a ``Controller``.
    reference
        A reference pytree with ``at(t) -> Reference`` (see ``quadctl.references``).
    vehicle
        Preset name, TOML path or ``VehicleParams``.
    gains
        Gain set of the controller's type, or a name: a shipped gain preset
        (``"pid-tuned"``), a gains file, or ``"thesis"`` (the controller's preset, the
        thesis tables). Default (None): the same set as ``quadctl simulate``, i.e. the
        shipped tuned set ``<controller>-tuned`` on ``flyart`` (tuned for it, its header
        says how), else the preset.
    x0
        Initial plant state; default level with rotors at hover speed at the reference's
        position and velocity at t = 0 (a flying start).
    config
        ``SimConfig`` (rates, delay, duration, logging, attitude-only mode).
    disturbance
        The disturbance channel: one disturbance record or a tuple of them, each of a
        registered kind (a step force and moment ``Disturbance``, a
        ``quadctl.sim.disturbances.WindField``, or a kind of the user's registered with
        ``quadctl.sim.disturbances.register_disturbance``); default none.
    noise
        Sensor noise standard deviations; default noise-free.
    seed
        PRNG seed of the noise (and of the turbulence).
    meta
        Extra settings to record in the result (scenario name, ...).
    perturbation
        Wind (with drag), faults, a run-time sensor delay (``quadctl.sim.perturbation``);
        default none (the nominal loop).
    criteria
        Thresholds of the ``lost_control`` / ``unstable`` statuses
        (:class:`quadctl.sim.assess.ControlCriteria`); default the documented ones.

    Returns
    -------
    SimResult
        Time histories, status (never silent NaN; judged by :func:`quadctl.sim.assess.assess`,
        the reason in ``meta["status_reason"]``) and settings.
    """
    ctrl, veh, g = _prepare(controller, vehicle, gains)
    cfg = config or SimConfig()
    if not isinstance(g, ctrl.gains_type):
        raise QuadctlError(
            f"gains of type {type(g).__name__} do not fit controller '{ctrl.name}' "
            f"({ctrl.gains_type.__name__})"
        )
    validate_gains(g, f"gains of '{ctrl.name}'")
    check_work(cfg, 1)
    dtype = _dtype(cfg)
    dist = _no_disturbance_np() if disturbance is None else disturbance
    with jax.enable_x64(True):
        if x0 is None and cfg.precision != "float64":  # float64 runs start inside the call
            x0 = jax.device_get(_flying_start(veh, reference))
        pert = with_dryden(perturbation, cfg.dt)  # the Dryden filters on the host
    _check_finite((x0, reference, dist), "simulation input")
    with jax.enable_x64(cfg.precision == "float64"):
        inputs = FlightInputs(
            *_as_float((x0, veh, g, reference, dist, noise or SensorNoise()), dtype),
            key=_seed(seed, dtype),
            perturbation=_as_float(pert, dtype),
        )
        run = _single_run(ctrl, cfg, noise is not None)
        call, leaves, _ = run.lookup(inputs)
        if call is None:  # to be traced (not in memory, not exported): check the contract first
            with jax.enable_x64(True):
                one = _as_f64(inputs)
                x = (
                    one.x0
                    if x0 is not None
                    else jax.eval_shape(flying_start, one.vehicle, one.reference)
                )
                check_contract(ctrl, one.vehicle, one.gains, x, one.reference, cfg)
            rows, summary = run(inputs)
        else:
            rows, summary = call(*leaves)
        info = {
            "controller": ctrl.name,
            "vehicle": veh.name,
            "gains": gains_to_dict(g),
            "config": dict(_config_dict(cfg)),  # its values are numbers, strings, None
            "noise": None
            if noise is None
            else {k: float(v) for k, v in dataclasses.asdict(noise).items()},
            **(meta or {}),
        }
        result, att = _unpack(rows, summary, info)
    return with_assessment(result, cfg.attitude_only, criteria or DEFAULT_CRITERIA, att)


def _seed(seed: Any, dtype: Any) -> np.ndarray:
    """Return the PRNG seed as the integer array the compiled single run makes its key of."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise QuadctlError(f"seed must be an integer, got {seed!r}")
    return np.asarray(seed, dtype=np.int64 if np.dtype(dtype) == np.float64 else np.int32)


def simulate_batch(
    controller: str | Controller,
    reference: Any,
    *,
    batched: Sequence[str],
    vehicle: str | VehicleParams = "flyart",
    gains: Any = None,
    x0: PlantState | None = None,
    config: SimConfig | None = None,
    disturbance: Any = None,
    noise: SensorNoise | None = None,
    seed: int | np.ndarray = 0,
    meta: dict[str, Any] | None = None,
    perturbation: Perturbation | None = None,
    criteria: ControlCriteria | None | bool = None,
    chunk: int | None = None,
) -> SimResult:
    """Fly a batch of runs in one compiled call.

    Same parameters as :func:`simulate`, plus ``batched``: the names among ``x0``,
    ``vehicle``, ``gains``, ``reference``, ``disturbance``, ``noise``, ``key`` whose
    leaves carry a leading batch axis (stack single values with
    ``jax.tree_util.tree_map(lambda *a: np.stack(a), *items)``). ``x0`` must be given when
    it is batched. With ``key`` batched, ``seed`` is an array of seeds. Each run is judged
    as in :func:`simulate` (``criteria=False`` skips that, for callers that cut the runs
    to shorter durations first and judge them then, as campaigns do). The batch is split
    evenly over the local devices when its size divides over them; ``chunk`` vehicles per
    device are flown at a time (default :data:`DEFAULT_CHUNK`; ``0``: all at once).
    Chunks change the numbers only at round-off (tested to 1e-12).
    """
    ctrl, veh, g = _prepare(controller, vehicle, gains)
    cfg = config or SimConfig()
    b = tuple(sorted(set(batched)))
    if not isinstance(g, ctrl.gains_type):
        raise QuadctlError(
            f"gains of type {type(g).__name__} do not fit controller '{ctrl.name}' "
            f"({ctrl.gains_type.__name__})"
        )
    validate_gains(g, f"gains of '{ctrl.name}'")  # every member of a batch of gain sets
    with jax.enable_x64(True):
        if x0 is None:
            if "reference" in b:
                raise QuadctlError("give x0 when the reference is batched")
            x0 = _flying_start(veh, reference)
        dist = _no_disturbance_np() if disturbance is None else disturbance
        _check_finite((x0, reference, dist, g), "simulation input")
        seeds = np.asarray(seed, dtype=np.int64) if "key" in b else int(seed)  # keys: in the call
        inputs = FlightInputs(
            *_as_f64((x0, veh, g, reference, dist, noise or SensorNoise())),
            key=seeds,
            perturbation=_as_f64(with_dryden(perturbation, cfg.dt)),  # Dryden on the host
        )
        check_work(cfg, _batch_size(inputs, b) or 1)
    with jax.enable_x64(cfg.precision == "float64"):
        dtype = _dtype(cfg)
        seeds = _seed(seeds, dtype) if "key" not in b else seeds.astype(_seed(0, dtype).dtype)
        cast = dataclasses.replace(_as_float(inputs, dtype), key=seeds)
        chunk_size, devices = batch_layout(_batch_size(cast, b) or 1, chunk)
        cast = _shard_batch(cast, b, devices)
        run = _batch_run(ctrl, cfg, noise is not None, b, chunk_size, devices)
        call, leaves, _ = run.lookup(cast)
        if call is None:  # to be traced (not in memory, not exported): check the contract first
            with jax.enable_x64(True):
                one = FlightInputs(
                    **{
                        n: _first(getattr(inputs, n)) if n in b else getattr(inputs, n)
                        for n in _ARGS
                    }
                )
                check_contract(ctrl, one.vehicle, one.gains, one.x0, one.reference, cfg)
            out = jax.device_get(run(cast))
        else:  # exported: no tracing in a process with a filled cache
            out = jax.device_get(call(*leaves))
        info = {
            "controller": ctrl.name,
            "vehicle": veh.name,
            "batched": list(b),
            "config": dataclasses.asdict(cfg),
            **(meta or {}),
        }
        result, att = _result(dict(zip((k for k, _ in _layout(cfg)), out)), out[-3:], info)
        return (
            result
            if criteria is False
            else with_assessment(result, cfg.attitude_only, criteria or DEFAULT_CRITERIA, att)
        )
