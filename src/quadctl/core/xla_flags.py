"""XLA:CPU settings that make quadctl's simulation loop fast, applied by applications.

By default XLA:CPU runs a while loop (``lax.scan``/``fori_loop``) whose state is larger
than a small byte threshold as one dispatched kernel per operation, about 150 per step for
the closed loop, at 40-50 ns each: the loop is dispatch-bound (≈ 7 µs per 1 kHz step).
Raising ``xla_cpu_small_while_loop_byte_threshold`` compiles the whole loop into one
function (≈ 1 µs per step; measured in docs/benchmarks.md). The option is read only when
JAX starts its CPU backend, through the ``XLA_FLAGS`` environment variable, so a library
cannot switch it on by itself: the ``quadctl`` command does it at start-up, and Python users
call :func:`enable_fast_cpu_loops` before their first JAX computation (importing quadctl
changes nothing).
"""

from __future__ import annotations

import os
import sys

FAST_CPU_LOOPS = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"
"""The XLA flag that compiles whole simulation loops into single CPU functions."""


def _backend_started() -> bool:
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(getattr(xla_bridge, "_backends", {}))
    except Exception:  # private API moved: assume the worst
        return True


def enable_fast_cpu_loops(host_devices: int | None = None) -> bool:
    """Add :data:`FAST_CPU_LOOPS` (and optionally a host device count) to ``XLA_FLAGS``.

    Parameters
    ----------
    host_devices
        If given, also ``--xla_force_host_platform_device_count`` (several CPU devices, so
        that a sharded batch uses several cores).

    Returns
    -------
    bool
        True if the flags will take effect; False if JAX's backend had already started (the
        flags are then left alone) or the user's ``XLA_FLAGS`` already sets the option.
    """
    if _backend_started():
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    added = False
    if "xla_cpu_small_while_loop_byte_threshold" not in flags and "xla_backend_extra_options" not in flags:
        flags = f"{flags} {FAST_CPU_LOOPS}".strip()
        added = True
    if host_devices and "xla_force_host_platform_device_count" not in flags:
        flags = f"{flags} --xla_force_host_platform_device_count={int(host_devices)}"
        added = True
    os.environ["XLA_FLAGS"] = flags
    return added
