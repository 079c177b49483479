"""The campaign result store: what a stored run is, and when it may be reused.

``DIR/runs/<run_id>/``: ``result.npz`` is written first, then ``metrics.json``, the commit
marker, which holds the SHA-256 of ``result.npz`` and the run's key: a hash of the contents
of every input (the vehicle file, the gains file, the controller's code, quadctl's version,
the scenario's parameters, the settings and the chunk size). A run is done only if its
marker parses, its key equals the current one and its result matches the checksum; any
other run is flown (again). ``DIR/last_call.json`` says which runs the last call flew and
which it reused.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import json
import math
import os
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import jax
import numpy as np

from quadctl.campaigns.spec import CampaignSpec, ControllerEntry, RunSpec
from quadctl.runtime.outdir import atomic_write, inside
from quadctl.sim.result import SimResult

RUNS_DIR = "runs"
LAST_CALL = "last_call.json"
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


def _stat_key(name: str) -> tuple[int, int]:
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
    return _content_digest("code", src, *_stat_key(src))


def run_key(spec: CampaignSpec, run: RunSpec) -> str:
    """Key of a run: a hash of the contents of everything that decides its numbers.

    The vehicle file (or preset) and the gains file by content, the controller's code, the
    gains table, quadctl's version, the run's scenario and parameters, the campaign
    settings and the chunk size.
    """
    entry = entry_of(spec, run)
    blob = json.dumps(
        {
            "run": dataclasses.asdict(run),
            "vehicle": _content_digest("vehicle", spec.vehicle, *_stat_key(spec.vehicle)),
            "rate": spec.rate_hz,
            "delay": spec.sensor_delay_s,
            "log": spec.log_rate_hz,
            "gains_file": None
            if entry.gains_file is None
            else _content_digest("gains", entry.gains_file, *_stat_key(entry.gains_file)),
            "gains": entry.gains,
            "mixer": entry.mixer_priority,
            "feedforward": run.feedforward,
            "controller": entry.name,
            "code": _code_digest(entry.name),
            "quadctl": getattr(sys.modules.get("quadctl"), "__version__", "unknown"),
            "chunk": chunk_size(),
            **({"precision": spec.precision} if spec.precision != "float64" else {}),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def check_run(out: Path, spec: CampaignSpec, run: RunSpec, key: str | None = None) -> str | None:
    """Why the stored run is not usable (``None`` if it is done and intact).

    It is usable when ``metrics.json`` parses, was written with the same key, is not an
    error record, and ``result.npz`` exists with the SHA-256 the marker holds.
    """
    d = run_dir(out, run)
    p = d / "metrics.json"
    if not p.is_file():
        return "no stored result"
    try:
        m = json.loads(p.read_text())
    except (OSError, ValueError):
        return "metrics.json unreadable"
    if not isinstance(m, dict):
        return "metrics.json unreadable"
    if m.get("settings_key") != (key or run_key(spec, run)):
        return "inputs changed"
    if m.get("status") == "error":
        return "errored before"
    res = d / "result.npz"
    if not res.is_file():
        return "result.npz missing"
    try:
        if sha256_file(res) != m.get("result_sha256"):
            return "result.npz does not match its checksum"
    except OSError:
        return "result.npz unreadable"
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
    from quadctl.sim.metrics import json_safe

    d = run_dir(out, run)
    d.mkdir(parents=True, exist_ok=True)
    m: dict[str, Any]
    if error is None:
        result.save_npz(d / "result.npz")
        m = {**metrics, "result_sha256": sha256_file(d / "result.npz")}
    else:
        m = {"status": "error", "error": error[:2000], "axes": {}}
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
            "settings_key": key,
        }
    )
    text = json.dumps(json_safe(m), indent=2, allow_nan=False, default=_json_default)
    atomic_write(d / "metrics.json", lambda fh: fh.write(text.encode()))  # the commit marker, last
    return m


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
            ms.append(json.loads((run_dir(Path(out), r) / "metrics.json").read_text()))
            continue
        if why is not None:
            if missing is not None:
                missing[r.run_id] = why
            continue
        ms.append(json.loads((run_dir(Path(out), r) / "metrics.json").read_text()))
    return ms
