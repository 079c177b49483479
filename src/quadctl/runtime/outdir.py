"""The output folder a command writes into.

Checked before any work, written atomically with the user's umask, never left (every path stays
inside it), locked against a second writer.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quadctl.core.errors import QuadctlError
from quadctl.core.schema import display_path

LOCK_NAME = ".quadctl.lock"
"""Lock file of an output folder (held while a command writes into it)."""


class OutputError(QuadctlError):
    """The output folder cannot be used (a file, unwritable, locked, or a path leaving it)."""


def prepare_out_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Create (if needed) and check the output folder before any work.

    Raises
    ------
    OutputError
        If ``path`` holds a NUL byte, is an existing file, lies under a file, cannot be
        created or written (read-only, a name too long, no such parent that can be made).
    """
    shown = display_path(path)
    if "\x00" in str(path):
        raise OutputError(f"{option} {shown}: the path contains a NUL byte")
    p = Path(path)
    try:
        if p.exists() and not p.is_dir():
            raise OutputError(f"{option} {shown}: exists and is not a folder")
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=p, prefix=".quadctl-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        why = {
            errno.ENOTDIR: "a part of the path is a file, not a folder",
            errno.EEXIST: "exists and is not a folder",
            errno.ENAMETOOLONG: "a name in the path is too long",
        }.get(exc.errno, exc.strerror or str(exc))
        raise OutputError(f"{option} {shown}: cannot write there ({why})") from None
    return p


def inside(root: Path, *parts: str) -> Path:
    """``root / parts...``, refusing any result that is not strictly inside ``root``.

    Raises
    ------
    OutputError
        If the joined path resolves outside ``root`` (``..``, an absolute part, a link).
    """
    path = root.joinpath(*parts)
    base = root.resolve()
    resolved = path.resolve()
    if resolved == base or base not in resolved.parents:
        raise OutputError(
            f"path {display_path(path)} leaves the output folder {display_path(root)}"
        )
    return path


def current_umask() -> int:
    """Return the process's umask (read without changing it for longer than one call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: Path, writer: Any) -> None:
    """Write through a temporary file in the same folder, then rename (no torn files).

    The rename replaces whatever is at ``path``, a symbolic link included: a link planted
    there is never written through (its target is left as it was).

    The file gets the permissions an ordinary ``open()`` would give (0666 less the umask),
    not the 0600 of the temporary file.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` as UTF-8 to ``path`` through :func:`atomic_write`; returns ``path``."""
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    return path


def save_figure(fig: Any, path: Path, dpi: float) -> Path:
    """Render a matplotlib figure into ``path`` through :func:`atomic_write`; returns ``path``.

    The format is the file's suffix (``.png``, ``.pdf``, ``.svg``), the resolution ``dpi``
    [dots per inch]. A link planted at ``path`` is replaced, never written through.
    """
    fmt = path.suffix.lstrip(".").lower() or "png"
    atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi))
    return path


_HELD: dict[str, int] = {}


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the output folder's lock; a second writer gets a clear error at once.

    Re-entrant within one process (a command holds it around running and reporting, and
    each of them takes it too).

    Raises
    ------
    OutputError
        If another process holds the lock.
    """
    import fcntl

    key = str(Path(out).resolve())
    if _HELD.get(key):
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    lock = out / LOCK_NAME
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~current_umask())
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputError(
                f"another quadctl command is writing into {display_path(out)} (it holds "
                f"{LOCK_NAME}); "
                "wait for it to finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        _HELD[key] = 1
        try:
            yield
        finally:
            _HELD.pop(key, None)
    finally:
        os.close(fd)  # releases the lock
