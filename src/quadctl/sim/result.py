"""``SimResult``: the time histories of a run (or a batch of runs), saved and loaded.

Arrays are time-major ``(N, ...)`` for one run and ``(B, N, ...)`` for a batch.
Angles are in radians; ``euler`` (ZYX, for display and metrics) is computed from the
quaternion and unwrapped along time, so a yaw that turns past 180 deg reads 190 deg, not
-170 deg (:func:`quadctl.core.lie.unwrap_time`).
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from quadctl.core.errors import QuadctlError
from quadctl.core.status import Status
from quadctl.runtime.outdir import atomic_write

_ARRAYS = (
    ("t", "s"),
    ("pos_E", "m"),
    ("vel_E", "m/s"),
    ("quat_wxyz", "-"),
    ("omega_B", "rad/s"),
    ("euler", "rad"),
    ("rotor_speed", "rad/s"),
    ("meas_pos_E", "m"),
    ("meas_vel_E", "m/s"),
    ("meas_quat_wxyz", "-"),
    ("meas_omega_B", "rad/s"),
    ("meas_euler", "rad"),
    ("ref_pos_E", "m"),
    ("ref_vel_E", "m/s"),
    ("ref_euler", "rad"),
    ("euler_des", "rad"),
    ("wrench", "N|N m"),
    ("throttle", "-"),
    ("saturation", "-"),
)
_COMPONENTS = {
    "pos_E": ("x", "y", "z"),
    "vel_E": ("x", "y", "z"),
    "quat_wxyz": ("w", "x", "y", "z"),
    "omega_B": ("p", "q", "r"),
    "euler": ("phi", "theta", "psi"),
    "rotor_speed": ("1", "2", "3", "4"),
    "wrench": ("T", "L", "M", "N"),
    "throttle": ("1", "2", "3", "4"),
}


RUN_SUMMARY = ("status", "t_event", "saturation_time", "meta")
"""The fields of :class:`SimResult` that are not time histories (one value per run)."""


@dataclasses.dataclass(frozen=True)
class SimResult:
    """Time histories, status and settings of a run (or a batch).

    Immutable: a changed result is a new one (``dataclasses.replace``, :meth:`until`,
    :meth:`run`).
    """

    t: np.ndarray
    """Time of each log sample [s], (N,)."""
    pos_E: np.ndarray
    """True position, NED [m], (..., N, 3)."""
    vel_E: np.ndarray
    """True velocity, NED [m/s]."""
    quat_wxyz: np.ndarray
    """True attitude quaternion (wxyz), (..., N, 4)."""
    omega_B: np.ndarray
    """True body rates [rad/s]."""
    euler: np.ndarray
    """True ZYX Euler angles (phi, theta, psi) [rad], unwrapped along time."""
    rotor_speed: np.ndarray
    """Rotor speeds [rad/s], (..., N, 4)."""
    meas_pos_E: np.ndarray
    """Measured (delayed, noisy) position [m]."""
    meas_vel_E: np.ndarray
    """Measured velocity [m/s]."""
    meas_quat_wxyz: np.ndarray
    """Measured quaternion."""
    meas_omega_B: np.ndarray
    """Measured body rates [rad/s]."""
    meas_euler: np.ndarray
    """Measured Euler angles [rad], unwrapped along time."""
    ref_pos_E: np.ndarray
    """Reference position [m]."""
    ref_vel_E: np.ndarray
    """Reference velocity [m/s]."""
    ref_euler: np.ndarray
    """Attitude reference (attitude-only runs) [rad]."""
    euler_des: np.ndarray
    """Attitude set-point the inner loop tracked [rad]."""
    wrench: np.ndarray
    """Commanded (T, L, M, N) [N, N m], (..., N, 4)."""
    throttle: np.ndarray
    """Motor throttle [-], (..., N, 4)."""
    saturation: np.ndarray
    """Fraction of controller updates in each log interval whose command saturated."""
    status: np.ndarray
    """Run status code(s) (``Status``), () or (B,)."""
    t_event: np.ndarray
    """Time of the status event [s] (inf when OK)."""
    saturation_time: np.ndarray
    """Total time the mixer saturated [s]."""
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Settings: controller, scenario, vehicle, gains, config."""

    # ------------------------------------------------------------------ conveniences
    @property
    def batched(self) -> bool:
        """True for a batch of runs."""
        return self.pos_E.ndim == 3

    @property
    def status_name(self) -> str | list[str]:
        """Status as a name (or list of names for a batch)."""
        if np.ndim(self.status) == 0:
            return Status(int(self.status)).name.lower()
        return [Status(int(s)).name.lower() for s in self.status]

    def __len__(self) -> int:
        """Return number of runs in a batch (1 for a single run)."""
        return self.pos_E.shape[0] if self.batched else 1

    def until(self, t_end: float) -> SimResult:
        """Return a new single-run result holding the log samples before ``t_end`` [s].

        Time histories are cut; the run summary (status, event time, saturation time) and
        the settings are carried over as they are: a caller that cuts a longer flight
        re-judges them for the shorter one.

        Parameters
        ----------
        t_end
            End of the kept samples [s]; a sample within half a log period of it is dropped.
        """
        if self.batched:
            raise QuadctlError("until() takes a single run; use result.run(i) on a batch")
        half = 0.5 * float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0
        n = int(np.count_nonzero(self.t < t_end - half))
        cut = {
            f.name: np.asarray(getattr(self, f.name))[:n]
            for f in dataclasses.fields(self)
            if f.name not in RUN_SUMMARY
        }
        return dataclasses.replace(self, **cut)

    def run(self, i: int) -> SimResult:
        """Return the i-th run of a batch as a single-run result.

        Parameters
        ----------
        i
            Index of the run in the batch.
        """
        if not self.batched:
            raise IndexError("not a batched result")
        kw = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("t", "meta"):
                kw[f.name] = v
            else:
                kw[f.name] = np.asarray(v)[i]
        return SimResult(**kw)

    # ------------------------------------------------------------------ files
    def save_npz(self, path: str | Path) -> Path:
        """Write all arrays and the settings (as JSON) to ``path`` (.npz), atomically.

        Parameters
        ----------
        path
            File to write (.npz).
        """
        path = Path(path)
        arrays = {
            f.name: np.asarray(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name != "meta"
        }
        arrays["meta_json"] = np.array(json.dumps(self.meta, default=str))
        atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))
        return path

    @classmethod
    def load_npz(cls, path: str | Path) -> SimResult:
        """Read a result written by :meth:`save_npz`.

        Parameters
        ----------
        path
            File to read (.npz).
        """
        try:
            with np.load(path, allow_pickle=False) as data:
                kw = {f.name: data[f.name] for f in dataclasses.fields(cls) if f.name != "meta"}
                kw["meta"] = json.loads(str(data["meta_json"]))
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise QuadctlError(
                f"cannot read result file '{path}': {type(exc).__name__}: {exc}"
            ) from None
        return cls(**kw)

    def save_csv(self, path: str | Path) -> Path:
        """Write the time histories of a single run as CSV; the header carries units.

        Parameters
        ----------
        path
            File to write (.csv).
        """
        if self.batched:
            raise QuadctlError("save_csv takes a single run; use result.run(i) on a batch")
        path = Path(path)
        cols, names = [], []
        for name, unit in _ARRAYS:
            a = np.asarray(getattr(self, name))
            if a.ndim == 1:
                cols.append(a[:, None])
                names.append(f"{name} [{unit}]")
            else:
                comps = _COMPONENTS.get(
                    name.replace("meas_", "").replace("ref_", "").replace("_des", ""), None
                )
                comps = comps or tuple(str(i) for i in range(a.shape[1]))
                cols.append(a)
                names += [f"{name}_{c} [{unit}]" for c in comps]
        table = np.concatenate(cols, axis=1)
        header = ",".join(names)

        def write(fh: Any) -> None:
            np.savetxt(fh, table, delimiter=",", header=header, comments="", fmt="%.9g")

        atomic_write(path, write)
        return path

    @classmethod
    def load_csv_columns(cls, path: str | Path) -> dict[str, np.ndarray]:
        """Read a CSV written by :meth:`save_csv` back as {column header: values}.

        Parameters
        ----------
        path
            File to read (.csv).
        """
        with open(path) as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return {h: data[:, i] for i, h in enumerate(header)}
