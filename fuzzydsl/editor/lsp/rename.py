"""Renaming a term, constant, table or controller across a model tree.

What may be renamed and to what is decided here, from the names the tree declares; the
occurrences are `features.references` of the declaration. A rename the names allow can
still break the model (a table shared by controllers whose variables differ, a header
label that is a term of two variables): the server re-checks the renamed texts and
refuses with the first error the rename would add (`added_errors`).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

from ...lang.diagnostics import Diagnostic
from ...lang.ir import Const, Controller, Node, SysConst, Table, Term
from .analysis import Analysis, FileView
from .features import KEYWORDS, Names, resolve_all
from .index import Target, target_at

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z_0-9]*\Z")
Renamed = Term | Const | Table | Controller | SysConst
WHAT = {Term: "term", Const: "constant", Table: "table", Controller: "controller",
        SysConst: "constant"}


class RenameRefused(Exception):
    """A rename that is not made; the message says why."""


def subject(view: FileView, names: Names, offset: int) -> tuple[Target, Renamed]:
    """The name under the cursor and the declaration a rename there renames."""
    target = target_at(view.tree, view.decls, offset, view.extents)
    if target is None:
        raise RenameRefused("nothing to rename here: put the cursor on the name of a term, "
                            "constant, table or controller")
    node = next(iter(resolve_all(names, target)), None)
    if node is None or node.span is None:
        raise RenameRefused(f"'{target.name}' names nothing declared in this model tree")
    if not isinstance(node, Renamed):
        kind = re.sub(r"(?<!^)([A-Z])", r" \1", type(node).__name__).lower()
        raise RenameRefused(f"'{target.name}' is a {kind}: only terms, constants, tables "
                            "and controllers are renamed")
    return target, node


def check_new_name(names: Names, node: Renamed, new: str) -> None:
    """Raise RenameRefused when `new` is not a name, or is already taken beside `node`."""
    if not IDENTIFIER.match(new):
        raise RenameRefused(f"'{new}' is not a name: a letter or '_', then letters, digits "
                            "or '_'")
    if new in KEYWORDS:
        raise RenameRefused(f"'{new}' is a keyword of the language")
    if new == node.name:
        return
    taken = _taken(names, node, new)
    if taken is not None:
        raise RenameRefused(f"cannot rename '{node.name}' to '{new}': {taken}")


def _where(node: Node) -> str:
    return f" (at {node.span.file}:{node.span.line})" if node.span is not None else ""


def _taken(names: Names, node: Renamed, new: str) -> str | None:
    """Why `new` collides with a name declared beside `node` (None when it does not)."""
    if isinstance(node, Term):
        var = names.variable_of(node)
        other = next((t for t in var.terms if t.name == new), None) if var else None
        return f"'{var.name}' already has a term '{new}'{_where(other)}" \
            if var and other else None
    if isinstance(node, Const):
        cs = next((s for s in names.const_sets.values() if any(c is node for c in s.consts)),
                  None)
        found = cs.get(new) if cs else None
        return f"constant set '{cs.name}' already has a constant '{new}'{_where(found)}" \
            if cs and found else None
    if isinstance(node, Table):
        table = names.tables.get(new)
        return f"a table '{new}' is already declared{_where(table)}" if table else None
    if isinstance(node, Controller):
        same = names.controllers.get(new) or names.systems.get(new)
        kind = "controller" if new in names.controllers else "system"
        return f"a {kind} '{new}' is already declared{_where(same)}" if same else None
    for system in names.systems.values():  # a system's constant: the system's own names
        if any(c is node for c in system.consts):
            mine: list[Node] = [*system.inputs, *system.outputs, *system.instances,
                                *system.consts, *system.assigns]
            clash = next((n for n in mine if getattr(n, "name", None) == new), None)
            return f"system '{system.name}' already has a name '{new}'{_where(clash)}" \
                if clash else None
    return None


def what(node: Renamed) -> str:
    """'term', 'constant', 'table' or 'controller'."""
    return WHAT[type(node)]


Occurrence = tuple[Path, int, int]  # file, start, end (offsets into its text, BOM skipped)


def renamed_texts(texts: Mapping[Path, str], found: Iterable[Occurrence], new: str
                  ) -> dict[Path, str]:
    """Each file's text with its occurrences replaced by `new` (the files with any)."""
    by_file: dict[Path, list[tuple[int, int]]] = {}
    for path, start, end in found:
        by_file.setdefault(path, []).append((start, end))
    out: dict[Path, str] = {}
    for path, spans in by_file.items():
        text = texts[path]
        bom = 1 if text.startswith("\ufeff") else 0  # the parser's offsets skip it
        for start, end in sorted(set(spans), reverse=True):
            text = text[:start + bom] + new + text[end + bom:]
        out[path] = text
    return out


def added_errors(before: Analysis, after: Analysis) -> list[Diagnostic]:
    """The errors of `after` that `before` did not have, matched by file, code and line
    (a rename moves no line, but changes the names messages quote)."""
    def key(d: Diagnostic) -> tuple[str, str, int]:
        return (d.span.file if d.span else "", d.code, d.span.line if d.span else 0)

    def errors(a: Analysis) -> list[Diagnostic]:
        diags = [d for ds in a.diagnostics.values() for d in ds] + a.unplaced
        return sorted((d for d in diags if d.severity.value == "error"),
                      key=lambda d: (key(d), d.message))

    left = Counter(key(d) for d in errors(before))
    out = []
    for d in errors(after):
        if left[key(d)] > 0:
            left[key(d)] -= 1
        else:
            out.append(d)
    return out
