"""The campaign result store: what a stored record is, and when it may be reused.

Every stage of a campaign stores its records the same way, one folder each:
``DIR/runs/<run_id>/`` (a run), ``DIR/montecarlo/<label>/<first draw>-<key>/`` (a batch of
Monte Carlo flights), ``DIR/faults/<label>/`` (the fault cases of a controller entry).
``result.npz`` (runs only) is written first, then ``metrics.json``, the commit marker,
which holds the record, the SHA-256 of ``result.npz``, the record's key and the SHA-256 of
its own text (``metrics_sha256``, over the record without that field). The key is a hash
of the contents of every input: the vehicle file, the gains file, the controller's code,
quadctl's own source (every ``.py`` and ``.toml`` of the package, as the export cache keys
on it: an edited loop, mixer or metric flies again), the scenario's parameters, the
settings and the batch layout. A record is used only if its marker parses and passes its
checksum, its key equals the current one and its result matches its checksum; any other is
flown (again). ``DIR/last_call.json`` says which runs the last call flew and which it
reused.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import json
import math
import os
from importlib import resources
from pathlib import Path
from typing import Any

import jax
import numpy as np

from quadctl.campaigns.spec import CampaignSpec, ControllerEntry, RunSpec
from quadctl.runtime.export_cache import source_hash
from quadctl.runtime.outdir import atomic_write, inside
from quadctl.sim.result import SimResult

RUNS_DIR = "runs"
LAST_CALL = "last_call.json"
MARKER = "metrics.json"
"""The commit marker of a stored record."""
RESULT = "result.npz"
CHUNK = 4
"""Runs per batched call (rounded up to a multiple of the device count); fixed, so a run's
numbers are the same alone, in a full chunk, or re-flown after a resume (XLA's vectorised
numerics depend on the batch size, so the chunk size is part of a run's key)."""


def chunk_size() -> int:
    """Return the runs per batched call: :data:`CHUNK`, rounded up to a multiple of the devices."""
    n = max(1, len(jax.local_devices()))
    return n * math.ceil(CHUNK / n)


def entry_of(spec: CampaignSpec, run: RunSpec) -> ControllerEntry:
    """Return the campaign's controller entry that ``run`` flies (by its label)."""
    return next(c for c in spec.controllers if c.label == run.controller)


def run_dir(out: Path, run: RunSpec) -> Path:
    """Return ``out/runs/<run_id>`` (checked to stay inside ``out``)."""
    return inside(out / RUNS_DIR, run.run_id)


def sha256_file(path: Path) -> str:
    """Return the SHA-256 of a file's contents (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.lru_cache(maxsize=256)
def _content_digest(kind: str, name: str, mtime_ns: int, size: int) -> str:
    """SHA-256 of a vehicle or gains file, or of a shipped preset's text (cached per version)."""
    del mtime_ns, size  # cache keys only: a changed file is read again
    if kind == "vehicle":
        from quadctl.vehicle.params import list_presets

        if name in list_presets():
            text = (
                resources.files("quadctl.vehicle").joinpath("presets", f"{name}.toml").read_bytes()
            )
            return hashlib.sha256(text).hexdigest()
    return sha256_file(Path(name))


def stat_key(name: str) -> tuple[int, int]:
    """Return a file's (modification time [ns], size [bytes]), (0, 0) if it is not one."""
    try:
        st = os.stat(name)
        return st.st_mtime_ns, st.st_size
    except (OSError, ValueError):
        return 0, 0


def _code_digest(controller_name: str) -> str:
    """SHA-256 of the source file that defines the controller's update (a plugin's code)."""
    from quadctl.controllers import get_controller

    fn = get_controller(controller_name).update
    try:
        src = inspect.getsourcefile(fn)
    except TypeError:
        src = None
    if not src or not os.path.isfile(src):
        return (
            f"no source file ({getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', '?')})"
        )
    return _content_digest("code", src, *stat_key(src))


def file_digest(name: str) -> str:
    """SHA-256 of a file's contents (cached per modification time and size)."""
    return _content_digest("file", name, *stat_key(name))


def entry_inputs(spec: CampaignSpec, entry: ControllerEntry, feedforward: str) -> dict[str, Any]:
    """Return what every record an entry flies depends on, by content.

    The vehicle file (or preset) and the gains file by content, the gains table, the mixer
    priority and feed-forward, the law and its code, quadctl's own source, the campaign's
    rate and delay, the devices the batches split over and the precision.
    """
    return {
        "vehicle": _content_digest("vehicle", spec.vehicle, *stat_key(spec.vehicle)),
        "rate": spec.rate_hz,
        "delay": spec.sensor_delay_s,
        "gains_file": None if entry.gains_file is None else file_digest(entry.gains_file),
        "gains": entry.gains,
        "mixer": entry.mixer_priority,
        "feedforward": feedforward,
        "controller": entry.name,
        "code": _code_digest(entry.name),
        "source": source_hash(),
        "devices": len(jax.local_devices()),
        **({"precision": spec.precision} if spec.precision != "float64" else {}),
    }


def hash_key(what: dict[str, Any]) -> str:
    """Return the key of a record: the SHA-256 of its inputs (JSON, sorted keys), 32 digits."""
    blob = json.dumps(what, sort_keys=True, default=_json_default)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def run_key(spec: CampaignSpec, run: RunSpec) -> str:
    """Key of a run: a hash of the contents of everything that decides its numbers.

    :func:`entry_inputs`, the run's scenario and parameters, the log rate and the chunk
    size.
    """
    entry = entry_of(spec, run)
    return hash_key(
        {
            "run": dataclasses.asdict(run),
            "log": spec.log_rate_hz,
            "chunk": chunk_size(),
            **entry_inputs(spec, entry, run.feedforward),
        }
    )


def _record_text(record: dict[str, Any]) -> str:
    return json.dumps(record, indent=2, allow_nan=False, default=_json_default)


def _checksum(record: dict[str, Any]) -> str:
    body = {k: v for k, v in record.items() if k != "metrics_sha256"}
    return hashlib.sha256(_record_text(body).encode()).hexdigest()


def write_record(
    folder: Path, record: dict[str, Any], key: str, result: SimResult | None = None
) -> dict[str, Any]:
    """Store one record in ``folder``: ``result.npz`` (if any) first, then the marker.

    The marker holds the record, its key, the result's SHA-256 and its own
    (``metrics_sha256``); it is written atomically, last. Returns the record as stored.
    """
    from quadctl.sim.metrics import json_safe

    folder.mkdir(parents=True, exist_ok=True)
    m = dict(record)
    if result is not None:
        result.save_npz(folder / RESULT)
        m["result_sha256"] = sha256_file(folder / RESULT)
    m["settings_key"] = key
    m = json.loads(_record_text(json_safe(m)))  # what is stored, as it reads back
    m["metrics_sha256"] = _checksum(m)
    text = _record_text(m)
    atomic_write(folder / MARKER, lambda fh: fh.write(text.encode()))  # the commit marker, last
    return m


def read_record(folder: Path) -> tuple[dict[str, Any] | None, str | None]:
    """Return ``(record, None)`` for an intact marker in ``folder``, else ``(None, why not)``.

    Intact: it parses, passes its own checksum and its result (if it names one) matches.
    """
    p = folder / MARKER
    if not p.is_file():
        return None, "no stored result"
    try:
        m = json.loads(p.read_text())
    except (OSError, ValueError):
        return None, "metrics.json unreadable"
    if not isinstance(m, dict):
        return None, "metrics.json unreadable"
    try:
        intact = m.get("metrics_sha256") == _checksum(m)
    except ValueError:  # NaN or infinity: never written by the store
        intact = False
    if not intact:
        return None, "metrics.json does not match its checksum"
    if "result_sha256" in m:
        res = folder / RESULT
        if not res.is_file():
            return None, "result.npz missing"
        try:
            if sha256_file(res) != m["result_sha256"]:
                return None, "result.npz does not match its checksum"
        except OSError:
            return None, "result.npz unreadable"
    return m, None


def check_run(out: Path, spec: CampaignSpec, run: RunSpec, key: str | None = None) -> str | None:
    """Why the stored run is not usable (``None`` if it is done and intact).

    It is usable when its marker is intact (:func:`read_record`), was written with the
    same key and is not an error record.
    """
    m, why = read_record(run_dir(out, run))
    if m is None:
        return why
    if m.get("settings_key") != (key or run_key(spec, run)):
        return "inputs changed"
    if m.get("status") == "error":
        return "errored before"
    if "result_sha256" not in m:
        return "result.npz missing"
    return None


def is_done(out: Path, spec: CampaignSpec, run: RunSpec) -> bool:
    """Return True if the run is stored, intact, and was flown with the current inputs."""
    return check_run(Path(out), spec, run) is None


def store_run(
    out: Path,
    spec: CampaignSpec,
    run: RunSpec,
    key: str,
    result: SimResult | None,
    metrics: dict[str, Any] | None,
    error: str | None,
) -> dict[str, Any]:
    """Write one run: ``result.npz`` first, then ``metrics.json`` (the commit marker).

    Parameters
    ----------
    out
        The campaign's output folder.
    spec, run
        The campaign and the run.
    key
        The run's key (:func:`run_key`), recorded in the marker.
    result, metrics
        The run as flown alone and its metrics; ``None`` when ``error`` is given.
    error
        Why the run could not be flown (an error record, no result), else ``None``.

    Returns
    -------
    dict
        The record written to ``metrics.json``.
    """
    d = run_dir(out, run)
    m: dict[str, Any]
    if error is None:
        m = dict(metrics)
    else:
        m = {"status": "error", "error": error[:2000], "axes": {}}
        result = None
    entry = entry_of(spec, run)
    m.update(
        {
            "controller_name": entry.name,
            "preset_gains": not entry.gains_file and not entry.gains,
            "mixer_priority": entry.mixer_priority,
            "feedforward": run.feedforward,
            "run_id": run.run_id,
            "scenario_id": run.scenario_id,
            "scenario": run.scenario,
            "controller": run.controller,
            "amplitude_deg": run.amplitude_deg,
            "omega_rad_s": run.omega_rad_s,
        }
    )
    return write_record(d, m, key, result)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write_last_call(out: Path, spec: CampaignSpec, why: dict[str, str | None]) -> None:
    """Record which runs this call flies (and why) and which it reuses (``last_call.json``)."""
    call = {
        "campaign": spec.name,
        "source": spec.source,
        "reused": sorted(r.run_id for r in spec.runs if why[r.run_id] is None),
        "flown": {r.run_id: why[r.run_id] for r in spec.runs if why[r.run_id] is not None},
    }
    atomic_write(out / LAST_CALL, lambda fh: fh.write(json.dumps(call, indent=2).encode()))


def load_run_metrics(
    out: str | Path, spec: CampaignSpec, missing: dict[str, str] | None = None
) -> list[dict]:
    """Metrics of every finished, intact run of ``spec`` in ``out``, in campaign order.

    A run that was flown with other inputs (another campaign or changed files), whose
    result fails its checksum, or that is missing is left out; ``missing`` (if given)
    receives its id and the reason. Error records are included (they have no result).
    """
    ms = []
    for r in spec.runs:
        key = run_key(spec, r)
        why = check_run(Path(out), spec, r, key)
        if why == "errored before":
            ms.append(read_record(run_dir(Path(out), r))[0])
            continue
        if why is not None:
            if missing is not None:
                missing[r.run_id] = why
            continue
        ms.append(read_record(run_dir(Path(out), r))[0])
    return ms
