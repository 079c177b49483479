"""Fault survival: each fault kind flown by each controller of a Monte Carlo spec.

Every controller and gain set of the spec flies the spec's scenario on the nominal vehicle
(no wind, no parameter draws, the spec's nominal sensor delay and sensors off), once per
fault of :data:`FAULT_CASES`, the fault switching on at :data:`FAULT_ONSET` x the flight's
duration (2 s of a 10 s flight) and staying (a delay spike lasts :data:`SPIKE_LENGTH` x the
duration). The cases of one controller fly as one batch
(``simulate_batch`` over the ``Faults`` pytree). A flight *survives* when its run status
is ok (not diverged, lost control, unstable or on the ground) and its position error stays
within the spec's success bounds (RMS <= ``max_rms_error``, peak <= ``max_error``); the
rotor-saturation time is listed beside it but not judged (a capped or dead rotor saturates
by design). The thesis's laws are not expected to survive a dead rotor.

Results are stored as ``DIR/faults.json`` (one record per controller and case) and reused
while the spec's scenario and the cases are unchanged, per controller entry (a new entry
is flown alone).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadctl.actuators.faults import Faults, no_faults
from quadctl.core.pytree import stack_trees

FAULT_ONSET = 0.2
"""Time the faults switch on, as a fraction of the flight's duration."""
SPIKE_LENGTH = 0.1
"""Length of a delay spike, as a fraction of the flight's duration."""
FAULTS_FILE = "faults.json"


@dataclass(frozen=True)
class FaultCase:
    """One fault kind with its size."""

    name: str
    """Short id (a column of the table)."""
    description: str
    """What happens, in words."""
    loe: tuple[float, float, float, float] | None = None
    """Thrust fraction per rotor after the onset (0: dead)."""
    speed_cap: float | None = None
    """Rotor-speed cap of every rotor after the onset [rad/s]."""
    stuck_rotor1_at_hover: bool = False
    """Rotor 1 held at the hover speed after the onset."""
    spike_delay: float | None = None
    """Sensor delay during the spike [s]."""

    def faults(self, vehicle: Any, dt: float, duration: float) -> Faults:
        """Build the ``Faults`` pytree of this case.

        For ``vehicle``, physics step ``dt`` [s] and a flight of ``duration`` [s].
        """
        f = no_faults()
        t0 = np.float64(FAULT_ONSET * duration)
        if self.loe is not None:
            f = dataclasses.replace(f, effectiveness=np.array(self.loe), loe_start=t0)
        if self.speed_cap is not None:
            f = dataclasses.replace(f, speed_cap=np.full(4, self.speed_cap), cap_start=t0)
        if self.stuck_rotor1_at_hover:
            hover = float(np.sqrt(float(vehicle.weight) / (4.0 * float(vehicle.K_T))))
            f = dataclasses.replace(
                f,
                stuck=np.array([1.0, 0.0, 0.0, 0.0]),
                stuck_speed=np.full(4, hover),
                stuck_start=t0,
            )
        if self.spike_delay is not None:
            f = dataclasses.replace(
                f,
                spike_delay_steps=np.int32(round(self.spike_delay / dt)),
                spike_start=t0,
                spike_end=np.float64((FAULT_ONSET + SPIKE_LENGTH) * duration),
            )
        return f


FAULT_CASES = (
    FaultCase("none", "no fault: the nominal flight, for reference"),
    FaultCase("loe1-10%", "rotor 1 loses 10 % of its thrust", loe=(0.9, 1.0, 1.0, 1.0)),
    FaultCase("loe1-25%", "rotor 1 loses 25 % of its thrust", loe=(0.75, 1.0, 1.0, 1.0)),
    FaultCase("loe1-50%", "rotor 1 loses 50 % of its thrust", loe=(0.5, 1.0, 1.0, 1.0)),
    FaultCase("loe-all-20%", "every rotor loses 20 % of its thrust", loe=(0.8, 0.8, 0.8, 0.8)),
    FaultCase("cap-600", "rotor speeds capped at 600 rad/s (battery sag)", speed_cap=600.0),
    FaultCase("cap-520", "rotor speeds capped at 520 rad/s (battery sag)", speed_cap=520.0),
    FaultCase(
        "delay-50ms",
        f"sensor delay 50 ms for {SPIKE_LENGTH:.0%} of the flight (a late packet stream)",
        spike_delay=0.05,
    ),
    FaultCase("stuck1", "rotor 1 stuck at the hover speed", stuck_rotor1_at_hover=True),
    FaultCase("dead1", "rotor 1 dead (no thrust, no torque)", loe=(0.0, 1.0, 1.0, 1.0)),
)
"""The faults of the table (onset at :data:`FAULT_ONSET` x the duration)."""

_MAX_DELAY = 0.06
"""Delay line of the fault flights [s]: room for the spike."""


def _config(spec: Any) -> Any:
    from quadctl.campaigns.montecarlo import sim_config

    return dataclasses.replace(
        sim_config(spec), max_sensor_delay=max(_MAX_DELAY, spec.max_sensor_delay)
    )


def _key(spec: Any) -> str:
    """Hash of what every fault flight of ``spec`` shares (each entry is checked apart)."""
    what = {
        "scenario": [spec.vehicle, spec.scenario, spec.omega, spec.duration, spec.dt],
        "delay": spec.sensor_delay,
        "bounds": [spec.max_rms_error, spec.max_error],
        "cases": [dataclasses.asdict(c) for c in FAULT_CASES],
        "onset": [FAULT_ONSET, SPIKE_LENGTH],
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def fly_faults(spec: Any, entry: Any) -> list[dict[str, Any]]:
    """Fly every fault case with controller ``entry`` of ``spec`` (one batch); one record each."""
    from quadctl.campaigns.montecarlo import _gains, _metrics
    from quadctl.sim.api import simulate_batch
    from quadctl.sim.perturbation import Perturbation
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    vehicle = load_vehicle(spec.vehicle)
    sc = build_scenario(spec.scenario, vehicle, omega=spec.omega, duration=spec.duration)
    cases = list(FAULT_CASES)
    if len(cases) % 2:  # an even batch spreads over two host devices; the copy is dropped
        cases.append(cases[-1])
    faults = [c.faults(vehicle, spec.dt, spec.duration) for c in cases]
    pert = Perturbation(faults=stack_trees(faults))
    x0 = sc.initial_state(vehicle)
    r = simulate_batch(
        entry.name,
        sc.reference,
        batched=("perturbation",),
        vehicle=vehicle,
        gains=_gains(entry),
        x0=x0,
        config=_config(spec),
        disturbance=sc.disturbance,
        perturbation=pert,
    )
    recs = []
    for case, m in zip(FAULT_CASES, _metrics(r, spec)):
        survived = (
            m["status"] == "ok"
            and m["rms_error"] <= spec.max_rms_error
            and m["max_error"] <= spec.max_error
        )
        recs.append(
            {
                "label": entry.label,
                "entry": dataclasses.asdict(entry),
                "case": case.name,
                **m,
                "survived": bool(survived),
            }
        )
    return recs


def fault_survival(spec: Any, out: str | Path, progress: Any = None) -> list[dict[str, Any]]:
    """Fly (or reuse from ``out/faults.json``) every fault case for every controller of ``spec``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / FAULTS_FILE
    key = _key(spec)
    stored: dict[str, Any] = {}
    try:
        doc = json.loads(path.read_text())
        if doc.get("key") == key:
            stored = doc.get("flights", {})
    except (OSError, ValueError, AttributeError):  # absent or unreadable: every entry flies again
        stored = {}
    for entry in spec.controllers:
        recs = stored.get(entry.label)
        if not recs or recs[0].get("entry") != dataclasses.asdict(entry):
            stored[entry.label] = fly_faults(spec, entry)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps({"key": key, "flights": stored}, indent=1, sort_keys=True))
            tmp.replace(path)
            if progress:
                recs = [f for f in stored[entry.label] if f["case"] != "none"]
                n = sum(f["survived"] for f in recs)
                progress(f"faults {entry.label}: survives {n} of {len(recs)}")
    return [f for e in spec.controllers for f in stored[e.label]]


def read_fault_survival(spec: Any, out: str | Path) -> list[dict[str, Any]] | None:
    """Return the stored fault flights of ``spec`` in ``out`` (None: absent or other inputs)."""
    try:
        doc = json.loads((Path(out) / FAULTS_FILE).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("key") != _key(spec):
        return None
    fl = doc.get("flights", {})
    recs = [
        f
        for e in spec.controllers
        for f in fl.get(e.label, [])
        if f.get("entry") == dataclasses.asdict(e)
    ]
    return recs or None


def survival_rows(
    spec: Any, flights: list[dict[str, Any]]
) -> tuple[list[str], list[list[str]], list[list[str]]]:
    """Build the table: header, rows and legend.

    One row per controller (``yes`` with the RMS error, or ``no`` with the status or the
    peak error, per case); the legend rows are (case, what happens).
    """
    header = ["controller"] + [c.name for c in FAULT_CASES] + ["faults survived"]
    rows = []
    for e in spec.controllers:
        by_case = {f["case"]: f for f in flights if f["label"] == e.label}
        cells = []
        for c in FAULT_CASES:
            f = by_case.get(c.name)
            if f is None:
                cells.append("-")
            elif f["survived"]:
                cells.append(f"yes ({_num(f['rms_error'])} m)")
            else:
                why = f["status"] if f["status"] != "ok" else f"error {_num(f['max_error'])} m"
                cells.append(f"no ({why})")
        faults = [c for c in FAULT_CASES if c.name != "none"]
        n = sum(bool(by_case.get(c.name, {}).get("survived")) for c in faults)
        rows.append([e.label, *cells, f"{n}/{len(faults)}"])
    legend = [[c.name, c.description] for c in FAULT_CASES]
    return header, rows, legend


def _num(x: float) -> str:
    return "inf" if not math.isfinite(x) else f"{x:.3g}"
