"""Why a run failed, read from the linearisation of the loop it flew.

For a run whose status is not ``ok``, the campaign's loop (controller, its gains, the
vehicle, the physics rate and the sensor delay) is linearised at hover in the scenario's
mode (:func:`quadctl.tuning.linearise.linearise`, the attitude loop alone for the attitude
scenarios) and analysed per axis (:func:`quadctl.tuning.sampled.analyse_axes`). The text
names each axis whose closed loop is unstable, with the growth rate and frequency of its
unstable pole, or else the axis with the smallest phase margin: a run that fails with a
stable linearisation did not fail by a linear instability at hover (saturation, large
angles, or a disturbance offset larger than the run's envelope).

Each (controller entry, mode) is linearised once per report; only failing runs ask.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from quadctl.core.errors import QuadctlError


def _fmt_axis(a: Any) -> str:
    m = a.margins
    return (f"{a.axis} PM {m.phase_margin:.1f} deg, GM {m.gain_margin:.1f} dB, "
            f"delay margin {1e3 * m.delay_margin:.0f} ms")  # fmt: skip


def describe_axes(rows: list[Any], loop: str) -> str:
    """One sentence on a loop's per-axis analysis: its unstable poles, else its weakest axis."""
    unstable = [a for a in rows if not a.stable]
    if unstable:
        parts = []
        for a in unstable:
            p = a.unstable_poles[0]
            parts.append(
                f"{a.axis} unstable (pole growing at {p.growth_rate:.3g} 1/s, "
                f"{p.frequency:.3g} rad/s = {p.frequency / (2 * math.pi):.3g} Hz)"
            )
        return f"linearised {loop} loop at hover: " + "; ".join(parts)
    weakest = min(rows, key=lambda a: a.margins.phase_margin)
    return (f"linearised {loop} loop at hover is stable (weakest: {_fmt_axis(weakest)}): "
            "not a linear instability at hover (see the run: saturation, large angles, or an "
            "offset the gains are too soft to hold)")  # fmt: skip


class LinearReasons:
    """Memoised failure reasons of one campaign's controller entries."""

    def __init__(self, spec: Any) -> None:
        self.spec = spec
        self._cache: dict[tuple[str, bool], str] = {}

    def reason(self, label: str, attitude_only: bool) -> str:
        """Return the linear reason for the entry ``label`` in the given mode."""
        key = (label, attitude_only)
        if key not in self._cache:
            self._cache[key] = self._compute(label, attitude_only)
        return self._cache[key]

    def _compute(self, label: str, attitude_only: bool) -> str:
        from quadctl.campaigns.run import resolve_gains
        from quadctl.controllers import get_controller
        from quadctl.sim.config import SimConfig
        from quadctl.tuning.linearise import linearise
        from quadctl.tuning.sampled import analyse_axes
        from quadctl.vehicle import load_vehicle

        entry = next(c for c in self.spec.controllers if c.label == label)
        loop = "attitude" if attitude_only else "position"
        try:
            cfg = SimConfig(dt=1.0 / self.spec.rate_hz, sensor_delay=self.spec.sensor_delay_s,
                            attitude_only=attitude_only)  # fmt: skip
            if entry.mixer_priority:
                cfg = dataclasses.replace(cfg, mixer_priority=entry.mixer_priority)
            lin = linearise(get_controller(entry.name), load_vehicle(self.spec.vehicle),
                            resolve_gains(entry), cfg)  # fmt: skip
            return describe_axes(analyse_axes(lin, loop), loop)
        except QuadctlError as exc:
            return f"no linear analysis: {exc}"
