"""Interactive 3D view of one or several flights, as one self-contained HTML file.

The page draws, on a 2D canvas with its own perspective projection (no library, no
network at view time), the ground grid, the reference path (dashed) and its waypoints,
and per run its trail and the vehicle: the body frame's axes and four rotor discs placed
by :data:`quadctl.core.conventions.ROTOR_LAYOUT`, the front two filled. A slider and a
play button move through time; several runs (controllers) are overlaid with their own
colours and can be hidden. The flight data are a JSON block inside the page, decimated
to at most ``max_rate`` frames per second of flight.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from quadctl.core.conventions import ROTOR_LAYOUT
from quadctl.core.errors import QuadctlError
from quadctl.runtime.outdir import atomic_write
from quadctl.sim.result import SimResult

COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
"""Run colours, in order (matplotlib's tab10 without grey and olive)."""
TEMPLATE = Path(__file__).with_name("templates") / "view3d.html.j2"


def _decimate(res: SimResult, max_rate: float) -> np.ndarray:
    t = np.asarray(res.t, dtype=float)
    if t.size < 2:
        return np.arange(t.size)
    every = max(1, int(math.floor(1.0 / (max_rate * float(np.median(np.diff(t)))) + 1e-9)))
    idx = np.arange(0, t.size, every)
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    return idx


def view_data(
    runs: Sequence[tuple[str, SimResult]],
    *,
    arm_length: float,
    waypoints: np.ndarray | None = None,
    max_rate: float = 50.0,
    colours: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Return the JSON document the page draws (positions NED [m], quaternions wxyz, times [s]).

    Parameters
    ----------
    runs
        (label, single-run result) pairs; the first run's reference is drawn.
    arm_length
        Vehicle arm b [m] (centre to rotor).
    waypoints
        Points to mark on the reference, NED [m], (K, 3).
    max_rate
        Most frames per second of flight kept [Hz].
    colours
        CSS colour of each run; default :data:`COLOURS` in order.
    """
    if not runs:
        raise QuadctlError("the 3D view needs at least one run")
    if not (math.isfinite(arm_length) and arm_length > 0):
        raise QuadctlError(f"arm length must be a positive number [m], got {arm_length}")
    out_runs = []
    for n, (label, res) in enumerate(runs):
        if res.batched:
            raise QuadctlError("the 3D view takes single runs; use result.run(i) on a batch")
        idx = _decimate(res, max_rate)
        pos = np.asarray(res.pos_E, dtype=float)[idx]
        quat = np.asarray(res.quat_wxyz, dtype=float)[idx]
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))):
            raise QuadctlError(f"run '{label}' holds non-finite states; it cannot be drawn")
        out_runs.append(
            {
                "label": str(label),
                "color": colours[n] if colours is not None else COLOURS[n % len(COLOURS)],
                "status": str(res.status_name),
                "t": np.round(np.asarray(res.t, dtype=float)[idx], 4).tolist(),
                "pos": np.round(pos, 4).tolist(),
                "quat": np.round(quat, 5).tolist(),
            }
        )
    ref_res = runs[0][1]
    ridx = _decimate(ref_res, max_rate)
    reference = np.round(np.asarray(ref_res.ref_pos_E, dtype=float)[ridx], 4)
    return {
        "arm": float(arm_length),
        "rotors": [[sx, sy] for sx, sy, _ in ROTOR_LAYOUT],
        "reference": reference.tolist(),
        "waypoints": []
        if waypoints is None
        else np.round(np.asarray(waypoints, float), 4).tolist(),
        "runs": out_runs,
    }


def view_html(
    runs: Sequence[tuple[str, SimResult]], *, title: str, arm_length: float, **kw: Any
) -> str:
    """Return the self-contained page (see :func:`view_data` for the arguments)."""
    import jinja2

    data = json.dumps(view_data(runs, arm_length=arm_length, **kw), separators=(",", ":"))
    data = data.replace("<", "\\u003c")  # nothing in it can close the script element
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    template = env.from_string(TEMPLATE.read_text(encoding="utf-8"))
    return template.render(title=title, data_json=jinja2.utils.markupsafe.Markup(data))


def write_view(
    runs: Sequence[tuple[str, SimResult]] | dict[str, SimResult],
    path: str | Path,
    *,
    title: str,
    arm_length: float = 0.25,
    **kw: Any,
) -> Path:
    """Write the 3D view of ``runs`` to ``path`` (.html), atomically."""
    if isinstance(runs, dict):
        runs = list(runs.items())
    text = view_html(runs, title=title, arm_length=arm_length, **kw)
    path = Path(path)
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    return path


def iframe(page: str, height: int = 560) -> str:
    """Return an ``<iframe srcdoc=...>`` element embedding a page written by :func:`view_html`."""
    return (
        f'<iframe class="view3d" style="width:100%;height:{int(height)}px;border:1px solid #ddd" '
        f'srcdoc="{html.escape(page, quote=True)}"></iframe>'
    )
