"""The package's layout and layering: the root shows the loop, imports only point downwards.

The layers, bottom first (docs/architecture.md says the same in prose):

====  =================================  ==============================================
 0    ``core``                           conventions, errors, signals, status, pytrees, Lie
 0.5  ``runtime``                        XLA flags, compilation/export caches, output folder
 1    ``vehicle``, ``flightlogs``        vehicle parameters and presets; real flight
                                         logs read into typed records (siblings)
 2    ``actuators``                      motors and the mixer
 3    ``dynamics``                       rigid-body plant and its state
 4    ``sensors``, ``references``,       the boxes the loop wires together; siblings, so
      ``controllers``                    none of them imports another
 5    ``sim``                            the closed loop, scenarios, metrics, plots
 6    ``tuning``, ``sysid``              linear analysis and H-infinity tuning; replay
                                         and identification on real flights (siblings)
 7    ``campaigns``                      comparisons, tables, figures, the report
 8    ``cli``                            the ``quadctl`` command
 9    ``quadctl/__init__.py``            the curated public API
====  =================================  ==============================================

A module may import its own package and any package of a lower layer; nothing else. The
test reads every ``import`` statement (also those inside functions) with :mod:`ast`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "src" / "quadctl"

LAYERS: list[tuple[str, ...]] = [
    ("core",),
    ("runtime",),
    ("vehicle", "flightlogs"),
    ("actuators",),
    ("dynamics",),
    ("sensors", "references", "controllers"),
    ("sim",),
    ("tuning", "sysid"),
    ("campaigns",),
    ("cli",),
    ("__init__",),
]
LAYER_OF = {pkg: i for i, group in enumerate(LAYERS) for pkg in group}

ROOT_ENTRIES = {f"{p}" for p in LAYER_OF if p != "__init__"} | {"__init__.py", "README.md"}
"""What the root of ``src/quadctl`` holds: the loop's boxes, the tools, the leaf ``core``."""


def _package_of(module: Path) -> str:
    rel = module.relative_to(PACKAGE)
    return "__init__" if len(rel.parts) == 1 else rel.parts[0]


def _imported_packages(module: Path) -> list[tuple[int, str]]:
    """(line, top-level quadctl package) of every quadctl import in ``module``."""
    tree = ast.parse(module.read_text(), filename=str(module))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "quadctl":  # from quadctl import x: x is a package or the API
                names = [f"quadctl.{a.name}" for a in node.names]
            else:
                names = [node.module]
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            raise AssertionError(
                f"{module}:{node.lineno}: relative import; quadctl uses absolute ones"
            )
        for name in names:
            parts = name.split(".")
            if parts[0] != "quadctl":
                continue
            target = parts[1] if len(parts) > 1 else "__init__"
            if target not in LAYER_OF:  # a name of the public API, e.g. quadctl.__version__
                target = "__init__"
            found.append((node.lineno, target))
    return found


def test_root_holds_only_the_loop_boxes_and_tools() -> None:
    entries = {p.name for p in PACKAGE.iterdir() if p.name != "__pycache__"}
    assert entries == ROOT_ENTRIES, f"unexpected at the root: {sorted(entries - ROOT_ENTRIES)}"


def test_every_package_has_a_layer() -> None:
    packages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert packages <= set(LAYER_OF), sorted(packages - set(LAYER_OF))


@pytest.mark.parametrize(
    "module", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE))
)
def test_imports_point_downwards(module: Path) -> None:
    own = _package_of(module)
    bad = [
        f"line {line}: {own} (layer {LAYER_OF[own]}) imports {target} (layer {LAYER_OF[target]})"
        for line, target in _imported_packages(module)
        if target != own and LAYER_OF[target] >= LAYER_OF[own]
    ]
    assert not bad, f"{module.relative_to(PACKAGE)}: " + "; ".join(bad)


def test_the_checker_sees_an_upward_import(tmp_path: Path) -> None:
    """The walker itself: an upward import inside a function is found."""
    src = tmp_path / "m.py"
    src.write_text(
        "def f():\n    from quadctl.sim.api import simulate\n    import quadctl.core.lie\n"
    )
    assert _imported_packages(src) == [(2, "sim"), (3, "core")]


def test_every_folder_says_what_it_holds_and_may_import() -> None:
    for pkg in sorted(set(LAYER_OF) - {"__init__"}):
        readme = PACKAGE / pkg / "README.md"
        assert readme.is_file(), f"{pkg}/ has no README.md"
        assert "May import" in readme.read_text(), (
            f"{pkg}/README.md does not say what it may import"
        )
