"""What the thesis says about its chapter-4 results, to print beside the measured numbers.

Each claim names the controller it is about (registry name; it applies to the runs of
that controller with its preset gains, whatever their feed-forward or mixer priority),
the metric it speaks to, the thesis's figure/section, and how the measured value is
checked: against a range (``check``), or against the same metric of other runs
(``versus``, a comparative claim: the verdict shows both sides).

Verdicts are consistent with the runs' status: a run that failed (any status but ``ok``)
cannot agree with anything (its verdict says so), and a comparison whose other side
failed is "not comparable".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class Versus:
    """The other side of a comparative claim."""

    scenario: str
    """Scenario name the other runs fly."""
    controllers: tuple[str, ...]
    """Controller names (preset gains) on the other side."""
    metric: tuple[str, str]
    """(axis, metric name) compared."""
    holds: Callable[[float, list[float]], bool]
    """True when the claim holds for (this value, the other side's values)."""
    amplitude_deg: float | None = None
    omega_rad_s: float | None = None


@dataclass(frozen=True)
class Claim:
    """A statement of the thesis about one scenario and controller."""

    scenario: str
    controller: str
    text: str
    where: str
    metric: tuple[str, str]
    """(axis, metric name) the statement is about."""
    check: Callable[[float], bool] | None = None
    """True when the measured value agrees with the statement (absolute claims)."""
    versus: Versus | None = None
    """The other side of a comparative claim."""
    amplitude_deg: float | None = None
    """The set-point amplitude the statement was made for (None: any)."""
    omega_rad_s: float | None = None
    """The reference frequency the statement was made for (None: any)."""


_OTHERS = ("backstepping", "integral-backstepping", "geometric", "pid")
_NONLINEAR = ("backstepping", "integral-backstepping", "coupled-integral-backstepping", "geometric")

CLAIMS: tuple[Claim, ...] = (
    Claim(
        "pitch-step",
        "backstepping",
        "reaches 90 % of the 30° step in about 0.5 s",
        "4.2.1, Fig. 4.4",
        ("pitch", "rise_time_s"),
        lambda v: 0.35 <= v <= 0.65,
        amplitude_deg=30.0,
    ),
    Claim(
        "pitch-step",
        "backstepping",
        "reaches the final value in about 1 s",
        "4.2.1, Fig. 4.4",
        ("pitch", "settling_time_s"),
        lambda v: 0.6 <= v <= 1.5,
        amplitude_deg=30.0,
    ),
    Claim(
        "yaw-step",
        "backstepping",
        "slower than pitch (Izz > Iyy)",
        "4.2.1, Fig. 4.5",
        ("yaw", "rise_time_s"),
        versus=Versus(
            "pitch-step", ("backstepping",), ("pitch", "rise_time_s"), lambda v, o: v > max(o), 30.0
        ),
        amplitude_deg=30.0,
    ),
    Claim(
        "pitch-sine",
        "backstepping",
        "lags the 2 rad/s sine by about 0.2 s",
        "4.2.1, Fig. 4.6",
        ("pitch", "phase_lag_s"),
        lambda v: 0.12 <= v <= 0.28,
        omega_rad_s=2.0,
    ),
    Claim(
        "yaw-sine",
        "backstepping",
        "lags the 2 rad/s sine by about 0.2 s",
        "4.2.1, Fig. 4.7",
        ("yaw", "phase_lag_s"),
        lambda v: 0.12 <= v <= 0.28,
        omega_rad_s=2.0,
    ),
    Claim(
        "pitch-step",
        "integral-backstepping",
        "about 0.1 s faster than backstepping on the step",
        "4.3.1, Fig. 4.14",
        ("pitch", "rise_time_s"),
        versus=Versus(
            "pitch-step",
            ("backstepping",),
            ("pitch", "rise_time_s"),
            lambda v, o: 0.05 <= o[0] - v <= 0.15,
            30.0,
        ),
        amplitude_deg=30.0,
    ),
    Claim(
        "yaw-step",
        "integral-backstepping",
        "overshoots on the yaw step (aggressive yaw tuning)",
        "4.3.1, Fig. 4.15",
        ("yaw", "overshoot_pct"),
        lambda v: v > 2.0,
        amplitude_deg=30.0,
    ),
    Claim(
        "pitch-step",
        "coupled-integral-backstepping",
        "slower step response than the other laws",
        "4.4.1, Fig. 4.21",
        ("pitch", "rise_time_s"),
        versus=Versus(
            "pitch-step", _OTHERS, ("pitch", "rise_time_s"), lambda v, o: v > max(o), 30.0
        ),
        amplitude_deg=30.0,
    ),
    Claim(
        "pitch-sine",
        "coupled-integral-backstepping",
        "sine tracking error up to 40 % below integral backstepping",
        "4.4.1, Fig. 4.25",
        ("pitch", "rms_deg"),
        versus=Versus(
            "pitch-sine",
            ("integral-backstepping",),
            ("pitch", "rms_deg"),
            lambda v, o: 0.6 * o[0] <= v < o[0],
            omega_rad_s=2.0,
        ),
        omega_rad_s=2.0,
    ),
    Claim(
        "roll-step",
        "pid",
        "linear control holds about 20° of attitude; beyond, it worsens rapidly (a 30° step)",
        "Introduction",
        ("roll", "settling_time_s"),
        versus=Versus(
            "roll-step", _NONLINEAR, ("roll", "settling_time_s"), lambda v, o: v > max(o), 30.0
        ),
        amplitude_deg=30.0,
    ),
    Claim(
        "figure8",
        "pid",
        "linear control worsens beyond about 20° of tilt (the 1.35 rad/s figure-8 asks 20-30°)",
        "Introduction",
        ("y", "rms_m"),
        versus=Versus(
            "figure8", _NONLINEAR, ("y", "rms_m"), lambda v, o: v > max(o), omega_rad_s=1.35
        ),
        omega_rad_s=1.35,
    ),
    Claim(
        "figure8",
        "geometric",
        "follows the figure-8 at 0.5 rad/s with errors far smaller than the others",
        "4.5.1, Figs. 4.28-4.29",
        ("x", "rms_m"),
        versus=Versus(
            "figure8",
            ("backstepping", "integral-backstepping", "coupled-integral-backstepping", "pid"),
            ("x", "rms_m"),
            lambda v, o: v < 0.5 * min(o),
            omega_rad_s=0.5,
        ),
        omega_rad_s=0.5,
    ),
)


def _fits(want: float | None, got: float | None) -> bool:
    return want is None or (got is not None and abs(want - got) < 1e-9)


def applies(
    m: dict[str, Any],
    scenario: str,
    controller: str,
    amplitude_deg: float | None,
    omega_rad_s: float | None,
) -> bool:
    """Return True when metrics ``m`` are a run of ``controller`` (preset gains) on ``scenario``."""
    name = m.get("controller_name", m["controller"])
    return (
        m["scenario"] == scenario
        and name == controller
        and m.get("preset_gains", True)
        and _fits(amplitude_deg, m.get("amplitude_deg"))
        and _fits(omega_rad_s, m.get("omega_rad_s"))
    )


TUNED_SUFFIX = "-tuned"
"""A campaign entry labelled ``<controller>-tuned`` flies that controller's tuned gain set."""


def claim_view(metrics: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Return ``metrics`` with the runs the claims read marked as the law's own gains.

    Where a campaign flies a controller's tuned set (label ``<controller>-tuned``), the
    thesis's claims are read from it: the comparison is then between laws rather than
    between gain tables. Laws without one keep their preset runs.
    """

    def name(m: dict[str, Any]) -> str:
        return m.get("controller_name", m["controller"])

    tuned = {name(m) for m in metrics if m["controller"] == name(m) + TUNED_SUFFIX}
    return [
        {**m, "preset_gains": m["controller"] == name(m) + TUNED_SUFFIX} if name(m) in tuned else m
        for m in metrics
    ]


def claims_for(m: dict[str, Any]) -> list[Claim]:
    """Return the thesis's statements about the run with metrics ``m``."""
    return [
        c for c in CLAIMS if applies(m, c.scenario, c.controller, c.amplitude_deg, c.omega_rad_s)
    ]


def _value(m: dict[str, Any], metric: tuple[str, str]) -> float | None:
    v = m.get("axes", {}).get(metric[0], {}).get(metric[1])
    if v is None or (isinstance(v, float) and v != v):
        return None
    return float(v)


def _other_side(
    vs: Versus, metrics: list[dict[str, Any]], feedforward: str | None
) -> list[dict[str, Any]]:
    """One run per controller on the other side.

    The plain entry (label = name) first, with the same feed-forward as this run where there is such
    a run.
    """
    out = []
    for name in vs.controllers:
        cands = [
            m for m in metrics if applies(m, vs.scenario, name, vs.amplitude_deg, vs.omega_rad_s)
        ]
        cands.sort(key=lambda m: (m.get("feedforward") != feedforward, m["controller"] != name))
        if cands:
            out.append(cands[0])
    return out


def verdict(
    claim: Claim, m: dict[str, Any], metrics: list[dict[str, Any]] | None = None
) -> tuple[str, str]:
    """Return (what was measured, verdict) of a claim for the run with metrics ``m``.

    The verdict is "agrees" or "differs" only for runs whose status is ok (and, for a
    comparative claim, whose other side is ok too); otherwise it says why there is none.
    """
    axis, name = claim.metric
    v = _value(m, claim.metric)
    shown = f"{axis} {name} = {'—' if v is None else format(v, '.4g')}"
    if m.get("status") != "ok":
        return shown, f"run failed ({m.get('status')}): cannot agree"
    if v is None:
        return shown, "not measured (metric undefined)"
    if claim.versus is None:
        return shown, "agrees" if claim.check(v) else "differs"
    vs = claim.versus
    others = _other_side(vs, metrics or [], m.get("feedforward"))
    if not others:
        return shown, "not comparable: the other side was not flown"
    parts = []
    for o in others:
        ov = _value(o, vs.metric)
        parts.append(
            f"{o['controller']} ({vs.scenario}) {vs.metric[0]} {vs.metric[1]} = "
            f"{'—' if ov is None else format(ov, '.4g')}"
            + ("" if o["status"] == "ok" else f" [{o['status']}]")
        )
    shown = f"{shown} vs " + "; ".join(parts)
    failed = [o for o in others if o["status"] != "ok" or _value(o, vs.metric) is None]
    if failed:
        return shown, "not comparable: " + ", ".join(
            f"{o['controller']} {o['status']}" for o in failed
        )
    return shown, "agrees" if vs.holds(v, [_value(o, vs.metric) for o in others]) else "differs"
