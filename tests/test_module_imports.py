"""The package's import graph: data flows one way, and no import (local or not) closes a circle.

Read from the source with `ast`, so a function-local import counts as much as a top-level
one: a circle hidden in a function breaks only when that function first runs. Imports under
`if TYPE_CHECKING:` are for annotations and never run, so they are no edge of the graph.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import fuzzydsl

PACKAGE = Path(fuzzydsl.__file__).parent
# The stages below the public API: they may use the compiled objects, never `fuzzydsl.api`.
LOWER = ("sim", "numba_backend", "tune", "checks", "parser", "lower", "loader", "ir",
         "slots", "diagnostics", "membership", "operators", "plan", "compiler",
         "graph_compiler", "graph", "evaluate", "mamdani", "codewriter", "emit_python",
         "emit_c", "compiled",
         "backend", "batch", "scenarios", "atomic", "progress", "visitor",
         "lowering")


def _module_name(path: Path) -> str:
    parts = ["fuzzydsl", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(name: str, *, typing_too: bool = False) -> set[str]:
    """The fuzzydsl modules that module `name` imports anywhere in its source."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node) and not typing_too:
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    # A package's __init__ importing its own submodules is no circle: Python runs a
    # submodule's imports with the package already in sys.modules.
    return {t for t in found if t in MODULES and t != name}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return out


@pytest.mark.parametrize("name", sorted(MODULES))
def test_every_module_imports(name: str) -> None:
    if name == "fuzzydsl.__main__":
        pytest.skip("runs the CLI when imported")
    if name.startswith("fuzzydsl.backends.numba"):
        pytest.importorskip("numba")
    importlib.import_module(name)


def test_no_import_circle_local_or_not() -> None:
    # The root package re-exports the API, so every module reaches it: leave it out.
    graph = {name: _imports(name) - {"fuzzydsl"} for name in MODULES if name != "fuzzydsl"}
    assert _cycles(graph) == []


def test_lower_stages_never_import_the_api() -> None:
    lower = [n for n in MODULES
             if n != "fuzzydsl" and n.split(".")[1] in LOWER]
    offenders = {n: "fuzzydsl.api" for n in lower if "fuzzydsl.api" in _imports(n, typing_too=True)}
    assert offenders == {}


def test_the_checker_sees_local_imports() -> None:
    # backend imports the numba package inside a function (numba is optional)
    assert "fuzzydsl.backends.numba" in _imports("fuzzydsl.backends.selection")
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
