"""Euler-angle laws in closed loop through theta = 90 deg: status SINGULAR, finite logs."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from quadctl.core.status import Status
from quadctl.references import AttitudeStep
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig

jax.config.update("jax_enable_x64", True)

EULER_LAWS = ("integral-backstepping", "coupled-integral-backstepping", "pid")


@pytest.mark.parametrize("name", EULER_LAWS)
def test_pitch_set_point_beyond_90_deg_is_flagged(name):
    """A 120 deg pitch set-point drives theta through 90 deg.

    The run stops with SINGULAR (at |theta| > 89 deg, or theta_max = 85 deg for the coupled law),
    before 2 s, with every logged number finite and the attitude at the event still below 90 deg.
    """
    cfg = SimConfig(duration=2.0, attitude_only=True, log_dt=0.005)
    r = simulate(
        name,
        AttitudeStep(amplitude=np.array([0.0, np.radians(120.0), 0.0]), step_time=np.float64(0.1)),
        gains="thesis",
        config=cfg,
    )
    assert int(r.status) == Status.SINGULAR, r.status_name
    assert 0.1 < float(r.t_event) < 2.0
    for field in (
        "pos_E",
        "vel_E",
        "quat_wxyz",
        "omega_B",
        "euler",
        "wrench",
        "throttle",
        "euler_des",
    ):
        assert np.all(np.isfinite(getattr(r, field))), field
    assert np.abs(np.degrees(r.euler[:, 1])).max() <= 90.0


@pytest.mark.parametrize("name", EULER_LAWS)
@pytest.mark.parametrize("theta_deg", [89.5, 90.0])
def test_update_at_the_singularity_is_finite_with_finite_gradients(flyart, name, theta_deg):
    """At theta = 89.5 and exactly 90 deg each Euler law returns SINGULAR, a finite wrench.

    And jax.grad of the wrench w.r.t. the measured quaternion and rates is finite
    (the Euler extraction is never evaluated at the singular attitude).
    """
    import jax.numpy as jnp

    from quadctl.controllers import get_controller
    from quadctl.core.lie import euler_zyx_to_quat_wxyz
    from quadctl.core.signals import Measurement
    from quadctl.references import Hover

    ctrl = get_controller(name)
    g = ctrl.default_gains()
    quat = euler_zyx_to_quat_wxyz(jnp.array([0.3, np.radians(theta_deg), 0.1]))
    ref = Hover(pos_E=jnp.array([0.0, 0.0, -2.0])).at(0.0)

    def out(q, w):
        meas = Measurement(pos_E=jnp.zeros(3), vel_E=jnp.zeros(3), quat_wxyz=q, omega_B=w)
        return ctrl.update(
            0.0, meas, ref, ctrl.init(g, flyart), g, flyart, dt=1e-3, attitude_only=False
        )

    w = jnp.array([0.2, 0.1, -0.3])
    o = out(quat, w)
    assert int(o.status) == Status.SINGULAR
    assert np.all(np.isfinite(o.wrench))
    grads = jax.grad(lambda q, w: jnp.sum(out(q, w).wrench), argnums=(0, 1))(quat, w)
    assert all(np.all(np.isfinite(x)) for x in grads)
