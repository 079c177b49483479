"""Test configuration: float64 and strict promotion as in the library, persistent JAX cache."""

from __future__ import annotations

import os
from pathlib import Path

from quadctl.runtime.xla_flags import enable_fast_cpu_loops

enable_fast_cpu_loops(host_devices=2)  # as the CLI does (2 cores); must precede JAX's backend start

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
_CACHE = Path(
    os.environ.get("QUADCTL_TEST_JAX_CACHE", Path(__file__).resolve().parent.parent / ".jax_cache")
)
_CACHE.mkdir(parents=True, exist_ok=True)
os.environ.setdefault("QUADCTL_CACHE_DIR", str(_CACHE))  # exported rollouts beside it (export/)
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


@pytest.fixture(scope="session")
def flyart():
    """Return the default vehicle preset."""
    from quadctl.vehicle import load_vehicle

    return load_vehicle("flyart")


@pytest.fixture(scope="session")
def moving_reference():
    """Return t -> a reference sample with acceleration (sin t, cos 2t, 0.3 sin t) m/s^2.

    Its jerk and snap are the exact derivatives, its yaw 0.4 t + 0.1 t^2 rad (NED, at the
    origin): the feed-forward tests differentiate the set-points along it.
    """
    import dataclasses

    import jax.numpy as jnp

    from quadctl.references import Hover

    hover = Hover(pos_E=jnp.zeros(3)).at(0.0)

    def at(t):
        return dataclasses.replace(
            hover,
            acc_E=jnp.array([jnp.sin(t), jnp.cos(2 * t), 0.3 * jnp.sin(t)]),
            jerk_E=jnp.array([jnp.cos(t), -2 * jnp.sin(2 * t), 0.3 * jnp.cos(t)]),
            snap_E=jnp.array([-jnp.sin(t), -4 * jnp.cos(2 * t), -0.3 * jnp.sin(t)]),
            yaw=jnp.asarray(0.4 * t + 0.1 * t**2),
            yaw_rate=jnp.asarray(0.4 + 0.2 * t),
            yaw_acc=jnp.asarray(0.2),
        )

    return at
