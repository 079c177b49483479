"""The fault stage of a campaign: each fault case flown by each controller entry.

A campaign's ``[faults]`` section (:mod:`quadctl.campaigns.robustness_spec`) names one of
its scenarios and the cases (:data:`~quadctl.campaigns.fault_cases.FAULT_CASES`). Every
entry flies the scenario on the nominal vehicle (no wind, no parameter draws, the
campaign's nominal sensor delay, sensors off) once per case, the fault switching on at
:data:`~quadctl.campaigns.fault_cases.FAULT_ONSET` x the flight's duration. The stage is
the pipeline's: the cases of one entry fly as one batch (``simulate_batch`` over the
``Faults`` pytree, the entry's gains resolved as every run's), are assessed
(:func:`~quadctl.campaigns.montecarlo.flight_metrics`) and stored as one record of the
campaign store (``DIR/faults/<label>/metrics.json``, keyed by the contents of every input:
a changed input flies again). A flight *survives* when its run status is ok (not diverged,
lost control, unstable or on the ground) and its position error stays within the
section's bounds (RMS <= ``max_rms_error``, peak <= ``max_error``); the rotor-saturation
time is listed beside it but not judged (a capped or dead rotor saturates by design). The
thesis's laws are not expected to survive a dead rotor.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Callable

from quadctl.campaigns.fault_cases import FAULT_ONSET, SPIKE_LENGTH
from quadctl.campaigns.montecarlo import (
    entry,
    flight_metrics,
    nominal_vehicle,
    stage_scenario,
    stage_sim_config,
)
from quadctl.campaigns.run import resolve_gains
from quadctl.campaigns.spec import CampaignError, CampaignSpec, stage_run
from quadctl.campaigns.store import entry_inputs, hash_key, read_record, write_record
from quadctl.core.pytree import stack_trees
from quadctl.runtime.outdir import inside, locked, prepare_out_dir

FAULTS_DIR = "faults"
"""Folder of the fault records inside a campaign's output folder."""


def faults_of(spec: CampaignSpec) -> Any:
    """Return the campaign's :class:`~quadctl.campaigns.robustness_spec.FaultsSpec`.

    Raises
    ------
    CampaignError
        If the campaign has no ``[faults]`` section.
    """
    if spec.faults is None:
        raise CampaignError(f"campaign {spec.name} ({spec.source}) has no [faults] section")
    return spec.faults


def sim_config(spec: CampaignSpec, label: str) -> Any:
    """Return the ``SimConfig`` of the fault flights of entry ``label``."""
    fa = faults_of(spec)
    return stage_sim_config(
        spec, fa.scenario_id, label, max_sensor_delay=fa.max_sensor_delay, log_dt=fa.log_dt
    )


def faults_key(spec: CampaignSpec, label: str) -> str:
    """Key of an entry's fault record: its inputs, the scenario, the cases and the bounds."""
    fa = faults_of(spec)
    run = stage_run(spec, fa.scenario_id, label)
    return hash_key(
        {
            "stage": "faults",
            "run": {k: v for k, v in dataclasses.asdict(run).items() if k != "run_id"},
            "cases": [dataclasses.asdict(c) for c in fa.cases],
            "onset": [FAULT_ONSET, SPIKE_LENGTH],
            "bounds": [fa.max_rms_error, fa.max_error],
            "log_dt": fa.log_dt,
            "max_sensor_delay": fa.max_sensor_delay,
            **entry_inputs(spec, entry(spec, label), run.feedforward),
        }
    )


def fly_faults(spec: CampaignSpec, label: str) -> list[dict[str, Any]]:
    """Fly and assess every fault case with entry ``label`` (one batch); one record each."""
    from quadctl.sim.api import simulate_batch
    from quadctl.sim.perturbation import Perturbation

    fa = faults_of(spec)
    vehicle = nominal_vehicle(spec)
    sc = stage_scenario(spec, fa.scenario_id)
    cases = list(fa.cases)
    if len(cases) % 2:  # an even batch spreads over two host devices; the copy is dropped
        cases.append(cases[-1])
    dt = 1.0 / spec.rate_hz
    faults = [c.faults(vehicle, dt, sc.duration) for c in cases]
    e = entry(spec, label)
    r = simulate_batch(
        e.name,
        sc.reference,
        batched=("perturbation",),
        vehicle=vehicle,
        gains=resolve_gains(e),
        x0=sc.initial_state(vehicle),
        config=sim_config(spec, label),
        disturbance=sc.disturbance,
        perturbation=Perturbation(faults=stack_trees(faults)),
    )
    recs = []
    for case, m in zip(fa.cases, flight_metrics(r, fa)):
        del m["success"]  # survival is judged here (no saturation limit)
        survived = m["status"] == "ok" and m["rms_error"] <= fa.max_rms_error
        survived = survived and m["max_error"] <= fa.max_error
        recs.append({"label": label, "case": case.name, **m, "survived": bool(survived)})
    return recs


def _folder(out: Path, label: str) -> Path:
    return inside(out, FAULTS_DIR, label)


def stored_faults(out: Path, spec: CampaignSpec, label: str) -> list[dict[str, Any]] | None:
    """Return the intact fault flights of ``label`` flown with the current inputs, else None."""
    m, _ = read_record(_folder(out, label))
    if m is None or m.get("settings_key") != faults_key(spec, label):
        return None
    return [
        {
            k: (math.inf if v is None and k.endswith(("_error", "_time")) else v)
            for k, v in f.items()
        }
        for f in m.get("flights", [])
    ]


def fault_survival(
    spec: CampaignSpec, out: str | Path, progress: Callable[[str], None] | None = None
) -> tuple[list[dict[str, Any]], int]:
    """Fly (or reuse) every fault case for every entry; returns (the flights, entries flown).

    The output folder is locked while the records are written.
    """
    out = prepare_out_dir(out)
    flights, flown = [], 0
    with locked(out):
        for label in faults_of(spec).controllers:
            recs, new = _entry_faults(spec, out, label, progress)
            flights += recs
            flown += new
    return flights, flown


def _entry_faults(
    spec: CampaignSpec, out: Path, label: str, progress: Callable[[str], None] | None
) -> tuple[list[dict[str, Any]], int]:
    """Return an entry's fault flights (stored, or flown and stored) and 1 if flown."""
    recs = stored_faults(out, spec, label)
    if recs is not None:
        return recs, 0
    recs = fly_faults(spec, label)
    write_record(_folder(out, label), {"flights": recs}, faults_key(spec, label))
    if progress:
        hit = [f for f in recs if f["case"] != "none"]
        n = sum(f["survived"] for f in hit)
        progress(f"faults {label}: survives {n} of {len(hit)}")
    return recs, 1


def read_fault_survival(spec: CampaignSpec, out: str | Path) -> list[dict[str, Any]] | None:
    """Return the stored fault flights of ``spec`` in ``out`` (None: none flown yet)."""
    if spec.faults is None:
        return None
    recs = [
        f for label in spec.faults.controllers for f in stored_faults(Path(out), spec, label) or []
    ]
    return recs or None


def survival_rows(
    spec: CampaignSpec, flights: list[dict[str, Any]]
) -> tuple[list[str], list[list[str]], list[list[str]]]:
    """Build the table: header, rows and legend.

    One row per controller (``yes`` with the RMS error, or ``no`` with the status or the
    peak error, per case); the legend rows are (case, what happens).
    """
    header = ["controller"] + [c.name for c in faults_of(spec).cases] + ["faults survived"]
    rows = []
    for label in faults_of(spec).controllers:
        by_case = {f["case"]: f for f in flights if f["label"] == label}
        cells = []
        for c in faults_of(spec).cases:
            f = by_case.get(c.name)
            if f is None:
                cells.append("-")
            elif f["survived"]:
                cells.append(f"yes ({_num(f['rms_error'])} m)")
            else:
                why = f["status"] if f["status"] != "ok" else f"error {_num(f['max_error'])} m"
                cells.append(f"no ({why})")
        faults = [c for c in faults_of(spec).cases if c.name != "none"]
        n = sum(bool(by_case.get(c.name, {}).get("survived")) for c in faults)
        rows.append([label, *cells, f"{n}/{len(faults)}"])
    legend = [[c.name, c.description] for c in faults_of(spec).cases]
    return header, rows, legend


def _num(x: float) -> str:
    return "inf" if not math.isfinite(x) else f"{x:.3g}"
