"""The package's import graph: every simcore module imports, and no module-level import cycle.

The graph is read statically (``ast``) from the module-level statements of every module under
simcore/: ``from .x import``, ``from ..x import``, ``from . import x``, ``import simcore.x`` and
``from simcore.x import``.  Function-local imports are not edges (they run at call time).
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import simcore

PACKAGE_DIR = Path(simcore.__file__).resolve().parent


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE_DIR.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def simcore_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _module_level(body):
    """The statements that run at import: the top level and inside top-level if / try blocks."""
    for node in body:
        yield node
        if isinstance(node, ast.If):
            yield from _module_level(node.body)
            yield from _module_level(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody, *(h.body for h in node.handlers)):
                yield from _module_level(block)


def imported_modules(name: str, path: Path, known) -> set[str]:
    """The simcore modules that module ``name`` imports at module level."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in _module_level(ast.parse(path.read_text(), str(path)).body):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # ``from .pkg import sub`` imports the submodule ``pkg.sub`` when there is one
            targets = [target] + [f"{target}.{alias.name}" for alias in node.names]
        else:
            continue
        out.update(t for t in targets if t in known and t != name)
    return out


def import_graph() -> dict[str, set[str]]:
    modules = simcore_modules()
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path ``[a, b, ..., a]``, or None (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_find_cycle_finds_a_cycle_and_accepts_a_tree():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_static_scan_sees_relative_and_absolute_imports(tmp_path):
    pkg = tmp_path / "simcore"
    known = {"simcore", "simcore.run", "simcore.engine", "simcore.io", "simcore.analysis", "simcore.analysis.table"}
    src = pkg / "analysis" / "x.py"
    src.parent.mkdir(parents=True)
    src.write_text("from .. import io\nfrom ..engine import simulate\nimport simcore.run\n"
                   "try:\n    from .table import load_run\nexcept ImportError:\n    pass\n"
                   "def f():\n    from ..scene import Scene\n")
    assert imported_modules("simcore.analysis.x", src, known) == {
        "simcore", "simcore.io", "simcore.engine", "simcore.run", "simcore.analysis.table"}


def test_the_scan_sees_the_engine_edges():
    graph = import_graph()
    assert "simcore.engine" in graph["simcore.run"]
    assert "simcore.engine" in graph["simcore.pilot"]
    assert "simcore.tracer" in graph["simcore.engine"]


def test_no_import_cycle_in_simcore():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("name", sorted(simcore_modules()))
def test_every_module_imports(name):
    importlib.import_module(name)
