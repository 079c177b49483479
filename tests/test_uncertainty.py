"""Parameter draws: distributions, reproducibility, application to the vehicle."""

from __future__ import annotations

import numpy as np
import pytest

from quadctl.sim.uncertainty import UncertaintyError, apply_to_vehicle, distribution_from_dict, draw


def _spec():
    return {
        "mass": distribution_from_dict(
            "mass", {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True}
        ),
        "inertia": distribution_from_dict(
            "inertia", {"dist": "normal", "mean": 0.0, "std": 0.05, "relative": True}
        ),
        "sensor_delay": distribution_from_dict(
            "sensor_delay",
            {"dist": "truncnormal", "mean": 0.01, "std": 0.01, "low": 0.005, "high": 0.02},
        ),
    }


def test_draws_are_reproducible_one_by_one(flyart):
    spec = _spec()
    a = [draw(spec, flyart, seed=11, index=i).values for i in range(5)]
    assert draw(spec, flyart, seed=11, index=3).values == a[3]  # alone, without the others
    assert a[0] != a[1] and draw(spec, flyart, seed=12, index=0).values != a[0]


def test_distributions_have_their_moments_and_support(flyart):
    spec = _spec()
    d = [draw(spec, flyart, seed=1, index=i) for i in range(4000)]
    m = np.array([x.factors["mass"] for x in d])
    j = np.array([x.factors["inertia"] for x in d])
    tau = np.array([x.values["sensor_delay"] for x in d])
    # uniform on [-0.2, 0.2]: mean 0, std 0.4/sqrt(12); 4000 samples: 5-sigma bounds
    assert m.min() >= -0.2 and m.max() <= 0.2
    assert abs(m.mean()) < 5 * 0.1155 / np.sqrt(4000)
    assert abs(m.std() - 0.4 / np.sqrt(12)) < 0.006
    assert abs(j.std() - 0.05) < 0.003 and abs(j.mean()) < 0.004
    assert tau.min() >= 0.005 and tau.max() <= 0.02
    from scipy import stats

    exact = stats.truncnorm.mean(-0.5, 1.0, loc=0.01, scale=0.01)
    assert abs(tau.mean() - exact) < 5 * tau.std() / np.sqrt(4000)


def test_apply_scales_all_elements(flyart):
    spec = _spec()
    d = draw(spec, flyart, seed=2, index=0)
    v = apply_to_vehicle(flyart, d, spec)
    np.testing.assert_allclose(v.inertia / flyart.inertia, 1.0 + d.factors["inertia"], rtol=1e-14)
    np.testing.assert_allclose(v.mass, flyart.mass * (1.0 + d.factors["mass"]), rtol=1e-14)


@pytest.mark.parametrize(
    "name, d, match",
    [
        ("mass_x", {"dist": "uniform", "low": 0, "high": 1}, "cannot draw"),
        ("mass", {"dist": "beta"}, "dist"),
        ("mass", {"dist": "uniform", "low": 1, "high": 0}, "below"),
        ("mass", {"dist": "normal", "mean": 1, "std": float("nan")}, "finite"),
        ("mass", {"dist": "uniform", "low": -2, "high": 0, "relative": True}, "-1"),
    ],
)
def test_bad_distributions(name, d, match):
    with pytest.raises(UncertaintyError, match=match):
        distribution_from_dict(name, d)


@pytest.mark.parametrize(
    "table, match",
    [
        (  # a key the kind does not take (a uniform has no mean)
            {"mass": {"dist": "uniform", "low": 0, "high": 1, "mean": 3}},
            r"spec: key 'mass\.mean': unknown key",
        ),
        ({"mass": {"dist": "normal", "mean": 0}}, r"spec: key 'mass\.std': required key"),
        ({"mass": {"dist": "uniform", "low": 0, "high": True}}, r"key 'mass\.high'"),
        ({"inertia": {"dist": "normal", "mean": 0, "std": 0.2, "relative": True}}, "-100 %"),
        ({"K_T": 0.5}, r"key 'K_T': Input should be a valid dictionary"),
        ({"mass_x": {}}, r"spec: cannot draw 'mass_x'"),
    ],
)
def test_uncertainty_tables_go_through_the_schema(table, match):
    from quadctl.sim.uncertainty import uncertainty_from_dict

    with pytest.raises(UncertaintyError, match=match):
        uncertainty_from_dict(table, "spec")


def test_uncertainty_table_gives_the_distributions():
    from quadctl.sim.uncertainty import Distribution, uncertainty_from_dict

    got = uncertainty_from_dict(
        {
            "mass": {"dist": "uniform", "low": -0.2, "high": 0.2, "relative": True},
            "sensor_delay": {
                "dist": "truncnormal",
                "mean": 0.01,
                "std": 0.005,
                "low": 0.0,
                "high": 0.03,
            },
        }
    )
    assert got == {
        "mass": Distribution("uniform", low=-0.2, high=0.2, relative=True),
        "sensor_delay": Distribution("truncnormal", low=0.0, high=0.03, mean=0.01, std=0.005),
    }
