"""Controllers: registry, presets, hover trim, jit/vmap agreement, the custom-controller example."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers import CONTROLLERS, get_controller, shipped_controller_names
from quadctl.controllers.gains import validate_gains
from quadctl.core.lie import euler_zyx_to_quat_wxyz
from quadctl.core.signals import Measurement
from quadctl.core.status import Status
from quadctl.references import Hover

jax.config.update("jax_enable_x64", True)

NAMES = tuple(shipped_controller_names())
"""Every law quadctl ships (the registry's own list, plugins excluded)."""


def test_registry_names_and_presets():
    """Every thesis controller and the PID are registered, with a validated preset.

    The preset's source is recorded in its record.
    """
    get_controller("backstepping")  # fills the registry
    assert set(NAMES) <= set(CONTROLLERS)
    for name in NAMES:
        c = get_controller(name)
        assert c.name == name and c.gains_source and isinstance(c.default_gains(), c.gains_type)
        validate_gains(c.default_gains(), name)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("attitude_only", [False, True])
def test_hover_is_trimmed(flyart, name, attitude_only):
    """Level, at rest, on the hover reference.

    Wrench (m g, 0, 0, 0), status OK, integrators unchanged. Exact up to rounding: atol 1e-12 N, N
    m.
    """
    c = get_controller(name)
    g = c.default_gains()
    pos = jnp.array([0.5, -0.3, -2.0])
    meas = Measurement(
        pos_E=pos,
        vel_E=jnp.zeros(3),
        quat_wxyz=euler_zyx_to_quat_wxyz(jnp.array([0.0, 0.0, 0.4])),
        omega_B=jnp.zeros(3),
    )
    s0 = c.init(g, flyart)
    out = c.update(
        0.0,
        meas,
        Hover(pos_E=pos, yaw=0.4).at(0.0),
        s0,
        g,
        flyart,
        dt=1e-3,
        attitude_only=attitude_only,
    )
    assert int(out.status) == Status.OK
    np.testing.assert_allclose(out.wrench, [float(flyart.weight), 0, 0, 0], atol=1e-12)
    for a, b in zip(jax.tree_util.tree_leaves(out.state), jax.tree_util.tree_leaves(s0)):
        np.testing.assert_allclose(a, b, atol=1e-15)


@pytest.mark.parametrize("name", NAMES)
def test_jit_and_vmap_agree_with_eager(flyart, name):
    """At a random tilted, moving state.

    Jit equals eager, and vmap over a batch of three gain sets (preset scaled by 0.5, 1, 2) equals a
    loop. atol 1e-12 (x64).
    """
    c = get_controller(name)
    g = c.default_gains()
    rng = np.random.default_rng(1)
    meas = Measurement(
        pos_E=jnp.asarray(rng.normal(size=3)) + jnp.array([0.0, 0.0, -3.0]),
        vel_E=jnp.asarray(rng.normal(size=3)),
        quat_wxyz=euler_zyx_to_quat_wxyz(jnp.asarray(rng.uniform(-0.5, 0.5, 3))),
        omega_B=jnp.asarray(rng.normal(size=3)),
    )
    ref = Hover(pos_E=jnp.array([0.0, 0.0, -2.0]), yaw=0.2).at(0.0)
    s0 = c.init(g, flyart)

    def wrench(gains):
        return c.update(0.0, meas, ref, s0, gains, flyart, dt=1e-3, attitude_only=False).wrench

    eager = wrench(g)
    np.testing.assert_allclose(jax.jit(wrench)(g), eager, atol=1e-12)
    scaled = [
        jax.tree_util.tree_map(lambda x, k=k: np.float64(x * k) if k != 1 else x, g)
        for k in (0.5, 1.0, 2.0)
    ]
    # keep option flags (thrust_mode, attitude_error) and limits out of the scaling
    fixed = {
        "thrust_mode",
        "attitude_error",
        "theta_max",
        "tilt_max",
        "xi_max",
        "xi_pos_max",
        "psi_max",
    }
    scaled = [
        type(g)(
            **{f: (getattr(g, f) if f in fixed else getattr(s, f)) for f in g.__dataclass_fields__}
        )
        for s in scaled
    ]
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack([jnp.asarray(x) for x in a]), *scaled)
    np.testing.assert_allclose(
        jax.vmap(wrench)(batch), np.stack([wrench(s) for s in scaled]), atol=1e-12
    )


def test_custom_controller_example_runs():
    """examples/custom_controller.py.

    Main() registers 'my-pd' and flies it to hover (status ok, final position error below 5 cm after
    8 s).
    """
    path = Path(__file__).resolve().parent.parent / "examples" / "custom_controller.py"
    spec = importlib.util.spec_from_file_location("custom_controller_example", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses resolve annotations through sys.modules
    spec.loader.exec_module(mod)
    summary = mod.main()
    assert summary["status"] == "ok"
    assert summary["final_position_error_m"] < 0.05
    assert get_controller("my-pd") is mod.MY_PD
