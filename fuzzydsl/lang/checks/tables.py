"""Checks on rule tables on their own: value sets, cell values, tunable bounds."""

from __future__ import annotations

from ..diagnostics import DiagnosticSink, did_you_mean
from ..ir import Model, Table


def table_value_labels(model: Model, table: Table) -> tuple[set[str], str]:
    """The labels a cell of `table` may hold, and what they are (for messages)."""
    if table.value_set is None:
        return set(), "numbers"
    cs = model.const_sets.get(table.value_set)
    if cs is not None:
        return {c.name for c in cs.consts}, f"constants of '{cs.name}'"
    var = model.variables.get(table.value_set)
    if var is not None and var.role == "output":
        # A term that failed to lower still names a cell's value: no second error.
        return set(var.term_names()) | var.broken_terms, f"terms of output '{var.name}'"
    return set(), ""


def check_tables(model: Model, sink: DiagnosticSink) -> None:
    """Value sets exist; every cell is a valid label or number; tunable cells have bounds."""
    for table in model.tables.values():
        labels, what = table_value_labels(model, table)
        if table.value_set is not None and not what:
            candidates = [*model.const_sets, *(v.name for v in model.variables.values()
                                               if v.role == "output")]
            sink.error("undefined", f"'{table.value_set}' is neither a constant set nor an "
                       "output variable with terms", table.span,
                       did_you_mean(table.value_set, candidates))
            continue
        if (table.all_tunable or any(c.tunable for c in table.cells)) and table.bounds is None:
            sink.error("tunable", f"table '{table.name}' has tunable cells but no bounds",
                       table.span, "write `tunable [lo, hi]` or `bounds [lo, hi]` after the "
                       "table's signature")
        mamdani = table.value_set in model.variables
        for cell in table.cells:
            if cell.label is not None and cell.label not in labels:
                hint = did_you_mean(cell.label, labels)
                if not hint:
                    hint = (f"expected one of {', '.join(sorted(labels))}" if labels
                            else "this table takes numbers: declare its value set with "
                            "`: NAME` after the signature")
                sink.error("cell", f"'{cell.label}' is not one of the {what or 'labels'} "
                           f"of table '{table.name}'", cell.span, hint)
            if cell.value is not None and mamdani:
                sink.error("cell", f"table '{table.name}' holds output terms; a number "
                           "cannot stand in a Mamdani table", cell.span)
            if cell.tunable and mamdani:
                sink.error("tunable", "a Mamdani cell (an output term) cannot be tunable",
                           cell.span)
            if (cell.tunable or table.all_tunable) and table.bounds is not None and (
                cell.value is not None
                and not table.bounds.lo <= cell.value.value <= table.bounds.hi
            ):
                sink.error("bounds", f"the cell value {cell.value.value:g} lies outside the "
                           f"table's bounds [{table.bounds.lo:g}, {table.bounds.hi:g}]",
                           cell.span)
