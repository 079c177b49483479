"""XLA:CPU settings that make quadctl's simulation loop fast, applied when quadctl is imported.

By default XLA:CPU runs a while loop (``lax.scan``/``fori_loop``) whose state is larger
than a small byte threshold as one dispatched kernel per operation, so the closed loop is
dispatch-bound. Raising ``xla_cpu_small_while_loop_byte_threshold`` compiles the whole loop
into one function (the times per step with and without it: docs/benchmarks.md). The option
is read only when JAX starts its CPU backend, through the ``XLA_FLAGS`` environment variable.

``import quadctl`` therefore calls :func:`apply_on_import`: if JAX's backend has not
started yet it adds the option to ``XLA_FLAGS`` and asks for one CPU host device per core
(at most 8), over which :func:`quadctl.sim.api.simulate_batch` shards a batch. Opt out
with the environment variable ``QUADCTL_FAST_CPU_LOOPS=0`` (``XLA_FLAGS`` is then left
alone); ``QUADCTL_HOST_DEVICES=N`` sets the number of host devices (1: no extra devices).
If JAX had already started, quadctl warns once and changes nothing: import quadctl first
(or set ``XLA_FLAGS`` yourself, :data:`FAST_CPU_LOOPS`). GPUs are unaffected.
"""

from __future__ import annotations

import os
import sys
import warnings

FAST_CPU_LOOPS = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"
"""The XLA flag that compiles whole simulation loops into single CPU functions."""

OPT_OUT_ENV = "QUADCTL_FAST_CPU_LOOPS"
"""Set to ``0`` (or ``false``/``no``/``off``) to keep XLA_FLAGS as it is on import."""

HOST_DEVICES_ENV = "QUADCTL_HOST_DEVICES"
"""Number of CPU host devices asked for on import (default: the core count, at most 8)."""

_WARNED = False


def _backend_started() -> bool:
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(getattr(xla_bridge, "_backends", {}))
    except Exception:  # private API moved: assume the worst
        return True


def _flag_set(flags: str) -> bool:
    return (
        "xla_cpu_small_while_loop_byte_threshold" in flags or "xla_backend_extra_options" in flags
    )


def enable_fast_cpu_loops(host_devices: int | None = None) -> bool:
    """Add :data:`FAST_CPU_LOOPS` (and optionally a host device count) to ``XLA_FLAGS``.

    Parameters
    ----------
    host_devices
        If given (and > 1), also ``--xla_force_host_platform_device_count`` (several CPU
        devices, so that a sharded batch uses several cores).

    Returns
    -------
    bool
        True if the flags will take effect; False if JAX's backend had already started (the
        flags are then left alone) or the user's ``XLA_FLAGS`` already sets the options.
    """
    if _backend_started():
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    added = False
    if not _flag_set(flags):
        flags = f"{flags} {FAST_CPU_LOOPS}".strip()
        added = True
    if host_devices and host_devices > 1 and "xla_force_host_platform_device_count" not in flags:
        flags = f"{flags} --xla_force_host_platform_device_count={int(host_devices)}"
        added = True
    os.environ["XLA_FLAGS"] = flags
    return added


def default_host_devices() -> int:
    """Host devices asked for on import: ``$QUADCTL_HOST_DEVICES`` or the cores (at most 8)."""
    raw = os.environ.get(HOST_DEVICES_ENV, "").strip()
    if raw:
        try:
            return max(1, int(raw))
        except ValueError:
            warnings.warn(
                f"quadctl: ignoring {HOST_DEVICES_ENV}={raw!r} (not an integer)", stacklevel=3
            )
    return max(1, min(os.cpu_count() or 1, 8))


def apply_on_import() -> str:
    """Apply the fast XLA:CPU setting when quadctl is imported; warn once if too late.

    Returns
    -------
    str
        ``"applied"``, ``"opted-out"``, ``"already-set"`` (``XLA_FLAGS`` has it) or
        ``"too-late"`` (JAX's backend had started without it: a warning was issued).
    """
    global _WARNED
    if os.environ.get(OPT_OUT_ENV, "").strip().lower() in ("0", "false", "no", "off"):
        return "opted-out"
    if _flag_set(os.environ.get("XLA_FLAGS", "")):
        if not _backend_started():
            enable_fast_cpu_loops(default_host_devices())  # the device count, if missing
        return "already-set"
    if not _backend_started():
        enable_fast_cpu_loops(default_host_devices())
        return "applied"
    try:
        import jax

        on_cpu = jax.default_backend() == "cpu"
    except Exception:  # no usable backend: nothing to warn about
        on_cpu = False
    if on_cpu and not _WARNED:
        _WARNED = True
        warnings.warn(
            "quadctl: JAX started before quadctl was imported, so XLA:CPU runs simulation "
            "loops about 5x slower than it can. Fix: import quadctl before running any JAX "
            f"computation, or set XLA_FLAGS='{FAST_CPU_LOOPS}' before starting Python "
            f"(silence with {OPT_OUT_ENV}=0).",
            RuntimeWarning,
            stacklevel=3,
        )
    return "too-late"
