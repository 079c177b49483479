"""Parameter uncertainty.

Distributions over vehicle parameters, delay and wind, drawn reproducibly from a seed.

A :class:`Distribution` is uniform, normal or truncated normal, over an absolute value or,
with ``relative = true``, over the relative change ``x`` of a nominal value (the parameter
becomes ``nominal * (1 + x)``; one factor per parameter, applied to all its elements, so an
inertia tensor keeps its shape and the triangle inequality). Draw ``i`` of seed ``s`` uses
its own generator ``numpy.random.default_rng([s, i])``: any single draw can be reproduced
without drawing the others (the Monte Carlo's replay relies on it).

What can be drawn (:data:`DRAWABLE`): every scalar or per-axis field of ``VehicleParams``
(mass, inertia, K_T, K_Q, arm_length, motor_time_constant, motor_gain, drag coefficients,
...), ``sensor_delay`` [s] (a per-run delay, exact in physics steps), ``controller_rate``
[Hz] (a per-run controller period, rounded to a whole number of physics steps:
``Perturbation.control_every``), ``wind_speed`` [m/s] (steady horizontal wind, also the
Dryden ``W20``) and ``wind_direction`` [deg, towards which it blows, from North].
"""

from __future__ import annotations

import abc
import dataclasses
import math
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, RootModel, model_validator
from scipy import stats

from quadctl.core.errors import QuadctlError
from quadctl.core.schema import FileModel, finite, quote, validate
from quadctl.vehicle.params import VehicleParams


class UncertaintyError(QuadctlError):
    """An invalid distribution or an unknown uncertain parameter."""


KINDS = ("uniform", "normal", "truncnormal")
"""The distributions an ``[uncertainty]`` entry may name (``dist``)."""
NON_VEHICLE = ("sensor_delay", "controller_rate", "wind_speed", "wind_direction")
DRAWABLE = (
    tuple(f.name for f in dataclasses.fields(VehicleParams) if f.name != "name") + NON_VEHICLE
)
"""Names that a distribution can be put on."""


@dataclass(frozen=True)
class Distribution:
    """One distribution (see the module docstring)."""

    kind: str
    """"uniform" (low, high), "normal" (mean, std) or "truncnormal" (mean, std, low, high)."""
    low: float = -math.inf
    high: float = math.inf
    mean: float = 0.0
    std: float = 0.0
    relative: bool = False
    """Whether the value is a relative change of the nominal value."""

    def sample(self, rng: np.random.Generator) -> float:
        """One sample."""
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.kind == "normal":
            return float(rng.normal(self.mean, self.std))
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return float(stats.truncnorm.rvs(a, b, loc=self.mean, scale=self.std, random_state=rng))

    @property
    def bounds(self) -> tuple[float, float]:
        """Support of the distribution."""
        return (self.low, self.high) if self.kind != "normal" else (-math.inf, math.inf)


class _Entry(FileModel):
    """Keys common to every distribution of an ``[uncertainty]`` table."""

    relative: bool = False
    """Whether the value is a relative change of the nominal value."""

    @abc.abstractmethod
    def _support_low(self) -> float:
        """Return the lowest value the distribution can draw."""

    @model_validator(mode="after")
    def _relative_above_minus_one(self) -> _Entry:
        if self.relative and self._support_low() <= -1.0:
            raise ValueError(
                "a relative change must stay above -1 (-100 %) "
                "(for a normal distribution: mean - 6 std)"
            )
        return self


class _Bounded(_Entry):
    low: finite()
    """Lower bound of the support [the parameter's unit, or relative]."""
    high: finite()
    """Upper bound of the support."""

    @model_validator(mode="after")
    def _low_below_high(self) -> _Bounded:
        if not self.low < self.high:
            raise ValueError("'low' must be below 'high'")
        return self

    def _support_low(self) -> float:
        return self.low


class UniformEntry(_Bounded):
    """``{dist = "uniform", low = ..., high = ...}``."""

    dist: Literal["uniform"]


class NormalEntry(_Entry):
    """``{dist = "normal", mean = ..., std = ...}``."""

    dist: Literal["normal"]
    mean: finite()
    """Mean."""
    std: finite(gt=0.0)
    """Standard deviation (positive)."""

    def _support_low(self) -> float:
        return self.mean - 6.0 * self.std  # a relative normal stays above -1 to 6 std


class TruncNormalEntry(_Bounded):
    """``{dist = "truncnormal", mean = ..., std = ..., low = ..., high = ...}``."""

    dist: Literal["truncnormal"]
    mean: finite()
    """Mean of the untruncated normal."""
    std: finite(gt=0.0)
    """Its standard deviation (positive)."""


DistributionEntry = Annotated[
    UniformEntry | NormalEntry | TruncNormalEntry, Field(discriminator="dist")
]
"""One entry of an ``[uncertainty]`` table (the schema: unknown keys refused, numbers finite)."""


class UncertaintyTable(RootModel[dict[str, DistributionEntry]]):
    """An ``[uncertainty]`` table: drawable name (:data:`DRAWABLE`) -> its distribution."""


def uncertainty_from_dict(table: Any, src: str = "uncertainty") -> dict[str, Distribution]:
    """Validate an ``[uncertainty]`` table (:class:`UncertaintyTable`) into distributions.

    Raises
    ------
    UncertaintyError
        A name that cannot be drawn, or an entry that breaks the schema (unknown ``dist``, a
        key its kind does not take, missing or non-finite numbers, low >= high, std <= 0, a
        relative change reaching -100 %), naming ``src`` and the key.
    """
    if isinstance(table, dict):
        unknown = [n for n in table if n not in DRAWABLE]
        if unknown:
            raise UncertaintyError(
                f"{src}: cannot draw {quote(unknown[0])}; drawable: {', '.join(DRAWABLE)}"
            )
    model = validate(UncertaintyTable, table, src, UncertaintyError, hide=KINDS)
    return {
        name: Distribution(
            kind=entry.dist,
            relative=entry.relative,
            **entry.model_dump(exclude={"dist", "relative"}),
        )
        for name, entry in model.root.items()
    }


def distribution_from_dict(name: str, d: Any) -> Distribution:
    """Validate one ``name = {dist = ..., ...}`` entry of an ``[uncertainty]`` table.

    Raises
    ------
    UncertaintyError
        As :func:`uncertainty_from_dict`.
    """
    return uncertainty_from_dict({name: d})[name]


@dataclass(frozen=True)
class Draw:
    """The values of one draw: ``{name: value}`` (relative changes already applied)."""

    index: int
    values: dict[str, float]
    """Drawn values (absolute, in SI units; ``wind_direction`` in degrees)."""
    factors: dict[str, float]
    """The relative changes drawn for relative distributions."""


def draw(
    uncertainty: dict[str, Distribution], vehicle: VehicleParams, seed: int, index: int
) -> Draw:
    """Draw number ``index`` of ``seed`` (reproducible on its own)."""
    rng = np.random.default_rng([int(seed), int(index)])
    values: dict[str, float] = {}
    factors: dict[str, float] = {}
    for name in sorted(uncertainty):  # a fixed order: the draw does not depend on the spec's order
        dist = uncertainty[name]
        x = dist.sample(rng)
        if dist.relative:
            factors[name] = x
            nominal = getattr(vehicle, name) if name not in NON_VEHICLE else None
            if nominal is None:
                raise UncertaintyError(
                    f"'{name}' has no nominal value; give it as absolute (relative = false)"
                )
            values[name] = float(np.mean(nominal)) * (1.0 + x)
        else:
            values[name] = x
    return Draw(index=index, values=values, factors=factors)


def apply_to_vehicle(
    vehicle: VehicleParams, d: Draw, uncertainty: dict[str, Distribution]
) -> VehicleParams:
    """Return the vehicle of a draw.

    Relative changes scale the nominal (all elements alike), absolute values replace it (broadcast
    to its shape).
    """
    changes: dict[str, Any] = {}
    for name, value in d.values.items():
        if name in NON_VEHICLE:
            continue
        nominal = np.asarray(getattr(vehicle, name), dtype=np.float64)
        if uncertainty[name].relative:
            changes[name] = nominal * (1.0 + d.factors[name])
        else:
            changes[name] = np.broadcast_to(np.float64(value), nominal.shape).copy()
        if np.any(changes[name] < 0) or (
            name not in ("drag_linear", "drag_quadratic", "rotor_drag")
            and np.any(changes[name] <= 0)
        ):
            raise UncertaintyError(
                f"draw {d.index}: '{name}' = {changes[name]} is not physical (must be positive)"
            )
    return dataclasses.replace(vehicle, **changes)
