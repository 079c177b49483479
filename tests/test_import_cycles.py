"""No import circle among quadctl's modules.

The graph: one node per module of ``src/quadctl``, one edge per ``import`` statement
naming another quadctl module (read with :mod:`ast`, imports inside functions included,
since a lazy import is still a dependency). ``from quadctl.x import name`` points at the
module ``quadctl.x.name`` when there is one, else at ``quadctl.x``. A package's
``__init__.py`` importing its own submodules is the package assembling its public names
(re-exports, the controller registry), not a dependency of one module on another: those
edges are left out; a module importing a package's ``__init__`` is an edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "src" / "quadctl"


def _modules(root: Path) -> dict[str, tuple[Path, bool]]:
    """Return module name -> (file, whether it is a package's ``__init__``)."""
    found = {}
    for p in root.rglob("*.py"):
        parts = list(p.relative_to(root.parent).with_suffix("").parts)
        init = parts[-1] == "__init__"
        found[".".join(parts[:-1] if init else parts)] = (p, init)
    return found


def import_graph(root: Path) -> dict[str, set[str]]:
    """Return the import graph of the package at ``root`` (see the module docstring)."""
    mods = _modules(root)
    top = root.name

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, (path, init) in mods.items():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    names.append(full if full in mods else node.module)
            for name in names:
                target = resolve(name) if name.split(".")[0] == top else None
                if target is None or target == m:
                    continue
                if init and target.startswith(m + "."):  # the package assembling itself
                    continue
                graph[m].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Return the strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle() -> None:
    found = cycles(import_graph(PACKAGE))
    assert not found, f"import circles: {found}"


def test_the_checker_sees_a_lazy_circle(tmp_path: Path) -> None:
    """A circle through an import inside a function is found; a package's own re-exports are not."""
    pkg = tmp_path / "quadctl"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from quadctl.a.one import f\n")
    (pkg / "a" / "__init__.py").write_text("from quadctl.a import one, two\n")
    (pkg / "a" / "one.py").write_text("def f():\n    from quadctl.a.two import g\n")
    (pkg / "a" / "two.py").write_text("import quadctl.a.one\nfrom quadctl.a import one\n")
    graph = import_graph(pkg)
    assert graph["quadctl"] == set() and graph["quadctl.a"] == set()
    assert cycles(graph) == [["quadctl.a.one", "quadctl.a.two"]]
