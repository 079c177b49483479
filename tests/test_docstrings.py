"""numpydoc docstrings on the public API (``quadctl.__all__``), checked as python-control does.

Every public function and class, and every public method and property of a public class,
has a docstring with a one-line summary; a function or method documents each of its
parameters under ``Parameters`` and no parameter it does not take. Dataclasses document
their fields as attribute docstrings instead (not checked here).
"""

from __future__ import annotations

import inspect

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")

import quadctl  # noqa: E402

CHECKED = {
    "GL08": "no docstring",
    "SS01": "no summary",
    "SS03": "summary does not end with a period",
    "SS05": "summary starts with a third-person verb",
    "PR02": "documents a parameter the signature lacks",
    "PR07": "a parameter has no description",
    "PR10": "a parameter's colon has no space before it",
}
FUNCTIONS_ONLY = {"PR01": "a parameter is not documented"}

EXEMPT = {
    ("simulate_batch", "PR01"): "documents its parameters by reference to simulate()",
}


def _public() -> list[tuple[str, str, bool]]:
    """(name, import path, takes parameters) of each public function, class, method, property."""
    out = []
    for name in quadctl.__all__:
        obj = getattr(quadctl, name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        path = f"{obj.__module__}.{obj.__qualname__}"
        out.append((name, path, inspect.isfunction(obj)))
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, (staticmethod, classmethod)):
                    member = member.__func__
                if inspect.isfunction(member) or isinstance(member, property):
                    out.append((f"{name}.{attr}", f"{path}.{attr}", inspect.isfunction(member)))
    return out


@pytest.mark.parametrize(("name", "path", "function"), _public(), ids=[n for n, _, _ in _public()])
def test_public_docstring(name: str, path: str, function: bool) -> None:
    result = numpydoc_validate.validate(path)
    wanted = dict(CHECKED)
    if function:
        wanted |= FUNCTIONS_ONLY
    bad = [
        f"{code} ({wanted[code]}): {msg}"
        for code, msg in result["errors"]
        if code in wanted and (name, code) not in EXEMPT
    ]
    assert not bad, f"quadctl.{name}: " + "; ".join(bad)


def test_public_names_resolve() -> None:
    """Every name of the public API is importable (the lazy table has no stale entry)."""
    for name in quadctl.__all__:
        assert getattr(quadctl, name) is not None, name
    with pytest.raises(AttributeError):
        quadctl.no_such_name
