"""Exported rollouts on disk: a fresh process with a filled cache runs them without tracing.

The persistent compilation cache (:mod:`quadctl.runtime.compilation_cache`) saves the XLA
compilation, but every new process still traces and lowers the rollout (about half a second
for the geometric law). :class:`ExportedFunction` therefore serialises the traced function
(``jax.export``, StableHLO) to ``export/`` in the cache folder and, in a later process, calls the
deserialised module instead (its compilation then comes from the persistent cache).

An entry is keyed by everything that shapes the traced program: the source of the quadctl
package (every ``.py`` and ``.toml`` file under it), the versions of JAX and jaxlib, the
backend and its devices, the caller's static key (controller, ``SimConfig``, layout) and the
call's signature (pytree structure with its static data, shapes, dtypes, shardings). The
file holds that key in full and a checksum of the module, so a stale, foreign or corrupt
entry is a miss (the function is traced again and the entry rewritten), never a wrong
result. Only calls whose code quadctl's source covers are exported: the caller says whether
its function is (a shipped controller), and every node type in the arguments must be
quadctl's or a builtin container; anything else (a user's controller or reference class)
is traced as usual. Opt out with ``QUADCTL_CACHE_DIR=off`` (no persistent cache at all) or
``QUADCTL_EXPORT=0`` (the compilation cache alone).
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

EXPORT_ENV = "QUADCTL_EXPORT"
"""Set to ``0`` (or ``off``/``no``/``false``) to trace every process (no exported entries)."""

_MAGIC = b"quadctl-export-1\n"
_MAX_ENTRIES = 64
_source: list[str] = []


def export_dir() -> str | None:
    """Return the folder of exported entries, or None when switched off."""
    from quadctl.runtime.compilation_cache import cache_dir

    if os.environ.get(EXPORT_ENV, "").strip().lower() in ("0", "off", "no", "false"):
        return None
    base = cache_dir()
    return None if base is None else os.path.join(base, "export")


def source_hash() -> str:
    """Return the SHA-256 of quadctl's source (``.py``, ``.toml`` under the package), once."""
    if not _source:
        root = Path(__file__).resolve().parent.parent
        h = hashlib.sha256()
        for p in sorted(root.rglob("*")):
            if p.suffix in (".py", ".toml") and p.is_file():
                h.update(str(p.relative_to(root)).encode())
                h.update(p.read_bytes())
        _source.append(h.hexdigest())
    return _source[0]


def _covered(treedef: Any) -> bool:
    """Tell whether every pytree node type of ``treedef`` is quadctl's or a builtin container."""
    stack = [treedef]
    while stack:
        node = stack.pop()
        data = node.node_data()
        if data is not None:
            mod = getattr(data[0], "__module__", "") or ""
            if not (mod == "builtins" or mod.startswith("quadctl.")):
                return False
        stack.extend(node.children())
    return True


def _leaf_signature(leaf: Any) -> str:
    """Shape, dtype (weak or not) and, over several devices, the sharding of one argument."""
    dtype = getattr(leaf, "dtype", None) or np.result_type(leaf)
    weak = "~" if getattr(leaf, "weak_type", False) else ""
    sharding = getattr(leaf, "sharding", None)
    where = "" if sharding is None or len(sharding.device_set) < 2 else f"@{sharding}"
    return f"{np.shape(leaf)}:{dtype}{weak}{where}"


def _fast_signature(leaf: Any) -> Any:
    """Return a hashable signature of one argument, cheap for the usual NumPy array."""
    if type(leaf) is np.ndarray:
        return leaf.shape, leaf.dtype
    return _leaf_signature(leaf)


def _groups(leaves: list[Any]) -> list[np.dtype] | None:
    """Return the dtypes the host arguments are packed by (one array each), or None.

    Packing (one transfer per dtype instead of one per leaf) only when every argument is a
    NumPy array; arrays already on a device are passed as they are.
    """
    if not all(type(a) is np.ndarray for a in leaves):
        return None
    return sorted({a.dtype for a in leaves}, key=str)


class ExportedFunction:
    """A function over pytree arguments, returning a tuple of arrays, exported per signature.

    When every argument is a NumPy array, the arguments travel packed: one flat array per
    dtype, split back inside the compiled function (one host-to-device copy per dtype
    instead of one per leaf; the values are the same).

    Parameters
    ----------
    fn
        The pure function (not jitted); it must return a flat tuple of arrays.
    key
        Text naming everything static about ``fn`` (controller, config, layout); it is part
        of every entry's key.
    exportable
        False when ``fn``'s code is not covered by quadctl's source (a user's controller):
        then it is only jitted, never exported.
    """

    def __init__(self, fn: Callable[..., tuple[Any, ...]], key: str, exportable: bool) -> None:
        self.fn = fn
        self.key = key
        self.exportable = exportable
        self._calls: dict[Any, tuple[Callable[..., Any], Any]] = {}
        self.last = ""
        """How the last call got its function: "memory", "disk", "exported" or "traced"."""

    def _entry_key(self, treedef: Any, leaves: list[Any], groups: Any) -> str:
        import jax
        import jaxlib

        devices = jax.local_devices()
        packed = "packed " + ",".join(map(str, groups)) if groups is not None else "unpacked"
        return "\n".join(
            [
                f"quadctl source {source_hash()}",
                f"jax {jax.__version__} jaxlib {jaxlib.__version__} python {sys.version_info[:2]}",
                f"backend {jax.default_backend()} {len(devices)} x {devices[0].device_kind}",
                f"function {self.key}",
                f"arguments {treedef} {packed}",
                "leaves " + " ".join(_leaf_signature(a) for a in leaves),
            ]
        )

    def lookup(self, *args: Any) -> tuple[Callable[..., Any] | None, list[Any], Any]:
        """Return ``(callable or None, its arguments, memory key)`` for these arguments.

        The callable needs no tracing: from this process's memory or from a valid entry on
        disk (``self.last`` says which); called on the returned arguments it returns what
        ``fn`` returns. None when the function must be traced first (:meth:`__call__`).
        """
        import jax

        leaves, treedef = jax.tree_util.tree_flatten(args)
        mem = (treedef, tuple(map(_fast_signature, leaves)))
        hit = self._calls.get(mem)
        if hit is not None:
            self.last = "memory"
            return hit[0], _pack(leaves, hit[1]), mem
        from quadctl.runtime.compilation_cache import enable_compilation_cache

        enable_compilation_cache()  # before the first compilation (or cache load)
        groups = _groups(leaves)
        call = None
        if self.exportable and export_dir() and _covered(treedef):
            call = _load(self._entry_key(treedef, leaves, groups))
            if call is not None:
                self._remember(mem, call, groups)
                self.last = "disk"
        return call, _pack(leaves, groups) if call is not None else leaves, mem

    def __call__(self, *args: Any) -> tuple[Any, ...]:
        """Run ``fn`` on ``args`` (pytrees of arrays), exported when possible."""
        call, leaves, mem = self.lookup(*args)
        if call is None:
            groups = _groups(leaves)
            call = self._build(mem[0], leaves, groups)
            self._remember(mem, call, groups)
            leaves = _pack(leaves, groups)
        return call(*leaves)

    def _remember(self, mem: Any, call: Callable[..., Any], groups: Any) -> None:
        if len(self._calls) >= _MAX_ENTRIES:
            self._calls.clear()
        self._calls[mem] = (call, groups)

    def _build(self, treedef: Any, leaves: list[Any], groups: Any) -> Callable[..., Any]:
        import jax

        shapes = [np.shape(a) for a in leaves]
        dtypes = [getattr(a, "dtype", None) for a in leaves]

        def flat(*xs: Any) -> tuple[Any, ...]:
            if groups is not None:  # split the packed arrays back into the leaves
                offsets = dict.fromkeys(groups, 0)
                parts = []
                for shape, dtype in zip(shapes, dtypes):
                    i, size = offsets[dtype], math.prod(shape)
                    parts.append(xs[groups.index(dtype)][i : i + size].reshape(shape))
                    offsets[dtype] = i + size
                xs = tuple(parts)
            return tuple(self.fn(*jax.tree_util.tree_unflatten(treedef, xs)))

        packed = _pack(leaves, groups)
        shardings = [getattr(a, "sharding", None) for a in packed]
        if any(s is not None and len(s.device_set) > 1 for s in shardings):
            jitted = jax.jit(flat, in_shardings=tuple(shardings))
        else:
            jitted = jax.jit(flat)
        folder = export_dir()
        if not (self.exportable and folder and _covered(treedef)):
            self.last = "traced"
            return jitted
        try:
            exported = jax.export.export(jitted)(*packed)
            payload = bytes(exported.serialize())
        except Exception:  # what jax.export cannot serialise is traced per process
            self.last = "traced"
            return jitted
        _store(folder, self._entry_key(treedef, leaves, groups), payload)
        self.last = "exported"
        return jax.jit(exported.call)  # the module a later process loads: the same compilation


def _pack(leaves: list[Any], groups: list[np.dtype] | None) -> list[Any]:
    """Return the leaves as one flat array per dtype of ``groups`` (in order), or as they are."""
    if groups is None:
        return leaves
    if len(groups) == 1:
        return [np.concatenate([a.ravel() for a in leaves])]
    return [np.concatenate([a.ravel() for a in leaves if a.dtype == g]) for g in groups]


def _path(folder: str, text: str) -> Path:
    return Path(folder) / f"{hashlib.sha256(text.encode()).hexdigest()}.bin"


def _store(folder: str, text: str, payload: bytes) -> None:
    """Write an entry atomically (key text, checksum, module); failures only cost a retrace."""
    body = text.encode()
    head = _MAGIC + len(body).to_bytes(8, "little") + body
    check = hashlib.sha256(payload).digest()
    tmp = None
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(head + check + payload)
        os.replace(tmp, _path(folder, text))
    except OSError:  # a read-only or full cache folder: the run goes on, the next one retraces
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _load(text: str) -> Callable[..., Any] | None:
    """Return the deserialised function of the entry for ``text``, or None (miss)."""
    import jax

    folder = export_dir()
    if folder is None:
        return None
    path = _path(folder, text)
    try:
        data = path.read_bytes()
    except OSError:
        return None
    body = text.encode()
    head = _MAGIC + len(body).to_bytes(8, "little") + body
    check, payload = data[len(head) : len(head) + 32], data[len(head) + 32 :]
    if not data.startswith(head) or hashlib.sha256(payload).digest() != check:
        return None  # another key under the same name, or a damaged file: trace again
    try:
        exported = jax.export.deserialize(bytearray(payload))
    except Exception:  # unreadable entry: trace again
        return None
    return jax.jit(exported.call)
