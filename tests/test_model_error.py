"""A model error: the plant flies one vehicle, the controller knows another."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadctl.campaigns.montecarlo import _flight_inputs
from quadctl.campaigns.spec import campaign_from_dict
from quadctl.controllers.gain_presets import resolve_gains_path
from quadctl.controllers.gains import load_gains
from quadctl.core.conventions import GRAVITY
from quadctl.references.trajectories import Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.sim.perturbation import Perturbation
from quadctl.vehicle import load_vehicle


@pytest.mark.slow
def test_unknown_mass_holds_the_hover_low_by_the_weight_gap():
    """Geometric law, no integral action, flying a vehicle 20 % heavier than it knows.

    At rest the desired force (3.73) is ``A_z = -k_z e_z - m_model g`` and the thrust
    ``||A||`` carries the true weight ``m g``, so the vehicle settles ``e_z = (m - m_model)
    g / k_z`` below the reference (NED: positive). Checked to 1 % after 12 s (the z loop's
    poles: ``k_z``, ``k_vz`` of geometric-tuned on 1.2 m, damping 0.7, settled well before).
    With the model equal to the flown vehicle the offset is zero (to 1e-6 m), and
    ``Perturbation(model=vehicle)`` flies the nominal loop bit for bit.
    """
    nominal = load_vehicle("flyart")
    heavy = dataclasses.replace(nominal, mass=1.2 * nominal.mass)
    gains = load_gains("geometric", resolve_gains_path("geometric-tuned"))
    cfg = SimConfig(duration=12.0, log_dt=0.05)
    ref = Hover()
    knows, unknown, same = (
        simulate("geometric", ref, vehicle=heavy, gains=gains, config=cfg, perturbation=p)
        for p in (None, Perturbation(model=nominal), Perturbation(model=heavy))
    )
    assert knows.status_name == unknown.status_name == "ok"
    np.testing.assert_array_equal(same.pos_E, knows.pos_E)
    expected = (heavy.mass - nominal.mass) * GRAVITY / float(gains.kz)
    offset = unknown.pos_E[-1, 2] - ref.at(12.0).pos_E[2]
    assert abs(offset - expected) <= 0.01 * expected, (offset, expected)
    assert abs(knows.pos_E[-1, 2] - ref.at(12.0).pos_E[2]) <= 1e-6


def test_monte_carlo_draws_fly_under_the_nominal_model():
    """A spec that draws the mass hands the controller the nominal vehicle, not the draw."""
    spec = campaign_from_dict(
        {
            "name": "m",
            "scenarios": [{"scenario": "hover", "duration_s": 1.0}],
            "montecarlo": {
                "flights": 2,
                "uncertainty": {
                    "mass": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True}
                },
            },
            "controllers": [{"name": "geometric"}],
        },
        "m",
    )
    vehicle, pert, values, _ = _flight_inputs(spec, 0)
    nominal = load_vehicle("flyart")
    assert pert.model is not None and float(pert.model.mass) == float(nominal.mass)
    assert float(vehicle.mass) != float(nominal.mass)
    mc = spec.montecarlo
    delay_only = dataclasses.replace(
        spec,
        montecarlo=dataclasses.replace(
            mc, uncertainty={k: v for k, v in mc.uncertainty.items() if k != "mass"}
        ),
    )
    assert _flight_inputs(delay_only, 0)[1].model is None
