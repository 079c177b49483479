"""Reading user files and turning schema violations into one-line quadctl errors.

Every file quadctl reads (vehicle, gains, campaign, weights) goes through
:func:`read_toml`, and every parsed document is validated by a pydantic v2 model. A file
that cannot be read (missing, a folder, a FIFO, unreadable, a name too long, over
:data:`MAX_FILE_BYTES`, not UTF-8, not TOML) or that breaks its schema raises the error
type of its file kind with a message naming the file, the key and the rule, for example::

    vehicle.toml: key 'mass': Input should be less than or equal to 1000 (got 1e+160)

A UTF-8 byte-order mark is accepted. Values quoted in messages are cut to
:data:`QUOTE_LIMIT` characters, so a hostile 50 MB string gives a short line.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
from collections.abc import Collection
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError

from quadctl.core.errors import QuadctlError

MAX_FILE_BYTES = 1_000_000
"""Largest input file quadctl reads [bytes]."""
QUOTE_LIMIT = 60
"""Longest quoted value in an error message [characters]."""

SLUG_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._+-]{0,63}$"
"""A name that becomes a path component: starts with a letter or digit, then letters,
digits, ``. _ + -``, at most 64 characters (no ``/``, no NUL, never ``.`` or ``..``)."""

Slug = Annotated[str, StringConstraints(pattern=SLUG_PATTERN)]
"""A string that is safe as one path component (:data:`SLUG_PATTERN`)."""
ShortText = Annotated[str, StringConstraints(max_length=10_000)]
"""Free text (descriptions, notes)."""


def finite(lo: float | None = None, hi: float | None = None, *, gt: float | None = None) -> Any:
    """Return a strict finite float with bounds: ``lo <= x <= hi`` (or ``x > gt``)."""
    return Annotated[float, Field(ge=lo, le=hi, gt=gt, allow_inf_nan=False, strict=True)]


class FileModel(BaseModel):
    """Base of the file schemas: strict types, unknown keys refused, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters (with the full length said)."""
    text = repr(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def display_path(path: str | os.PathLike) -> str:
    """Return a path as a message shows it: at most :data:`QUOTE_LIMIT` characters, one line."""
    s = str(path).replace("\n", "\\n").replace("\x00", "\\0")
    return s if len(s) <= QUOTE_LIMIT else f"...{s[-QUOTE_LIMIT:]}"


def path_exists(path: str | os.PathLike) -> bool:
    """Whether anything is at ``path``: False only when nothing is there.

    Any other trouble (permissions, a name too long, a NUL byte) counts as "there", so that
    :func:`read_text` reports it with its own one-line message.
    """
    try:
        os.lstat(path)
    except FileNotFoundError:
        return False
    except (OSError, ValueError):
        return True
    return True


def read_user_bytes(
    path: str | os.PathLike,
    error: type[QuadctlError],
    what: str,
    limit: int = MAX_FILE_BYTES,
) -> tuple[bytes, str]:
    """Read a user file's bytes; returns ``(content, name for messages)``.

    ``limit`` is the largest size read [bytes] (default :data:`MAX_FILE_BYTES`); ``what``
    names the kind of file in messages (``"vehicle"``: "vehicle file x.toml not found").

    Raises
    ------
    error
        If the path holds a NUL byte, is too long, does not exist, is not a regular file,
        is larger than ``limit`` or cannot be read.
    """
    src = display_path(path)
    try:
        info = os.stat(path)
    except ValueError:
        raise error(f"{what} file {src}: the path contains a NUL byte") from None
    except FileNotFoundError:
        raise error(f"{what} file {src} not found") from None
    except OSError as exc:
        raise error(f"{what} file {src}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise error(f"{what} file {src}: is {kind}")
    if info.st_size > limit:
        raise error(f"{what} file {src}: {info.st_size} bytes, more than the {limit} allowed")
    try:
        data = Path(path).read_bytes()
        if len(data) > limit:  # it grew since the stat
            raise error(f"{what} file {src}: more than the {limit} bytes allowed")
    except OSError as exc:
        raise error(f"{what} file {src}: cannot read it ({exc.strerror or exc})") from None
    return data, src


def read_text(
    path: str | os.PathLike,
    error: type[QuadctlError],
    what: str,
    limit: int = MAX_FILE_BYTES,
) -> tuple[str, str]:
    """Read a user file as UTF-8 text; returns ``(text, name for messages)``.

    A byte-order mark is dropped. ``limit`` is the largest size read [bytes] (default
    :data:`MAX_FILE_BYTES`).

    Raises
    ------
    error
        If the path holds a NUL byte, is too long, does not exist, is not a regular file,
        is larger than ``limit``, cannot be read, or is not UTF-8.
    """
    data, src = read_user_bytes(path, error, what, limit)
    try:
        return data.decode("utf-8-sig"), src
    except UnicodeDecodeError as exc:
        raise error(
            f"{src}: not UTF-8 text (byte {exc.start} is {data[exc.start : exc.start + 1]!r})"
        ) from None


def read_package_text(package: str, *parts: str) -> str:
    """Read a file shipped inside quadctl (a preset, a catalogue) as UTF-8 text.

    The one reader of package data, beside :func:`read_text` for the user's files: the
    same decoding (UTF-8, a byte-order mark dropped). Shipped files are the package's own,
    so no size guard applies.
    """
    from importlib import resources

    return resources.files(package).joinpath(*parts).read_bytes().decode("utf-8-sig")


def parse_toml(text: str, src: str, error: type[QuadctlError]) -> dict[str, Any]:
    """Parse TOML text; a syntax error raises ``error`` naming ``src``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{src}: not valid TOML ({quote(str(exc), 120)[1:-1]})") from None
    except RecursionError:
        raise error(f"{src}: not valid TOML (nested too deeply)") from None


def read_toml(
    path: str | os.PathLike, error: type[QuadctlError], what: str
) -> tuple[dict[str, Any], str]:
    """:func:`read_text` then :func:`parse_toml`; returns ``(document, name for messages)``."""
    text, src = read_text(path, error, what)
    return parse_toml(text, src, error), src


def key_path(loc: tuple[Any, ...]) -> str:
    """Turn ``('controllers', 0, 'gains', 'a1')`` into ``controllers[0].gains.a1``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + display_path(part)
    return out or "(document)"


_RULES = {
    "extra_forbidden": "unknown key (not part of this file's schema)",
    "missing": "required key is missing",
    "string_pattern_mismatch": (
        "must be a safe name: a letter or digit, then letters, digits, '.', '_', '+', '-' "
        "(at most 64 characters; it becomes a file or folder name)"
    ),
}


def validation_error(
    exc: ValidationError, src: str, error: type[QuadctlError], hide: Collection[str] = ()
) -> QuadctlError:
    """Return the first violation of a pydantic ``ValidationError`` as one ``error`` line.

    ``hide`` are location parts left out of the key: the tags of a discriminated union,
    which pydantic puts in the location (``mass.uniform.low`` reads ``mass.low``).
    """
    errs = exc.errors(include_url=False)
    e = errs[0]
    loc = tuple(
        p
        for p in e["loc"]
        if not (isinstance(p, str) and (p.startswith(("function-", "tagged-union")) or p in hide))
    )
    # a union reports each branch; name the key, not the branch
    loc = tuple(
        p for p in loc if p not in ("float", "list[float]", "str", "int", "bool", "list[str]")
    )
    rule = _RULES.get(e["type"], e["msg"])
    if e["type"] == "value_error":
        rule = str(e.get("ctx", {}).get("error", e["msg"]))
    msg = f"{src}: key '{key_path(loc)}': {rule}"
    if (
        e["type"] not in ("missing",)
        and "input" in e
        and not isinstance(e["input"], (dict, BaseModel))
    ):
        msg += f" (got {quote(e['input'])})"
    if len(errs) > 1:
        msg += f" [and {len(errs) - 1} more problem{'s' if len(errs) > 2 else ''}]"
    return error(msg)


def validate(
    model: type[BaseModel],
    doc: Any,
    src: str,
    error: type[QuadctlError],
    hide: Collection[str] = (),
) -> Any:
    """Validate ``doc`` with ``model``; a violation raises ``error`` (:func:`validation_error`)."""
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        raise validation_error(exc, src, error, hide) from None
