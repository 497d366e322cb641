"""Checks on tunable numbers that tuning cannot move: a constant whose every reader is a slot.

A labelled cell of a tunable table (or a cell marked `~`) is a slot of its own that starts
from its constant's value and is then compiled from the slot, not from the constant
(compiler/controllers.py). A tunable constant named only by such cells is read by nothing
at run time, so its slot is searched in vain.
"""

from __future__ import annotations

from collections import Counter

from ..diagnostics import DiagnosticSink
from ..ir import ConstSet, LabelConsequent, Model
from ..wording import plural

ConstKey = tuple[str, str]


def _owner(model: Model, value_set: str | None, label: str) -> ConstSet | None:
    """The constant set a label resolves to, as the controller compiler resolves it."""
    if value_set in model.const_sets:
        return model.const_sets[value_set]
    owners = [s for s in model.const_sets.values() if s.get(label)]
    return owners[0] if owners else None


def _readers(model: Model) -> tuple[set[ConstKey], Counter[tuple[ConstKey, str]]]:
    """Constants read at run time, and per constant and table the slot cells naming it."""
    read: set[ConstKey] = set()
    slot_cells: Counter[tuple[ConstKey, str]] = Counter()
    for ctrl in model.controllers.values():
        if ctrl.kind == "mamdani":
            continue  # a Mamdani cell names an output term, not a constant
        for use in ctrl.tables:
            table = model.tables.get(use.table)
            if table is None:
                continue
            for cell in table.cells:
                if cell.label is None or cell.value is not None:
                    continue  # a number, or an empty cell
                owner = _owner(model, table.value_set, cell.label)
                if owner is None or owner.get(cell.label) is None:
                    continue  # an unknown label: check_tables reports it
                key = (owner.name, cell.label)
                if cell.tunable or table.all_tunable:
                    slot_cells[(key, table.name)] += 1
                else:
                    read.add(key)
        for block in ctrl.rule_blocks:
            for rule in block.rules:
                for c in rule.consequents:
                    if isinstance(c, LabelConsequent):
                        owner = _owner(model, block.value_set, c.label)
                        if owner is not None:
                            read.add((owner.name, c.label))
    return read, slot_cells


def check_tunables(model: Model, sink: DiagnosticSink) -> None:
    """Warn, at its `tunable`, about a tunable constant that only slot cells name."""
    read, slot_cells = _readers(model)
    for cs in model.const_sets.values():
        for c in cs.consts:
            key = (cs.name, c.name)
            if c.value.tunable is None or key in read:
                continue
            tables = [(t, n) for (k, t), n in slot_cells.items() if k == key]
            if not tables:
                continue  # named by nothing at all: `check` reports it as unused
            cells = sum(n for _, n in tables)
            names = ", ".join(f"'{t}'" for t, _ in tables)
            sink.warning(
                "ineffective-tunable",
                f"tuning constant '{c.name}' of '{cs.name}' cannot change the model: every "
                f"cell naming it ({plural(cells, 'cell')} of table {names}) is a tunable slot "
                "of its own, which starts from the constant's value and no longer reads it",
                c.value.tunable.span or c.span,
                "drop this `tunable`, or make the cells fixed (no `tunable` on the table, "
                "no `~`) to tune the constant for all of them")
