"""Tree to IR: turn one file's lark tree into IR declarations, with a span on every node.

Lowering checks what one file can check on its own (grid shapes, header names against
the table's signature, constant expressions, units); checks that need the whole model
(names across imports, terms against variables) live in `checks`. Each kind of
declaration is lowered by its own lark Transformer in `fuzzydsl/lang/lowering/`.
"""

from __future__ import annotations

from lark import Token, Tree

from .diagnostics import DiagnosticSink
from .lowering.base import (
    BUILTIN_CONSTANTS,
    BUILTIN_FUNCTIONS,
    KNOWN_UNITS,
    MAX_GRID_CELLS,
    MAX_INDEX_DIGITS,
    MAX_INDEX_RANGE,
    MAX_INSTANCES,
    MAX_MAGNITUDE,
    MAX_RESOLUTION,
    FileDecls,
    Lowering,
    NotConstant,
)
from .lowering.constraints import ConstraintLowering
from .lowering.consts import ConstsLowering
from .lowering.controllers import ControllerLowering
from .lowering.expect import ExpectLowering
from .lowering.imports import ImportLowering
from .lowering.systems import SystemLowering
from .lowering.tables import TableLowering
from .lowering.variables import VariableLowering

# The transformer of each top-level declaration, by its rule in fz.lark.
DECLARATIONS: dict[str, type[Lowering]] = {
    "import_stmt": ImportLowering,
    "consts_decl": ConstsLowering,
    "var_decl": VariableLowering,
    "table_decl": TableLowering,
    "controller_decl": ControllerLowering,
    "system_decl": SystemLowering,
    "expect_stmt": ExpectLowering,
    "tie_decl": ConstraintLowering,
    "monotone_decl": ConstraintLowering,
    "ordered_decl": ConstraintLowering,
}


class Lowerer:
    """Lower one parsed file."""

    def __init__(self, path: str, sink: DiagnosticSink) -> None:
        self.path = path
        self.sink = sink

    def lower(self, tree: Tree[Token]) -> FileDecls:
        """Every declaration of the file, each error of its own reported to the sink."""
        out = FileDecls(self.path)
        lowerings: dict[str, Lowering] = {}  # one of each kind serves the whole file
        for item in tree.children:
            if not isinstance(item, Tree):
                continue
            kind = DECLARATIONS.get(item.data)
            if kind is None:  # pragma: no cover - grammar and lowering out of step
                continue
            if item.data not in lowerings:
                lowerings[item.data] = kind(self.path, self.sink, out)
            lowerings[item.data].transform(item)
        return out


__all__ = [
    "BUILTIN_CONSTANTS", "BUILTIN_FUNCTIONS", "DECLARATIONS", "KNOWN_UNITS", "MAX_GRID_CELLS",
    "MAX_INDEX_DIGITS", "MAX_INDEX_RANGE", "MAX_INSTANCES", "MAX_MAGNITUDE", "MAX_RESOLUTION",
    "FileDecls", "Lowerer", "NotConstant",
]
