"""Which gains may be zero is a property of each gain field, read by both gain checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pydantic
import pytest

from quadctl.controllers.gains import (
    MAY_BE_ZERO,
    GainsError,
    GeometricPIDGains,
    IntegralBacksteppingGains,
    PIDGains,
    gains_schema,
    validate_gains,
)

ZERO_OK = {
    IntegralBacksteppingGains: {"lam_x", "lam_y", "lam_z", "xi_max", "xi_pos_max"},
    PIDGains: {"ki_phi", "ki_theta", "ki_psi", "ki_x", "ki_y", "ki_z", "xi_max", "xi_pos_max"},
    GeometricPIDGains: {
        "thrust_mode",
        "attitude_error",
        "feedforward",
        "damping_compensation",
        "ki_x",
        "ki_y",
        "ki_z",
        "ki_R",
        "ei_max",
        "eI_max",
    },
}
"""The integral actions, the switches (0 = off) and the integrator caps (0 = none, the
limit derived from the authority alone), as the docstrings of the gain sets say."""


@pytest.mark.parametrize("gains_type", list(ZERO_OK))
def test_the_numpy_and_the_schema_check_agree_on_every_field(gains_type):
    fields = dataclasses.fields(gains_type)
    assert {f.name for f in fields if f.metadata.get(MAY_BE_ZERO)} == ZERO_OK[gains_type]
    schema = gains_schema(gains_type)
    for f in fields:
        zeroed = dataclasses.replace(gains_type(), **{f.name: np.float64(0.0)})
        if f.name in ZERO_OK[gains_type]:
            validate_gains(zeroed, "test")
            schema.model_validate({f.name: 0.0})
        else:
            with pytest.raises(GainsError, match=f"gain '{f.name}' must be positive, got 0.0"):
                validate_gains(zeroed, "test")
            with pytest.raises(pydantic.ValidationError):
                schema.model_validate({f.name: 0.0})
