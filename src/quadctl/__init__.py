"""quadctl: nonlinear attitude and position control of quadrotor UAVs.

Model a vehicle, pick or write a controller, tune it, fly it in simulation, compare. The
names below are the public API; everything else is an implementation detail that may move.
Conventions (NED/FRD, rotor layout, units) are in :mod:`quadctl.core.conventions`; the
layout of the package in ``docs/architecture.md``.

Importing quadctl before JAX starts applies the fast XLA:CPU loop setting and one CPU host
device per core (:mod:`quadctl.runtime.xla_flags`; opt out with ``QUADCTL_FAST_CPU_LOOPS=0``).
The names are loaded on first use, so that ``import quadctl`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

from quadctl.runtime import xla_flags as _xla_flags

_xla_flags.apply_on_import()

__version__ = "0.1.0"

_API: dict[str, str] = {
    # simulation
    "simulate": "quadctl.sim.api",
    "simulate_batch": "quadctl.sim.api",
    "SimConfig": "quadctl.sim.config",
    "SimResult": "quadctl.sim.result",
    "build_scenario": "quadctl.sim.scenarios",
    "SCENARIOS": "quadctl.sim.scenarios",
    "ScenarioType": "quadctl.sim.scenarios",
    "register_scenario": "quadctl.sim.scenarios",
    "scenario_names": "quadctl.sim.scenarios",
    "enable_fast_cpu_loops": "quadctl.runtime.xla_flags",
    # controllers: the registry and the record
    "Controller": "quadctl.controllers",
    "TunableGain": "quadctl.controllers",
    "AxisPID": "quadctl.controllers",
    "get_controller": "quadctl.controllers",
    "register_controller": "quadctl.controllers",
    "controller_names": "quadctl.controllers",
    "load_gains": "quadctl.controllers.gains",
    "gains_to_dict": "quadctl.controllers.gains",
    "load_plugin": "quadctl.controllers.plugins",
    # vehicles and the plant
    "VehicleParams": "quadctl.vehicle",
    "load_vehicle": "quadctl.vehicle",
    "PlantState": "quadctl.dynamics.state",
    "hover_state": "quadctl.dynamics.state",
    # references
    "Hover": "quadctl.references",
    "Figure8": "quadctl.references",
    "Circle": "quadctl.references",
    "AttitudeStep": "quadctl.references",
    "AttitudeSine": "quadctl.references",
    # the signals the boxes exchange, conventions, helpers
    "Measurement": "quadctl.core.signals",
    "Reference": "quadctl.core.signals",
    "ControlOutput": "quadctl.core.signals",
    "Status": "quadctl.core.status",
    "QuadctlError": "quadctl.core.errors",
    "GRAVITY": "quadctl.core.conventions",
    "pytree_dataclass": "quadctl.core.pytree",
    "quat_wxyz_to_euler_zyx": "quadctl.core.lie",
    "euler_zyx_to_quat_wxyz": "quadctl.core.lie",
    "wrap_angle": "quadctl.core.lie",
    # linear analysis and tuning
    "analyze": "quadctl.tuning",
    "tune_loop": "quadctl.tuning",
    "tune_axis": "quadctl.tuning",
    "build_loop": "quadctl.tuning",
    # campaigns
    "load_campaign": "quadctl.campaigns",
    "run_campaign": "quadctl.campaigns",
    "build_report": "quadctl.campaigns",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:  # any public object
    """Load a public name from its module on first use (PEP 562)."""
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'quadctl' has no attribute '{name}'")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """List the public names (for tab completion)."""
    return sorted([*__all__, "__version__"])
