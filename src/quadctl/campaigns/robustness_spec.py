"""The robustness sections of a campaign file: ``[montecarlo]`` and ``[faults]``.

Both are parts of the campaign's schema (:class:`~quadctl.campaigns.spec.CampaignFile`),
read and checked with the rest of the file; they add stages to the campaign's pipeline
(:mod:`quadctl.campaigns.robustness`). Each flies one of the campaign's ``[[scenarios]]``
(by its ``id``; default the first) with the campaign's controllers (or the ``controllers``
labels it lists), the campaign's ``[settings]`` rate and nominal sensor delay::

    [montecarlo]                 # N perturbed flights per controller entry
    scenario = "figure8-nominal"
    flights = 400                # at most, per entry (early stop: [montecarlo.stop])
    batch = 100                  # flights per batched call
    seed = 2026
    sensors = "optitrack-imu"    # IMU + motion-capture model (quadctl.sensors.imu)
    log_rate_hz = 50.0           # the metrics' samples
    max_sensor_delay_s = 0.02    # the delay line (a drawn delay fits in it)
    wind_bins = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    [montecarlo.wind]            # steady wind of the drawn speed, Dryden turbulence
    [montecarlo.success]         # max_rms_error, max_error [m], max_saturation_time [s]
    [montecarlo.stop]            # ci_width, min_flights
    [montecarlo.uncertainty]     # name = { dist = ..., ... } (quadctl.sim.uncertainty)

    [faults]                     # each fault case once per controller entry
    cases = ["none", "dead1"]    # default: every case of quadctl.campaigns.fault_cases
    max_rms_error = 0.3          # survival bounds [m] (default: the Monte Carlo's success)
    max_error = 1.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import Field, StringConstraints

from quadctl.campaigns.fault_cases import CASE_NAMES, FAULT_CASES, FaultCase
from quadctl.core.schema import FileModel, Slug, finite
from quadctl.sim.config import MAX_DELAY, MAX_RATE_HZ, MIN_RATE_HZ

MAX_FLIGHTS = 1_000_000
"""Most Monte Carlo flights per controller entry."""
MAX_BATCH = 100_000
"""Most flights in one batched call."""
MAX_SEED = 4000
"""Largest seed: every flight's seed (``seed x 1000003 + index``) fits 32 bits."""

_Name = Annotated[str, StringConstraints(min_length=1, max_length=64)]
_Labels = Annotated[list[Slug], Field(min_length=1, max_length=1000)]
_Bound = finite(-1e9, 1e9)


class DistributionTable(FileModel):
    """``name = { dist = ..., low = ..., high = ..., mean = ..., std = ..., relative = ... }``."""

    dist: Literal["uniform", "normal", "truncnormal"]
    low: _Bound | None = None
    high: _Bound | None = None
    mean: _Bound | None = None
    std: _Bound | None = None
    relative: bool = False


class WindTable(FileModel):
    """``[montecarlo.wind]``: Dryden turbulence (W20 = the drawn speed) and its altitude."""

    turbulence: bool = True
    altitude: finite(gt=0.0) = 2.0
    """Altitude the turbulence scales and intensities are evaluated at [m]."""


class SuccessTable(FileModel):
    """``[montecarlo.success]``: what a successful flight stays within."""

    max_rms_error: finite(gt=0.0) = 0.5
    """RMS position error over the flight [m]."""
    max_error: finite(gt=0.0) = 1.5
    """Peak position error [m]."""
    max_saturation_time: finite(0.0, 1e6) = 1.0
    """Time of rotor saturation [s]."""


class StopTable(FileModel):
    """``[montecarlo.stop]``: stop an entry once its 95 % interval is narrower than ``ci_width``."""

    ci_width: finite(0.0, 1.0) = 0.0
    min_flights: Annotated[int, Field(ge=1, le=MAX_FLIGHTS)] = 100


class MonteCarloTable(FileModel):
    """``[montecarlo]`` (see the module docstring)."""

    scenario: Slug | None = None
    controllers: _Labels | None = None
    flights: Annotated[int, Field(ge=1, le=MAX_FLIGHTS)] = 100
    batch: Annotated[int, Field(ge=1, le=MAX_BATCH)] = 100
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    sensors: _Name | None = None
    log_rate_hz: finite(gt=0.0, hi=MAX_RATE_HZ) = 50.0
    controller_rate_hz: finite(MIN_RATE_HZ, MAX_RATE_HZ) | None = None
    max_sensor_delay_s: finite(0.0, MAX_DELAY) | None = None
    wind_bins: Annotated[list[finite(0.0, 1e3)], Field(min_length=2, max_length=64)] = [
        0.0,
        2.0,
        4.0,
        6.0,
        8.0,
        10.0,
    ]
    wind: WindTable = WindTable()
    success: SuccessTable = SuccessTable()
    stop: StopTable = StopTable()
    uncertainty: Annotated[dict[_Name, DistributionTable], Field(max_length=64)] = {}


class FaultsTable(FileModel):
    """``[faults]`` (see the module docstring)."""

    scenario: Slug | None = None
    controllers: _Labels | None = None
    cases: Annotated[list[Literal[CASE_NAMES]], Field(min_length=1)] | None = None  # type: ignore[valid-type]
    max_rms_error: finite(gt=0.0) | None = None
    max_error: finite(gt=0.0) | None = None
    log_rate_hz: finite(gt=0.0, hi=MAX_RATE_HZ) = 50.0
    max_sensor_delay_s: finite(0.0, MAX_DELAY) = 0.06
    """The delay line [s]: room for a delay spike."""


@dataclass(frozen=True)
class MonteCarloSpec:
    """A campaign's validated ``[montecarlo]`` section; units SI."""

    scenario_id: str
    """The ``[[scenarios]]`` entry flown (its scenario, parameters and duration)."""
    controllers: tuple[str, ...]
    """Labels of the controller entries flown."""
    uncertainty: dict[str, Any]
    """Parameter distributions by name (:class:`quadctl.sim.uncertainty.Distribution`)."""
    flights: int
    batch: int
    seed: int
    sensors: str | None
    turbulence: bool
    altitude: float
    """[m]"""
    log_dt: float
    """Logging period of the flights [s]."""
    control_dt: float | None
    """Controller period [s] (None: the physics step)."""
    max_sensor_delay: float
    """Delay line [s]."""
    max_rms_error: float
    """[m]"""
    max_error: float
    """[m]"""
    max_saturation_time: float
    """[s]"""
    ci_width: float
    min_flights: int
    wind_bins: tuple[float, ...]
    """Edges of the wind-speed bins of the report [m/s]."""


@dataclass(frozen=True)
class FaultsSpec:
    """A campaign's validated ``[faults]`` section; units SI."""

    scenario_id: str
    controllers: tuple[str, ...]
    cases: tuple[FaultCase, ...]
    max_rms_error: float
    """Survival bound on the RMS position error [m]."""
    max_error: float
    """Survival bound on the peak position error [m]."""
    log_dt: float
    """[s]"""
    max_sensor_delay: float
    """Delay line [s]."""


def _pick(
    wanted: list[str] | None, known: list[str], what: str, where: str, error: Any
) -> tuple[str, ...]:
    if wanted is None:
        return tuple(known)
    unknown = [w for w in wanted if w not in known]
    if unknown:
        raise error(f"{where}: {what} {unknown[:5]} not in the campaign ({known[:12]})")
    if len(set(wanted)) != len(wanted):
        raise error(f"{where}: {what} listed twice")
    return tuple(wanted)


def montecarlo_spec(
    t: MonteCarloTable,
    src: str,
    scenario_ids: list[str],
    labels: list[str],
    dt: float,
    sensor_delay: float,
    error: Any,
) -> MonteCarloSpec:
    """Check ``[montecarlo]`` against the campaign and return it as a :class:`MonteCarloSpec`.

    Against its scenario ids, labels, physics step ``dt`` [s] and nominal sensor delay [s].

    Raises
    ------
    error
        Naming the key and the rule.
    """
    from quadctl.core.errors import QuadctlError
    from quadctl.sim.uncertainty import distribution_from_dict

    where = f"{src}: key 'montecarlo"
    sid = t.scenario or scenario_ids[0]
    if sid not in scenario_ids:
        raise error(
            f"{where}.scenario': no [[scenarios]] entry has id {sid!r} ({scenario_ids[:12]})"
        )
    unc = {}
    for name, d in t.uncertainty.items():
        try:
            unc[name] = distribution_from_dict(name, d.model_dump(exclude_none=True))
        except QuadctlError as exc:
            raise error(f"{where}.uncertainty': {exc}") from None
    rate = unc.get("controller_rate")
    if rate is not None:
        if rate.relative or not rate.bounds[0] > 0:
            raise error(
                f"{where}.uncertainty.controller_rate': absolute [Hz] with a positive lower "
                "bound (uniform or truncnormal with low > 0)"
            )
        if t.controller_rate_hz is not None:
            raise error(
                f"{where}.controller_rate_hz': a drawn 'controller_rate' needs the controller at "
                "the physics step: leave 'controller_rate_hz' out"
            )
    bins = tuple(t.wind_bins)
    if any(b >= a for a, b in zip(bins[1:], bins[:-1])):
        raise error(f"{where}.wind_bins': must increase (speeds [m/s]), got {list(bins)[:12]}")
    delay = unc.get("sensor_delay")
    need = max(sensor_delay, delay.bounds[1] if delay is not None else 0.0)
    max_delay = t.max_sensor_delay_s if t.max_sensor_delay_s is not None else need
    if max_delay < need - 1e-12:
        raise error(
            f"{where}.max_sensor_delay_s': {max_delay:g} s is shorter than the delays flown "
            f"(up to {need:g} s)"
        )
    return MonteCarloSpec(
        scenario_id=sid,
        controllers=_pick(t.controllers, labels, "controllers", f"{where}.controllers'", error),
        uncertainty=unc,
        flights=t.flights,
        batch=t.batch,
        seed=t.seed,
        sensors=t.sensors,
        turbulence=t.wind.turbulence,
        altitude=t.wind.altitude,
        log_dt=1.0 / t.log_rate_hz,
        control_dt=None if t.controller_rate_hz is None else 1.0 / t.controller_rate_hz,
        max_sensor_delay=max_delay,
        max_rms_error=t.success.max_rms_error,
        max_error=t.success.max_error,
        max_saturation_time=t.success.max_saturation_time,
        ci_width=t.stop.ci_width,
        min_flights=t.stop.min_flights,
        wind_bins=bins,
    )


def faults_spec(
    t: FaultsTable,
    src: str,
    scenario_ids: list[str],
    labels: list[str],
    mc: MonteCarloSpec | None,
    error: Any,
) -> FaultsSpec:
    """Check ``[faults]`` against the campaign and return it as a :class:`FaultsSpec`.

    The survival bounds default to the Monte Carlo's success bounds (else 0.5 m and 1.5 m),
    the scenario to the Monte Carlo's (else the first).

    Raises
    ------
    error
        Naming the key and the rule.
    """
    where = f"{src}: key 'faults"
    sid = t.scenario or (mc.scenario_id if mc is not None else scenario_ids[0])
    if sid not in scenario_ids:
        raise error(
            f"{where}.scenario': no [[scenarios]] entry has id {sid!r} ({scenario_ids[:12]})"
        )
    names = list(_pick(t.cases, list(CASE_NAMES), "cases", f"{where}.cases'", error))
    cases = tuple(c for c in FAULT_CASES if c.name in names)
    spike = max((c.spike_delay or 0.0 for c in cases), default=0.0)
    if t.max_sensor_delay_s < spike - 1e-12:
        raise error(
            f"{where}.max_sensor_delay_s': {t.max_sensor_delay_s:g} s is shorter than the delay "
            f"spike ({spike:g} s)"
        )
    return FaultsSpec(
        scenario_id=sid,
        controllers=_pick(t.controllers, labels, "controllers", f"{where}.controllers'", error),
        cases=cases,
        max_rms_error=t.max_rms_error or (mc.max_rms_error if mc is not None else 0.5),
        max_error=t.max_error or (mc.max_error if mc is not None else 1.5),
        log_dt=1.0 / t.log_rate_hz,
        max_sensor_delay=t.max_sensor_delay_s,
    )
