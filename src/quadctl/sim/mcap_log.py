"""A run's log as an MCAP file for Foxglove and PlotJuggler (JSON messages, JSON schemas).

Every array of :class:`~quadctl.sim.result.SimResult` is written, one message per log
sample, with the sample time as the message time; the schema states the unit of every
field, and numbers are written as the shortest decimal that reads back to the same
float64 (Python's ``repr``), so :func:`read_mcap` returns the log bit-exactly. PlotJuggler
and Foxglove's plot panel address a field by its path, e.g. ``/quadctl/log`` then
``state.position.z`` or ``rotors.speed.1``.

=====================  ==========================  ==========================================
topic                  schema                      content
=====================  ==========================  ==========================================
/quadctl/log           quadctl.Log                 every log sample: ``state``,
                                                   ``measurement``, ``reference``, ``error``,
                                                   ``command``, ``rotors`` (see ``GROUPS``)
/quadctl/status        quadctl.Status              run status (one message, at the end)
/tf_static             foxglove.FrameTransform     world (z up) -> ned, once
/tf                    foxglove.FrameTransforms    ned -> base_link (FRD) and ned ->
                                                   reference, at ``viz_rate`` (100 Hz)
/pose                  foxglove.PoseInFrame        the vehicle's pose in ``ned``, likewise
/reference/path        foxglove.PosesInFrame       the whole reference path, once
=====================  ==========================  ==========================================

One message per sample carries every group because the ``mcap`` writer's cost is per
message (about 30 us): a 10 s flight logged at 1 kHz is then 10,000 messages, not 60,000.

The run's settings (controller, gains, scenario, vehicle, config) are an MCAP metadata
record named ``quadctl``. Frames: ``ned`` is the simulator's inertial frame (x North, y
East, z Down), ``world`` the same point with z up (x East, y North) so that Foxglove's
3D panel shows the ground below; ``base_link`` is the body frame (x forward, y right,
z down).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from quadctl.core.errors import QuadctlError
from quadctl.core.status import Status
from quadctl.runtime.outdir import atomic_write
from quadctl.sim.result import SimResult

PROFILE = ""
"""MCAP profile (none: JSON messages are self-describing through their schemas)."""


class Field(NamedTuple):
    """One group of message fields, read from one ``SimResult`` array."""

    key: str
    """JSON key of the group."""
    attr: str | None
    """SimResult array it comes from (None: computed, see ``_derived``)."""
    components: tuple[str, ...]
    """Keys of its components (empty: a scalar)."""
    unit: str
    """Unit of every component."""
    description: str
    """What it is (frame, convention)."""


_V = ("x", "y", "z")
_Q = ("w", "x", "y", "z")
_PQR = ("p", "q", "r")
_RPY = ("roll", "pitch", "yaw")
_ROT = ("1", "2", "3", "4")

GROUPS: dict[str, tuple[str, tuple[Field, ...]]] = {
    "state": (
        "true state",
        (
            Field("position", "pos_E", _V, "m", "true position, NED (z down)"),
            Field("velocity", "vel_E", _V, "m/s", "true velocity, NED"),
            Field("quaternion", "quat_wxyz", _Q, "1", "attitude, body to NED, scalar first"),
            Field("body_rates", "omega_B", _PQR, "rad/s", "body angular rates about x, y, z (FRD)"),
            Field("euler", "euler", _RPY, "rad", "ZYX Euler angles from the quaternion"),
        ),
    ),
    "measurement": (
        "the state as the controller saw it",
        (
            Field("position", "meas_pos_E", _V, "m", "measured (delayed, noisy) position, NED"),
            Field("velocity", "meas_vel_E", _V, "m/s", "measured velocity, NED"),
            Field("quaternion", "meas_quat_wxyz", _Q, "1", "measured attitude, scalar first"),
            Field("body_rates", "meas_omega_B", _PQR, "rad/s", "measured body rates (FRD)"),
            Field("euler", "meas_euler", _RPY, "rad", "measured ZYX Euler angles"),
        ),
    ),
    "reference": (
        "references",
        (
            Field("position", "ref_pos_E", _V, "m", "reference position, NED"),
            Field("velocity", "ref_vel_E", _V, "m/s", "reference velocity, NED"),
            Field("euler", "ref_euler", _RPY, "rad", "attitude reference (attitude-only runs)"),
            Field("euler_setpoint", "euler_des", _RPY, "rad", "set-point the inner loop tracked"),
        ),
    ),
    "error": (
        "tracking errors",
        (
            Field("position", None, _V, "m", "position minus reference position, NED"),
            Field("euler", None, _RPY, "rad", "set-point minus attitude, wrapped to (-pi, pi]"),
        ),
    ),
    "command": (
        "controller commands",
        (
            Field(
                "wrench",
                "wrench",
                ("thrust", "roll_moment", "pitch_moment", "yaw_moment"),
                "N | N m",
                "commanded thrust along -z_B [N] and body moments [N m]",
            ),
            Field("throttle", "throttle", _ROT, "1", "motor throttle commands"),
        ),
    ),
    "rotors": (
        "rotors",
        (
            Field("speed", "rotor_speed", _ROT, "rad/s", "rotor speeds"),
            Field(
                "saturation",
                "saturation",
                (),
                "1",
                "fraction of controller updates in this log interval whose command saturated",
            ),
        ),
    ),
}
"""Groups of a ``/quadctl/log`` message: description and fields (one source for the schema,
the writer and the reader)."""
LOG_TOPIC = "/quadctl/log"
STATUS_TOPIC = "/quadctl/status"


def _unit(f: Field, i: int) -> str:
    if f.unit == "N | N m":
        return "N" if i == 0 else "N m"
    return f.unit


def _group_schema(description: str, fields: tuple[Field, ...]) -> dict[str, Any]:
    props: dict[str, Any] = {}
    for f in fields:
        if not f.components:
            props[f.key] = {"type": "number", "description": f"{f.description} [{f.unit}]"}
            continue
        props[f.key] = {
            "type": "object",
            "description": f.description,
            "properties": {
                c: {"type": "number", "description": f"{f.key}.{c} [{_unit(f, i)}]"}
                for i, c in enumerate(f.components)
            },
            "required": list(f.components),
        }
    return {
        "type": "object",
        "description": description,
        "properties": props,
        "required": list(props),
    }


def log_schema() -> dict[str, Any]:
    """JSON Schema of a ``/quadctl/log`` message (units in every field's description)."""
    props: dict[str, Any] = {"t": {"type": "number", "description": "simulation time [s]"}}
    for g, (desc, fields) in GROUPS.items():
        props[g] = _group_schema(desc, fields)
    return {"title": "quadctl.Log", "type": "object", "properties": props, "required": list(props)}


_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0},
    },
}
_VEC3 = {"type": "object", "properties": {c: {"type": "number"} for c in _V}}
_QUAT = {"type": "object", "properties": {c: {"type": "number"} for c in ("x", "y", "z", "w")}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": _VEC3,
            "rotation": _QUAT,
        },
    },
    "foxglove.FrameTransforms": {
        "title": "foxglove.FrameTransforms",
        "description": "An array of FrameTransform messages",
        "type": "object",
        "properties": {
            "transforms": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "timestamp": _TIME,
                        "parent_frame_id": {"type": "string"},
                        "child_frame_id": {"type": "string"},
                        "translation": _VEC3,
                        "rotation": _QUAT,
                    },
                },
            }
        },
    },
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame",
        "description": "A timestamped pose for an object or reference frame in 3D space",
        "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
    },
    "foxglove.PosesInFrame": {
        "title": "foxglove.PosesInFrame",
        "description": "An array of timestamped poses for an object or reference frame in 3D space",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "poses": {"type": "array", "items": _POSE},
        },
    },
}
"""Foxglove's well-known schemas (subset of fields used), as JSON Schema."""

STATUS_SCHEMA = {
    "title": "quadctl.Status",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "time of the message [s]"},
        "status": {"type": "string", "description": "ok, diverged, singular or hit_ground"},
        "status_code": {"type": "integer"},
        "status_dtype": {"type": "string", "description": "numpy dtype of the status code"},
        "message": {"type": "string"},
        "t_event": {
            "type": ["number", "null"],
            "description": "time of the event [s], null when ok",
        },
        "saturation_time": {"type": "number", "description": "total time the mixer saturated [s]"},
    },
}

NED_IN_WORLD = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)
"""Rotation of ``ned`` in ``world`` (x, y, z, w): pi about (1, 1, 0)/sqrt(2), which maps
NED coordinates (x N, y E, z D) to (x E, y N, z up)."""


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _derived(res: SimResult, key: str) -> np.ndarray:
    if key == "position":
        return np.asarray(res.pos_E) - np.asarray(res.ref_pos_E)
    return _wrap(np.asarray(res.euler_des) - np.asarray(res.euler))


def _columns(res: SimResult) -> np.ndarray:
    """All numbers of every log message, in template order, (N, n_numbers)."""
    cols = [np.asarray(res.t, dtype=float)[:, None]]
    for _, fields in GROUPS.values():
        for f in fields:
            a = (
                _derived(res, f.key)
                if f.attr is None
                else np.asarray(getattr(res, f.attr), dtype=float)
            )
            cols.append(a.reshape(a.shape[0], -1))
    return np.concatenate(cols, axis=1)


def _template() -> str:
    """Return a %-format template of one log message: every number a ``%r`` (exact float repr)."""
    groups = []
    for g, (_, fields) in GROUPS.items():
        parts = []
        for f in fields:
            if f.components:
                inner = ",".join(f'"{c}":%r' for c in f.components)
                parts.append(f'"{f.key}":{{{inner}}}')
            else:
                parts.append(f'"{f.key}":%r')
        groups.append(f'"{g}":{{' + ",".join(parts) + "}")
    return '{"t":%r,' + ",".join(groups) + "}"


def _ns(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def _stamp(ns: int) -> str:
    return f'{{"sec":{ns // 1_000_000_000},"nsec":{ns % 1_000_000_000}}}'


def write_mcap(result: SimResult, path: str | Path, viz_rate: float = 100.0) -> Path:
    """Write a single run's log to ``path`` (.mcap, zstd-compressed chunks), atomically.

    Parameters
    ----------
    result
        A single (not batched) run.
    path
        Output file.
    viz_rate
        Rate of the Foxglove transform and pose messages [Hz] (at most the log rate);
        ``/quadctl/log`` always holds every sample.

    Returns
    -------
    Path
        ``path``.
    """
    from mcap.writer import CompressionType, Writer

    if result.batched:
        raise QuadctlError("write_mcap takes a single run; use result.run(i) on a batch")
    if not (math.isfinite(viz_rate) and viz_rate > 0):
        raise QuadctlError(f"viz_rate must be a positive number [Hz], got {viz_rate}")
    path = Path(path)
    t = np.asarray(result.t, dtype=float)
    ns = _ns(t)
    if t.size == 0 or np.any(np.diff(ns) <= 0):
        raise QuadctlError("cannot export: log times are empty or not increasing at ns resolution")
    table = _columns(result)
    if not np.all(np.isfinite(table)):
        raise QuadctlError("cannot export: the log holds non-finite values")
    every = max(1, int(round(1.0 / (viz_rate * float(np.median(np.diff(t)))))) if t.size > 1 else 1)

    def write(fh: Any) -> None:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=4 * 1024 * 1024)
        w.start(profile=PROFILE, library="quadctl")
        w.add_metadata("quadctl", {"meta": json.dumps(result.meta, default=str, sort_keys=True)})
        ch = _register_channels(w)
        add = w.add_message
        ref = np.asarray(result.ref_pos_E, dtype=float)
        _add_frame_and_path(add, ch, int(ns[0]), ref)
        tmpl = _template()
        for n, row in zip(ns.tolist(), table.tolist()):
            add(ch["log"], n, (tmpl % tuple(row)).encode(), n)
        _add_poses(add, ch, ns[::every], result, ref, every)
        _add_status(add, ch["status"], result, float(t[-1]), int(ns[-1]))
        w.finish()

    atomic_write(path, write)
    return path


def _register_channels(w: Any) -> dict[str, int]:
    """Register the schemas and channels of an MCAP log on writer ``w``; their ids by role."""

    def channel(
        topic: str, name: str, schema: dict[str, Any], metadata: dict[str, str] | None = None
    ) -> int:
        sid = w.register_schema(name, "jsonschema", json.dumps(schema).encode())
        return w.register_channel(topic, "json", sid, metadata or {})

    units = {g: {f.key: f.unit for f in fields} for g, (_, fields) in GROUPS.items()}
    fox = FOXGLOVE_SCHEMAS
    return {
        "log": channel(LOG_TOPIC, "quadctl.Log", log_schema(), {"units": json.dumps(units)}),
        "status": channel(STATUS_TOPIC, "quadctl.Status", STATUS_SCHEMA),
        "tf_static": channel(
            "/tf_static", "foxglove.FrameTransform", fox["foxglove.FrameTransform"]
        ),
        "tf": channel("/tf", "foxglove.FrameTransforms", fox["foxglove.FrameTransforms"]),
        "pose": channel("/pose", "foxglove.PoseInFrame", fox["foxglove.PoseInFrame"]),
        "path": channel("/reference/path", "foxglove.PosesInFrame", fox["foxglove.PosesInFrame"]),
    }


def _add_frame_and_path(add: Any, ch: dict[str, int], t0: int, ref: np.ndarray) -> None:
    """Add the static NED-in-world frame and the reference path (``ref`` NED [m], (T, 3))."""
    qx, qy, qz, qw = NED_IN_WORLD
    add(
        ch["tf_static"],
        t0,
        (
            f'{{"timestamp":{_stamp(t0)},"parent_frame_id":"world","child_frame_id":"ned",'
            f'"translation":{{"x":0.0,"y":0.0,"z":0.0}},'
            f'"rotation":{{"x":{qx!r},"y":{qy!r},"z":{qz!r},"w":{qw!r}}}}}'
        ).encode(),
        t0,
    )
    poses = ",".join(
        f'{{"position":{{"x":{p[0]!r},"y":{p[1]!r},"z":{p[2]!r}}},'
        '"orientation":{"x":0.0,"y":0.0,"z":0.0,"w":1.0}}'
        for p in ref[:: max(1, ref.shape[0] // 2000)].tolist()
    )
    add(
        ch["path"],
        t0,
        f'{{"timestamp":{_stamp(t0)},"frame_id":"ned","poses":[{poses}]}}'.encode(),
        t0,
    )


def _add_poses(
    add: Any, ch: dict[str, int], ns: np.ndarray, result: SimResult, ref: np.ndarray, every: int
) -> None:
    """Add the vehicle's and the reference's transforms and poses at times ``ns`` [ns].

    ``ns`` are every ``every``-th log time; ``ref`` the reference position NED [m], (T, 3).
    """
    q = np.asarray(result.quat_wxyz, dtype=float)
    p = np.asarray(result.pos_E, dtype=float)
    viz = np.concatenate([p, q[:, 1:], q[:, :1], ref], axis=1)[::every].tolist()
    tf_tmpl = (
        '{"transforms":[{"timestamp":%s,"parent_frame_id":"ned","child_frame_id":"base_link",'
        '"translation":{"x":%r,"y":%r,"z":%r},"rotation":{"x":%r,"y":%r,"z":%r,"w":%r}},'
        '{"timestamp":%s,"parent_frame_id":"ned","child_frame_id":"reference",'
        '"translation":{"x":%r,"y":%r,"z":%r},"rotation":{"x":0.0,"y":0.0,"z":0.0,"w":1.0}}]}'
    )
    pose_tmpl = (
        '{"timestamp":%s,"frame_id":"ned","pose":{"position":{"x":%r,"y":%r,"z":%r},'
        '"orientation":{"x":%r,"y":%r,"z":%r,"w":%r}}}'
    )
    for n, v in zip(ns.tolist(), viz):
        s = _stamp(n)
        add(ch["tf"], n, (tf_tmpl % (s, *v[:7], s, *v[7:])).encode(), n)
        add(ch["pose"], n, (pose_tmpl % (s, *v[:7])).encode(), n)


def _add_status(add: Any, channel: int, result: SimResult, t_last: float, t_end: int) -> None:
    """Add the run's status message at its last log time ``t_end`` [ns] (``t_last`` [s])."""
    code = int(result.status)
    t_event = float(result.t_event)
    status = {
        "t": t_last,
        "status": Status(code).name.lower(),
        "status_code": code,
        "status_dtype": str(np.asarray(result.status).dtype),
        "message": Status(code).message,
        "t_event": t_event if math.isfinite(t_event) else None,
        "saturation_time": float(result.saturation_time),
    }
    add(channel, t_end, json.dumps(status).encode(), t_end)


def read_mcap(path: str | Path, validate: bool = True) -> SimResult:
    """Read a log written by :func:`write_mcap` back into a :class:`SimResult`.

    Parameters
    ----------
    path
        The .mcap file.
    validate
        Check the CRCs of every chunk and of the summary while reading.

    Raises
    ------
    QuadctlError
        Not a quadctl MCAP log, or a damaged one.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    rows: list[list[float]] = []
    status: dict[str, Any] | None = None
    meta: dict[str, Any] = {}
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, validate_crcs=validate)
            for m in reader.iter_metadata():
                if m.name == "quadctl":
                    meta = json.loads(m.metadata["meta"])
            for _, channel, message in reader.iter_messages(topics=[LOG_TOPIC, STATUS_TOPIC]):
                doc = json.loads(message.data)
                if channel.topic == STATUS_TOPIC:
                    status = doc
                    continue
                row = [doc["t"]]
                for g, (_, fields) in GROUPS.items():
                    d = doc[g]
                    for f in fields:
                        row += [d[f.key][c] for c in f.components] if f.components else [d[f.key]]
                rows.append(row)
    except (OSError, McapError, KeyError, TypeError, ValueError) as exc:
        raise QuadctlError(f"cannot read MCAP log '{path}': {exc}") from None
    if status is None or not rows:
        raise QuadctlError(f"MCAP log '{path}' has no {LOG_TOPIC} or {STATUS_TOPIC} messages")
    table = np.array(rows, dtype=float)
    kw: dict[str, Any] = {"t": table[:, 0]}
    j = 1
    for _, fields in GROUPS.values():
        for f in fields:
            n = max(1, len(f.components))
            if f.attr is not None:
                kw[f.attr] = table[:, j] if not f.components else table[:, j : j + n]
            j += n
    return SimResult(
        **kw,
        status=np.asarray(
            status["status_code"], dtype=np.dtype(status.get("status_dtype", "int32"))
        ),
        t_event=np.asarray(math.inf if status["t_event"] is None else status["t_event"]),
        saturation_time=np.asarray(status["saturation_time"]),
        meta=meta,
    )
