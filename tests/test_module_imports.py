"""The package's import graph: data flows one way, and no import (local or not) closes a circle.

Read from the source with `ast`, so a function-local import counts as much as a top-level
one: a circle hidden in a function breaks only when that function first runs. Imports under
`if TYPE_CHECKING:` are for annotations and never run, so they are no edge of the circle
check; the package-level direction counts them too, as a reader of the code does.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import fuzzydsl

PACKAGE = Path(fuzzydsl.__file__).parent
# The packages each package may import (besides itself): the pipeline of README's Layout
# section, read one way. `api` is api.py and the root package, which re-exports it;
# `__main__` is `python -m fuzzydsl`. A new package gets its row here.
ALLOWED: dict[str, set[str]] = {
    "lang": set(),
    "files": {"lang"},
    "compiler": {"lang", "files"},
    "backends": {"lang", "files", "compiler"},
    "compiled": {"lang", "files", "compiler", "backends"},
    "api": {"lang", "files", "compiler", "backends", "compiled"},
    "sim": {"lang", "files", "compiler", "backends", "compiled"},
    "tune": {"lang", "files", "compiler", "backends", "compiled", "sim"},
    "data": {"lang", "files", "compiler", "backends", "compiled", "api"},
    "analysis": {"lang", "files", "compiler", "backends", "compiled", "api", "sim"},
    "review": {"lang", "files", "compiler", "backends", "compiled", "api", "sim", "analysis"},
    "formats": {"lang", "files", "compiler", "backends", "compiled", "api", "review"},
    "editor": {"lang", "files", "compiler", "backends", "compiled", "api", "review"},
    "cli": {"lang", "files", "compiler", "backends", "compiled", "api", "sim", "tune", "data",
            "analysis", "review", "formats", "editor"},
    "__main__": {"cli"},
}


def _module_name(path: Path) -> str:
    parts = ["fuzzydsl", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _package(module: str) -> str:
    """The row of ALLOWED a module belongs to: its package, or its own name at the top."""
    parts = module.split(".")
    return "api" if len(parts) == 1 else parts[1]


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


def _against_the_flow(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """Each `module -> module` edge whose packages ALLOWED has no edge for, by package pair."""
    found: dict[str, list[str]] = {}
    for name, targets in graph.items():
        for target in sorted(targets):
            a, b = _package(name), _package(target)
            if a != b and b not in ALLOWED.get(a, set()):
                found.setdefault(f"{a} -> {b}", []).append(f"{name} -> {target}")
    return found


def test_every_package_has_a_row_and_the_rows_run_one_way() -> None:
    assert {_package(n) for n in MODULES} == set(ALLOWED)
    assert _cycles(ALLOWED) == []


def test_packages_import_one_way() -> None:
    graph = {name: _imports(name, typing_too=True) for name in MODULES}
    assert _against_the_flow(graph) == {}


def test_the_checker_sees_local_imports() -> None:
    # backend imports the numba package inside a function (numba is optional)
    assert "fuzzydsl.backends.numba" in _imports("fuzzydsl.backends.selection")
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    # an edge with no entry in its package's row is reported; the root package is the API's row
    assert _against_the_flow({"fuzzydsl.sim.x": {"fuzzydsl.cli.y", "fuzzydsl.lang.z"},
                              "fuzzydsl.lang.z": {"fuzzydsl"}}) == {
        "sim -> cli": ["fuzzydsl.sim.x -> fuzzydsl.cli.y"],
        "lang -> api": ["fuzzydsl.lang.z -> fuzzydsl"]}
