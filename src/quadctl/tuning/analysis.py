"""``quadctl.analyze``: the linear analysis ``quadctl analyze`` prints, from Python.

One model by default for the command line and the API: the simulated loop linearised at
hover (``model="sim"``, :mod:`quadctl.tuning.sampled`: RK4 plant, rotor damping, mixer,
motor lag, the simulator's sensor delay in samples, the controller at its rate). The
thesis's continuous-time per-axis model stays available as ``model="thesis"``
(:func:`quadctl.tuning.design.analyze_thesis`, as ``quadctl analyze --model thesis``).
Both default to the controller's preset gains, as ``quadctl analyze`` does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from quadctl.core.errors import QuadctlError
from quadctl.tuning.errors import TuningError
from quadctl.vehicle.params import VehicleParams

MODELS = ("sim", "thesis")
"""The linear models :func:`analyze` offers."""

_ATTITUDE = ("roll", "pitch", "yaw")
_POSITION = ("x", "y", "z")


def _gain_set(ctrl: Any, gains: Any) -> Any:
    """Return the controller's gain set from None (preset), a name/path, a mapping or a gain set."""
    from quadctl.controllers.gain_presets import resolve_gains_path
    from quadctl.controllers.gains import gains_from_dict, load_gains

    if gains is None or gains == "thesis":
        return ctrl.default_gains()
    if isinstance(gains, str):
        return load_gains(ctrl.name, resolve_gains_path(gains))
    if isinstance(gains, Mapping):
        return gains_from_dict(ctrl.gains_type, dict(gains), f"gains of '{ctrl.name}'")
    return gains


def analyze(
    controller: str,
    gains: Any = None,
    *,
    model: str = "sim",
    vehicle: str | VehicleParams = "flyart",
    delay: float | None = None,
    axes: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Linear-loop metrics per axis, on the model ``quadctl analyze`` uses by default.

    Parameters
    ----------
    controller
        A registered controller name.
    gains
        None or ``"thesis"``: the controller's preset (what ``quadctl analyze`` takes);
        a shipped gain preset name or gains file; a mapping gain name -> value over the
        preset; or a gain set of the controller's type.
    model
        ``"sim"`` (default): the simulated loop linearised at hover, as ``quadctl analyze``;
        ``"thesis"``: the thesis's continuous-time exact-delay model
        (``quadctl analyze --model thesis``).
    vehicle
        Vehicle preset name, file or ``VehicleParams`` (default ``flyart``).
    delay
        Sensor delay [s]; default the simulator's 0.01 s (``"sim"``) or the thesis's
        tuning delay 0.02 s (``"thesis"``), as the command line.
    axes
        Axes to report (default all six).

    Returns
    -------
    dict
        Axis -> its analysis. ``"sim"``: :class:`quadctl.tuning.sampled.AxisAnalysis`,
        roll, pitch and yaw from the attitude loop (thesis 4.2.1), x, y and z from the
        position loop. ``"thesis"``: :class:`quadctl.tuning.design.AxisAnalysis`. Both
        have ``.margins`` (crossover, phase, gain and delay margins).

    Raises
    ------
    TuningError
        On an unknown model, controller or axis, or invalid gains or delay.
    """
    if model not in MODELS:
        raise TuningError(f"model must be one of {list(MODELS)}, got {model!r}")
    wanted = tuple(axes) if axes is not None else _ATTITUDE + _POSITION
    bad = [a for a in wanted if a not in _ATTITUDE + _POSITION]
    if bad:
        raise TuningError(f"unknown axis '{bad[0]}'; use one of {list(_ATTITUDE + _POSITION)}")
    from quadctl.controllers import get_controller
    from quadctl.controllers.gains import gains_to_dict
    from quadctl.vehicle import load_vehicle

    try:
        ctrl = get_controller(controller)
        g = _gain_set(ctrl, gains)
        veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None
    if model == "thesis":
        from quadctl.tuning.design import THESIS_DELAY, analyze_thesis

        d = THESIS_DELAY if delay is None else delay
        return analyze_thesis(ctrl.name, gains_to_dict(g), delay=d, vehicle=veh, axes=wanted)
    from quadctl.sim.config import SimConfig
    from quadctl.tuning.linearise import linearise
    from quadctl.tuning.sampled import analyse_axes, loop_config

    cfg = SimConfig()
    if delay is not None:
        try:
            cfg = dataclasses.replace(cfg, sensor_delay=float(delay))
        except (TypeError, ValueError, QuadctlError) as exc:
            raise TuningError(f"delay: {exc}") from None
    out: dict[str, Any] = {}
    for loop, names in (("attitude", _ATTITUDE), ("position", _POSITION)):
        if not any(a in wanted for a in names):
            continue
        rows = analyse_axes(linearise(ctrl, veh, g, loop_config(cfg, loop)), loop)
        out.update({r.axis: r for r in rows if r.axis in names and r.axis in wanted})
    return {a: out[a] for a in wanted}
