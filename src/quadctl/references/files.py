"""Reference files: waypoints (CSV or TOML) and sampled trajectories (CSV).

Waypoints become a minimum-snap trajectory, samples a quintic smoothing spline
(:mod:`quadctl.references.piecewise`). Positions are NED [m] (z down: 2 m up is
``z = -2``), times [s], yaw [rad] (column ``yaw``) or [deg] (column ``yaw_deg``).

CSV (``#`` starts a comment line; a unit in brackets after a column name is ignored, so
``t [s],x [m],...`` reads as ``t,x,...``)::

    t,x,y,z,yaw_deg,vx,vy,vz
    0,0,0,-1,0,,,
    3,2,0,-1.5,45,1,0,0
    6,2,2,-2,90,,,

``vx, vy, vz`` (waypoints only) are optional, per row all three or none; an empty row
leaves the velocity free inside and at rest at both ends. TOML waypoints::

    [[waypoint]]
    t = 0.0
    position = [0.0, 0.0, -1.0]
    yaw_deg = 0.0              # or yaw [rad]; optional
    velocity = [0.0, 0.0, 0.0] # optional

The file is read as :mod:`quadctl.core.schema` reads every user file (a regular file of at
most :data:`MAX_FILE_BYTES`, UTF-8 with or without a byte-order mark). Every defect (missing
or unknown column, a line over :data:`MAX_LINE_CHARS`, a value that is not a finite number,
time not strictly increasing, a point below the ground or over :data:`MAX_DISTANCE_M` out,
too few points or more than :data:`MAX_POINTS`, a trajectory that float64 cannot hold)
raises one :class:`ReferenceFileError` naming the file and the line.
"""

from __future__ import annotations

import csv
import io
import math
import re
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from quadctl.core.errors import QuadctlError
from quadctl.core.schema import FileModel, finite, read_text, validate
from quadctl.references.piecewise import (
    FIT_TOLERANCE_M,
    FIT_TOLERANCE_RAD,
    SMOOTHING_DEGREE,
    FitReport,
    PiecewisePolynomial,
    evaluate,
    minimum_snap,
    smoothing_spline,
)

KINDS = ("waypoints", "samples")
"""What a reference file holds: waypoints (minimum snap) or samples (smoothing spline)."""
MAX_FILE_BYTES = 8 * 1024 * 1024
"""Largest reference file read [bytes]."""
MAX_POINTS = 10_000
"""Most waypoints or samples of one file: the minimum-snap solve takes about 0.5 ms per
waypoint and the smoothing spline about as much per sample (thin a longer log first)."""
MAX_DISTANCE_M = 1.0e5
"""Largest |x|, |y|, |z| of a point [m] (100 km: any quadrotor flight fits)."""
MAX_LINE_CHARS = 1000
"""Longest line of a reference CSV [characters] (a row of eight numbers needs far fewer)."""
MIN_POINTS = {"waypoints": 2, "samples": SMOOTHING_DEGREE + 3}
"""Fewest points of each kind (two waypoints make one segment; a quintic spline needs more
samples than its order to smooth anything)."""
_REQUIRED = ("t", "x", "y", "z")
_OPTIONAL = {"waypoints": ("yaw", "yaw_deg", "vx", "vy", "vz"), "samples": ("yaw", "yaw_deg")}


class ReferenceFileError(QuadctlError):
    """A reference file that cannot be read or describes an impossible reference."""


Vector3 = Annotated[list[finite()], Field(min_length=3, max_length=3)]
"""Three finite numbers (NED [m] or [m/s])."""


class Waypoint(FileModel):
    """One ``[[waypoint]]`` table of a TOML reference file."""

    t: finite()
    """Time [s]."""
    position: Vector3
    """Position, NED [m] (2 m up is z = -2)."""
    yaw: finite() | None = None
    """Yaw [rad] (or ``yaw_deg``; default 0)."""
    yaw_deg: finite() | None = None
    """Yaw [deg]."""
    velocity: Vector3 | None = None
    """Velocity at the waypoint, NED [m/s]; default free inside, at rest at the ends."""

    @model_validator(mode="after")
    def _one_yaw(self) -> Waypoint:
        if self.yaw is not None and self.yaw_deg is not None:
            raise ValueError("give yaw [rad] or yaw_deg [deg], not both")
        return self

    @property
    def yaw_rad(self) -> float:
        """Yaw [rad] (0 if neither ``yaw`` nor ``yaw_deg`` is given)."""
        if self.yaw is not None:
            return self.yaw
        return math.radians(self.yaw_deg) if self.yaw_deg is not None else 0.0


class WaypointFile(FileModel):
    """A TOML reference file: its ``[[waypoint]]`` tables.

    Each table is then checked as a :class:`Waypoint`, with its line in the message.
    """

    waypoint: list[dict[str, Any]]
    """The ``[[waypoint]]`` tables."""


@dataclass(frozen=True)
class LoadedReference:
    """A reference read from a file, with what it was made from."""

    reference: PiecewisePolynomial
    """The jittable reference (``reference.at(t)``)."""
    kind: str
    """"waypoints" or "samples"."""
    path: Path
    """The file read."""
    times: np.ndarray
    """Times of the points [s], (N,)."""
    positions: np.ndarray
    """The points, NED [m], (N, 3)."""
    yaw: np.ndarray
    """Yaw at the points [rad], (N,)."""
    fit: FitReport | None = None
    """Residuals of the smoothing spline at the samples (samples only)."""
    settings: dict[str, Any] = field(default_factory=dict)
    """Construction settings (smoothing tolerances)."""

    @property
    def t_end(self) -> float:
        """End time of the reference [s]."""
        return float(self.times[-1])

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary (for metrics, run settings and reports)."""
        d: dict[str, Any] = {
            "file": str(self.path),
            "kind": self.kind,
            "n_points": int(self.times.size),
            "t_start_s": float(self.times[0]),
            "t_end_s": float(self.times[-1]),
            "segments": int(np.asarray(self.reference.breaks).size - 1),
        }
        d.update(self.settings)
        if self.fit is not None:
            d["fit_error"] = self.fit.as_dict()
        return d


def _err(path: Path, line: int | None, msg: str) -> ReferenceFileError:
    where = f"{path}:{line}" if line is not None else str(path)
    return ReferenceFileError(f"reference file {where}: {msg}")


def _column_name(raw: str) -> str:
    return re.sub(r"\s*\[[^\]]*\]\s*$", "", raw.strip()).strip().lower()


def _number(path: Path, line: int, col: str, text: str, allow_empty: bool = False) -> float:
    text = text.strip()
    if text == "" and allow_empty:
        return math.nan
    try:
        v = float(text)
    except ValueError:
        raise _err(path, line, f"column '{col}': '{text}' is not a number") from None
    if not math.isfinite(v):
        raise _err(path, line, f"column '{col}': {text} is not a finite number")
    return v


def _cells(path: Path, line: int, raw: str) -> list[str]:
    """Return the comma-separated cells of one CSV line (quotes allowed); refuse a bad one."""
    try:
        return next(csv.reader(io.StringIO(raw)), [])
    except csv.Error as exc:
        raise _err(path, line, f"not a CSV row ({exc})") from None


def _read_csv(path: Path, text: str, kind: str) -> tuple[list[int], dict[str, list[float]]]:
    """Rows of a reference CSV as columns; returns (line number of each row, columns)."""
    lines = [
        (i + 1, ln)
        for i, ln in enumerate(text.splitlines())
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise _err(path, None, "is empty (expected a header line t,x,y,z[,yaw|yaw_deg]...)")
    if len(lines) - 1 > MAX_POINTS:
        raise _err(
            path, None, f"{len(lines) - 1} {kind}, more than the {MAX_POINTS} allowed (thin them)"
        )
    for line, raw in lines:
        if len(raw) > MAX_LINE_CHARS:
            raise _err(
                path, line, f"{len(raw)} characters, more than the {MAX_LINE_CHARS} a row may have"
            )
    header_line, header = lines[0]
    names = [_column_name(c) for c in _cells(path, header_line, header)]
    allowed = _REQUIRED + _OPTIONAL[kind]
    for n in names:
        if n not in allowed:
            raise _err(
                path,
                header_line,
                f"unknown column '{n}' for {kind} (allowed: {', '.join(allowed)})",
            )
    if len(set(names)) != len(names):
        raise _err(path, header_line, "a column appears twice")
    missing = [c for c in _REQUIRED if c not in names]
    if missing:
        raise _err(
            path, header_line, f"missing column(s) {', '.join(missing)} (header: {','.join(names)})"
        )
    if "yaw" in names and "yaw_deg" in names:
        raise _err(path, header_line, "give yaw [rad] or yaw_deg [deg], not both")
    vel = [c for c in ("vx", "vy", "vz") if c in names]
    if vel and len(vel) != 3:
        raise _err(path, header_line, "velocity needs all three columns vx, vy, vz")
    cols: dict[str, list[float]] = {n: [] for n in names}
    line_numbers = []
    for line, raw in lines[1:]:
        cells = _cells(path, line, raw)
        if len(cells) != len(names):
            raise _err(path, line, f"{len(cells)} values for {len(names)} columns")
        row = {
            n: _number(path, line, n, c, allow_empty=n in ("vx", "vy", "vz"))
            for n, c in zip(names, cells)
        }
        if vel and len({math.isnan(row[c]) for c in vel}) > 1:
            raise _err(path, line, "give all three of vx, vy, vz or leave all three empty")
        for n in names:
            cols[n].append(row[n])
        line_numbers.append(line)
    return line_numbers, cols


def _read_toml(path: Path, text: str) -> tuple[list[int], dict[str, list[float]]]:
    """Waypoints of a reference TOML file as columns (line of each ``[[waypoint]]``)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        raise _err(path, int(m.group(1)) if m else None, f"not valid TOML: {msg}") from None
    if not isinstance(doc.get("waypoint"), list):
        raise _err(
            path, None, "expected [[waypoint]] tables with t, position[, yaw | yaw_deg][, velocity]"
        )
    wps = validate(WaypointFile, doc, f"reference file {path}", ReferenceFileError).waypoint
    if len(wps) > MAX_POINTS:
        raise _err(path, None, f"{len(wps)} waypoints, more than the {MAX_POINTS} allowed")
    headers = [
        i + 1
        for i, ln in enumerate(text.splitlines())
        if re.match(r"\s*\[\[\s*waypoint\s*\]\]", ln)
    ]
    headers += [0] * (len(wps) - len(headers))
    points = [
        validate(Waypoint, w, f"reference file {path}:{line}", ReferenceFileError)
        for w, line in zip(wps, headers)
    ]
    cols: dict[str, list[float]] = {"t": [w.t for w in points]}
    for i, c in enumerate("xyz"):
        cols[c] = [w.position[i] for w in points]
    if any(w.yaw is not None or w.yaw_deg is not None for w in points):
        cols["yaw"] = [w.yaw_rad for w in points]
    if any(w.velocity is not None for w in points):
        for i, c in enumerate(("vx", "vy", "vz")):
            cols[c] = [math.nan if w.velocity is None else w.velocity[i] for w in points]
    return headers, cols


def load_reference(
    path: str | Path,
    kind: str = "waypoints",
    *,
    tolerance_m: float = FIT_TOLERANCE_M,
    tolerance_rad: float = FIT_TOLERANCE_RAD,
) -> LoadedReference:
    """Read a reference file and build its trajectory.

    Parameters
    ----------
    path
        CSV (waypoints or samples) or TOML (waypoints) file.
    kind
        "waypoints" (minimum snap through every point) or "samples" (smoothing spline).
    tolerance_m, tolerance_rad
        Samples only: RMS residual allowed per position axis [m] and for yaw [rad]; set
        them to the noise level of the samples.

    Raises
    ------
    ReferenceFileError
        Unreadable file or any defect, naming the file and line.
    """
    path = Path(path)
    if kind not in KINDS:
        raise ReferenceFileError(f"unknown reference kind '{kind}' (known: {', '.join(KINDS)})")
    for name, v in (("tolerance_m", tolerance_m), ("tolerance_rad", tolerance_rad)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ReferenceFileError(f"reference {name} must be a finite number >= 0, got {v!r}")
    text, _ = read_text(path, ReferenceFileError, "reference", limit=MAX_FILE_BYTES)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        if kind != "waypoints":
            raise _err(path, None, "TOML reference files hold waypoints; give samples as CSV")
        lines, cols = _read_toml(path, text)
    elif suffix in (".csv", ".txt"):
        lines, cols = _read_csv(path, text, kind)
    else:
        raise _err(path, None, f"unknown reference file type '{suffix}' (expected .csv or .toml)")
    n = len(cols["t"])
    if n < MIN_POINTS[kind]:
        raise _err(
            path,
            lines[-1] if lines else None,
            f"{n} {kind} given, at least {MIN_POINTS[kind]} needed",
        )
    t = np.asarray(cols["t"])
    for i in range(1, n):
        if not t[i] > t[i - 1]:
            raise _err(
                path, lines[i], f"time {t[i]:g} s is not after the previous point's {t[i - 1]:g} s"
            )
    pos = np.stack([np.asarray(cols[c]) for c in "xyz"], axis=1)
    far = np.nonzero(np.any(np.abs(pos) > MAX_DISTANCE_M, axis=1))[0]
    if far.size:
        i = int(far[0])
        raise _err(
            path, lines[i], f"point {pos[i].tolist()} m is farther than {MAX_DISTANCE_M:g} m out"
        )
    below = np.nonzero(pos[:, 2] > 0.0)[0]
    if below.size:
        i = int(below[0])
        raise _err(
            path,
            lines[i],
            f"z = {pos[i, 2]:g} m is below the ground (NED: z <= 0, 2 m up is z = -2)",
        )
    if "yaw_deg" in cols:
        yaw = np.radians(np.asarray(cols["yaw_deg"]))
    else:
        yaw = np.asarray(cols.get("yaw", np.zeros(n)), dtype=float)
    vel = (
        np.stack([np.asarray(cols[c]) for c in ("vx", "vy", "vz")], axis=1)
        if "vx" in cols
        else None
    )
    ref, fit = _fit(path, kind, t, pos, yaw, vel, tolerance_m, tolerance_rad)
    _check_finite(path, ref, t, lines)
    if kind == "waypoints":
        return LoadedReference(ref, kind, path, t, pos, yaw)
    settings = {"tolerance_m": tolerance_m, "tolerance_rad": tolerance_rad}
    return LoadedReference(ref, kind, path, t, pos, np.unwrap(yaw), fit=fit, settings=settings)


def _fit(
    path: Path,
    kind: str,
    t: np.ndarray,
    pos: np.ndarray,
    yaw: np.ndarray,
    vel: np.ndarray | None,
    tolerance_m: float,
    tolerance_rad: float,
) -> tuple[PiecewisePolynomial, FitReport | None]:
    """Fit the minimum-snap trajectory through waypoints, or the smoothing spline of samples.

    Times [s] (N,), positions NED [m] (N, 3), yaw [rad] (N,), waypoint velocities [m/s]
    (N, 3) or None; a solver that fails on the points (times too close together for
    float64, values too large) raises one :class:`ReferenceFileError`.
    """
    try:
        with warnings.catch_warnings():  # overflow is reported below, as one error
            warnings.simplefilter("ignore", RuntimeWarning)
            if kind == "waypoints":
                return minimum_snap(t, pos, yaw=yaw, velocities=vel), None
            return smoothing_spline(
                t, pos, yaw, tolerance_m=tolerance_m, tolerance_rad=tolerance_rad
            )
    except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise _err(
            path,
            None,
            f"no trajectory fits these {kind} ({_one_line(exc)}): times too close together or "
            f"values too large for float64?",
        ) from None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 120 else text[:120] + "..."


def _check_finite(path: Path, ref: PiecewisePolynomial, t: np.ndarray, lines: list[int]) -> None:
    """Refuse a trajectory whose position, yaw or derivatives are not finite at a break.

    ``t`` are the points' times [s], ``lines`` their line numbers (the message names the
    line of the point at or before the first bad break).
    """
    breaks = np.asarray(ref.breaks)
    with np.errstate(all="ignore"):
        ok = np.isfinite(np.asarray(ref.coeffs)).all(axis=(0, 2, 3))  # per segment
        values = evaluate(ref, breaks)  # (B, derivatives, 4) at every break
    ok = np.append(ok, True) & np.isfinite(values).all(axis=(1, 2))
    if ok.all():
        return
    k = int(np.argmin(ok))
    i = max(0, int(np.searchsorted(t, breaks[k], side="right")) - 1)
    raise _err(
        path,
        lines[i] if i < len(lines) else None,
        f"the trajectory is not finite at t = {breaks[k]:g} s (times too close together or "
        f"values too large for float64)",
    )
