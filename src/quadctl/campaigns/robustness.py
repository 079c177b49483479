"""The robustness stages of a campaign: its ``[montecarlo]`` and ``[faults]`` sections.

After the campaign's runs, :func:`run_robustness` flies the Monte Carlo
(:mod:`quadctl.campaigns.montecarlo`) and the fault-survival table
(:mod:`quadctl.campaigns.faults_table`) into the same output folder and the same store
(keyed, checksummed records), holding the folder's lock; the report gets the robustness
section (:func:`robustness_context`, rendered by ``templates/robustness_section.html.j2``
inside the report's page): success rates with their intervals, CDFs of the tracking error,
success against the wind speed, the worst draws with the command that replays each, the
fault-survival table. ``quadctl montecarlo`` is the same Monte Carlo stage on its own.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

from quadctl.campaigns.spec import CampaignSpec
from quadctl.runtime.outdir import locked, prepare_out_dir
from quadctl.sim.config import DEFAULT_MAX_WORK, SimError


def with_flights(spec: CampaignSpec, flights: int | None = None, batch: int | None = None) -> Any:
    """Return ``spec`` with its Monte Carlo capped at ``flights`` per entry and ``batch``."""
    mc = spec.montecarlo
    if mc is None or (flights is None and batch is None):
        return spec
    changes = {"flights": flights or mc.flights, "batch": batch or mc.batch}
    return dataclasses.replace(spec, montecarlo=dataclasses.replace(mc, **changes))


def robustness_work(spec: CampaignSpec) -> int:
    """Estimated physics steps x vehicles of the robustness stages (padding included)."""
    from quadctl.campaigns.montecarlo import estimated_work, stage_scenario

    work = estimated_work(spec) if spec.montecarlo is not None else 0
    if spec.faults is not None:
        fa = spec.faults
        steps = round(stage_scenario(spec, fa.scenario_id).duration * spec.rate_hz)
        work += len(fa.controllers) * (len(fa.cases) + len(fa.cases) % 2) * steps
    return work


def check_work(spec: CampaignSpec, max_work: float) -> None:
    """Refuse robustness stages whose estimated work is over ``max_work``.

    Raises
    ------
    SimError
        Naming the estimate and the limit.
    """
    work = robustness_work(spec)
    if work > max_work:
        raise SimError(
            f"campaign {spec.name}: estimated robustness work {work:.3g} physics steps x "
            f"vehicles is over the limit {max_work:.3g}; lower --flights (--mc-flights) or "
            "raise --max-work if you mean it"
        )


def run_robustness(
    spec: CampaignSpec,
    out: str | Path,
    *,
    progress: Callable[[str], None] | None = None,
    max_work: float = DEFAULT_MAX_WORK,
    faults: bool = True,
    runner: Any = None,
    parallel_batches: int = 1,
) -> dict[str, Any]:
    """Fly (or resume) the campaign's Monte Carlo and fault table into ``out``, locked.

    Returns ``{"montecarlo": {label: flights}, "faults": flights, "faults_flown": n}`` (the
    parts the campaign has). ``faults=False`` skips the fault table (``quadctl montecarlo``).

    Raises
    ------
    OutputError
        If ``out`` cannot be written or another command holds its lock.
    SimError
        If the estimated work is over ``max_work``.
    """
    from quadctl.campaigns.faults_table import fault_survival
    from quadctl.campaigns.montecarlo import local_runner, run_montecarlo

    out = prepare_out_dir(out)
    if not faults:
        spec = dataclasses.replace(spec, faults=None)
    check_work(spec, max_work)
    done: dict[str, Any] = {}
    with locked(out):
        if spec.montecarlo is not None:
            done["montecarlo"] = run_montecarlo(
                spec,
                out,
                runner=runner or local_runner,
                parallel_batches=parallel_batches,
                progress=progress,
            )
        if spec.faults is not None:
            done["faults"], done["faults_flown"] = fault_survival(spec, out, progress)
    return done


def robustness_context(spec: CampaignSpec, out: str | Path) -> dict[str, Any] | None:
    """Return what the report's robustness section shows, from the stored flights.

    None when the campaign has no robustness stage or nothing is flown yet.
    """
    from quadctl.campaigns.faults_table import read_fault_survival
    from quadctl.campaigns.montecarlo import read_flights
    from quadctl.campaigns.montecarlo_report import section_context

    if spec.montecarlo is None and spec.faults is None:
        return None
    flights = read_flights(out, spec) if spec.montecarlo is not None else {}
    faults = read_fault_survival(spec, out)
    if not flights and not faults:
        return None
    source = spec.name if spec.source == f"campaign '{spec.name}'" else spec.source
    return section_context(
        spec,
        flights,
        Path(out) / "figures",
        f"quadctl campaign {source}",
        f"quadctl montecarlo {source} --out {out}",
        faults,
        level=2,
    )
