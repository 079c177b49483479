"""JAX's persistent compilation cache, used by the API and the CLI alike.

The first call of a compiled rollout in a process costs seconds of XLA compilation; with
the cache on disk, a later process with the same controller, config and shapes loads the
executable instead (docs/benchmarks.md). The folder is ``$QUADCTL_CACHE_DIR`` if set,
else ``~/.cache/quadctl/jax``. Opt out with ``QUADCTL_CACHE_DIR=off`` (or ``0``/``none``);
a cache folder the user configured in JAX already (``jax_compilation_cache_dir``) is kept.
Every compilation is kept, however short. The exported rollouts
(:mod:`quadctl.runtime.export_cache`) live in ``export/`` of the same folder.
"""

from __future__ import annotations

import os

CACHE_ENV = "QUADCTL_CACHE_DIR"
"""Cache folder, or ``off`` to disable the cache."""

_state: dict[str, str | None] = {}


def cache_dir() -> str | None:
    """Return the folder quadctl would use, or None when the user opted out."""
    raw = os.environ.get(CACHE_ENV)
    if raw is not None and raw.strip().lower() in ("", "0", "off", "none", "false", "no"):
        return None
    return raw or os.path.join(os.path.expanduser("~"), ".cache", "quadctl", "jax")


def enable_compilation_cache() -> str | None:
    """Switch the persistent cache on once per process (idempotent).

    Returns
    -------
    str or None
        The cache folder in use, or None (opted out, or the folder cannot be created: the
        reason is kept in :func:`cache_problem`).
    """
    if "dir" in _state:
        return _state["dir"]
    import jax

    existing = jax.config.jax_compilation_cache_dir
    if existing:  # the user (or a test suite) chose a folder: keep it
        _state["dir"] = str(existing)
        return _state["dir"]
    path = cache_dir()
    if path is None:
        _state["dir"] = None
        return None
    try:
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        # every compilation is kept, also the small ones (a flying start, a short rollout):
        # loading one costs milliseconds, compiling it again tens to hundreds
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    except OSError as exc:  # read-only home etc.: run uncached
        _state["problem"] = str(exc)
        path = None
    _state["dir"] = path
    return path


def cache_problem() -> str | None:
    """Why the cache could not be enabled (None if it was, or was not asked for)."""
    return _state.get("problem")
