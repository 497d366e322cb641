"""`table NAME(axes) [: set] [tunable [lo, hi]] [bounds [lo, hi]] { grid }`: a rule table
drawn as the printed tables are, checked against its own signature."""

from __future__ import annotations

import math
from dataclasses import dataclass

from lark import Token, Tree, v_args
from lark.tree import Meta

from .. import ir
from ..diagnostics import Span
from ..wording import plural
from .base import MAX_GRID_CELLS, Lowering, ValueType


@dataclass(frozen=True)
class TableOption:
    """`tunable [lo, hi]` (all cells tunable) or `bounds [lo, hi]`."""

    all_tunable: bool
    bounds: Tree[Token] | None


@dataclass(frozen=True)
class GridCell:
    """A label, a number or `.`, with `~` when marked tunable."""

    token: Token
    tunable: bool
    meta: Meta


@dataclass(frozen=True)
class GridLine:
    """A header (`row \\ col [/ sub] | labels`) or a row of cells; `|` are layout only."""

    head: bool
    names: list[Token]  # a header's corner: row axis, column axis, sub-column axis
    cells: list[GridCell]
    starts_with_pipe: bool
    meta: Meta


@v_args(inline=True, meta=True)
class TableLowering(Lowering):
    def table_tunable(self, meta: Meta, bounds: Tree[Token] | None = None) -> TableOption:
        return TableOption(True, bounds)

    def table_bounds(self, meta: Meta, bounds: Tree[Token]) -> TableOption:
        return TableOption(False, bounds)

    def cell(self, meta: Meta, token: Token, tilde: Token | None) -> GridCell:
        return GridCell(token, tilde is not None, meta)

    def grid_head(self, meta: Meta, *items: Token | GridCell) -> GridLine:
        names = [t for t in items if isinstance(t, Token) and t.type == "NAME"]
        return GridLine(True, names, [c for c in items if isinstance(c, GridCell)], False, meta)

    def grid_row(self, meta: Meta, *items: Token | GridCell) -> GridLine:
        first = items[0]
        return GridLine(False, [], [c for c in items if isinstance(c, GridCell)],
                        isinstance(first, Token) and first.type == "PIPE", meta)

    def grid(self, meta: Meta, *lines: GridLine) -> list[GridLine]:
        return list(lines)

    def table_decl(self, meta: Meta, name_tok: Token,
                   *rest: Token | ValueType | TableOption | list[GridLine]) -> None:
        axes_toks: list[Token] = []
        value_set: str | None = None
        bounds: ir.Bounds | None = None
        all_tunable = False
        grid: list[GridLine] | None = None
        for child in rest:
            if isinstance(child, Token):
                axes_toks.append(child)
            elif isinstance(child, ValueType):
                value_set = child.name
            elif isinstance(child, TableOption):
                all_tunable = all_tunable or child.all_tunable
                if child.bounds is not None:
                    bounds = self.bounds(child.bounds)
            else:
                grid = child
        axes = [str(t) for t in axes_toks]
        span = self.span(name_tok)
        for i, tok in enumerate(axes_toks):
            if str(tok) in axes[:i]:
                self.sink.error("duplicate", f"axis '{tok}' appears twice in the table's inputs",
                                self.span(tok))
        if grid is None:
            self.sink.error("table-shape", f"table '{name_tok}' has no grid", span)
            self.out.broken_tables.add(str(name_tok))
            return
        if len(axes) not in (1, 2, 3):
            self.sink.error("table-shape", "a table grid has 1, 2 or 3 inputs "
                            f"(got {len(axes)}); write larger rule bases rule by rule", span)
            self.out.broken_tables.add(str(name_tok))
            return
        table = self._grid(str(name_tok), axes, grid, span)
        if table is None:
            self.out.broken_tables.add(str(name_tok))
            return
        self.out.tables.append(table.model_copy(update={
            "value_set": value_set, "bounds": bounds, "all_tunable": all_tunable,
        }))

    def _grid(self, name: str, axes: list[str], lines: list[GridLine], span: Span
              ) -> ir.Table | None:
        head = lines[0]
        if not head.head:
            self.sink.error("table-header", "a table grid starts with its header, "
                            f"like '{axes[0]} \\ {axes[-1]} | ...'", self.span(head.meta))
            return None
        head_names = head.names
        layout_toks = head_names[:3] if len(axes) == 3 else head_names[:2]
        layout = tuple(str(t) for t in layout_toks)
        if len(axes) == 1:
            # A one-input table is drawn as `x \ out | labels` over one row of cells.
            layout = (layout[0],)
        ok = True
        expected_axes = axes if len(axes) > 1 else [axes[0]]
        if sorted(layout) != sorted(expected_axes):
            self.sink.error(
                "table-header",
                f"the grid's header names {', '.join(layout) or 'nothing'}, but table "
                f"'{name}' is declared over ({', '.join(axes)})",
                self.span(head_names[0]).to(self.span(head_names[len(layout) - 1])),
            )
            return None
        col_cells = head.cells
        labels: dict[str, list[str]] = {}
        spans: dict[str, list[Span]] = {}
        body = lines[1:]
        if len(axes) == 1:
            return self._grid_1d(name, axes[0], head, col_cells, body, span)
        col_labels = self._label_list(col_cells, "column header")
        if col_labels is None:
            return None
        row_axis, col_axis = layout[0], layout[1]
        sub_labels: list[str] | None = None
        if len(axes) == 3:
            if not body or not body[0].starts_with_pipe:
                where = body[0] if body else head
                self.sink.error("table-header", "a 3-input grid needs a second header line "
                                "of sub-column labels starting with '|'", self.span(where.meta))
                return None
            sub_cells = body[0].cells
            # Each group repeats the sub-column labels: check duplicates group by group.
            subs = self._label_list(sub_cells, "sub-column header", unique=False)
            body = body[1:]
            if subs is None:
                return None
            n_groups = len(col_labels)
            if n_groups == 0 or len(subs) % n_groups:
                self.sink.error("table-shape", f"{len(subs)} sub-column labels do not split "
                                f"evenly under {n_groups} column groups",
                                self.span(sub_cells[0].meta))
                return None
            per = len(subs) // n_groups
            sub_labels = subs[:per]
            if len(set(sub_labels)) != per:
                self.sink.error("duplicate", "a label appears twice under one column group",
                                self.span(sub_cells[0].meta))
                return None
            for g in range(1, n_groups):
                group = subs[g * per:(g + 1) * per]
                if group != sub_labels:
                    self.sink.error("table-header", f"sub-columns under group "
                                    f"'{col_labels[g]}' read {' '.join(group)}; every group "
                                    f"must repeat {' '.join(sub_labels)}",
                                    self.span(sub_cells[g * per].meta))
                    ok = False
            labels[layout[2]] = sub_labels
            spans[layout[2]] = [self.span(c.token) for c in sub_cells[:per]]
        labels[col_axis] = col_labels
        spans[col_axis] = [self.span(c.token) for c in col_cells]
        n_cols = len(col_labels) * (len(sub_labels) if sub_labels else 1)
        row_labels: list[str] = []
        row_spans: list[Span] = []
        seen_rows: set[str] = set()
        cells: list[ir.Cell] = []
        for line in body:
            if line.head:
                self.sink.error("table-shape", "a second header inside the grid",
                                self.span(line.meta))
                ok = False
                continue
            items = line.cells
            if not items:
                continue
            row_tok = items[0].token
            if row_tok.type != "NAME":
                self.sink.error("table-shape", f"a row starts with its {row_axis} label, "
                                f"found '{row_tok}'", self.span(row_tok))
                ok = False
                continue
            row = str(row_tok)
            if row in seen_rows:
                self.sink.error("duplicate", f"row '{row}' appears twice", self.span(row_tok))
                ok = False
                continue
            row_labels.append(row)
            row_spans.append(self.span(row_tok))
            seen_rows.add(row)
            values = items[1:]
            if len(values) != n_cols:
                self.sink.error("table-shape", f"row '{row}' has {plural(len(values), 'cell')}; "
                                f"the header has {plural(n_cols, 'column')}",
                                self.span(line.meta))
                ok = False
                continue
            if len(cells) + n_cols > MAX_GRID_CELLS:
                self.sink.error("table-shape", "the grid is too large", self.span(line.meta))
                return None
            for j, cell in enumerate(values):
                placed = {row_axis: row}
                if sub_labels:
                    placed[col_axis] = col_labels[j // len(sub_labels)]
                    placed[layout[2]] = sub_labels[j % len(sub_labels)]
                else:
                    placed[col_axis] = col_labels[j]
                key = tuple(placed[a] for a in axes)
                cells.append(self._cell(cell, key))
        labels[row_axis] = row_labels
        spans[row_axis] = row_spans
        if not ok:
            return None
        return ir.Table(name=name, axes=axes, layout=layout, labels=labels, cells=cells,
                        label_spans=spans, span=span)

    def _grid_1d(self, name: str, axis: str, head: GridLine, col_cells: list[GridCell],
                 body: list[GridLine], span: Span) -> ir.Table | None:
        """One-input grid: `x \\ out | A B C` then one row `out | v v v`."""
        col_labels = self._label_list(col_cells, "column header")
        if col_labels is None:
            return None
        if len(body) != 1:
            self.sink.error("table-shape", "a one-input grid has exactly one row of values",
                            self.span(head.meta))
            return None
        items = body[0].cells[1:]
        if len(items) != len(col_labels):
            self.sink.error("table-shape", f"the row has {plural(len(items), 'cell')}; the "
                            f"header has {plural(len(col_labels), 'column')}",
                            self.span(body[0].meta))
            return None
        cells = [self._cell(c, (lab,)) for c, lab in zip(items, col_labels, strict=True)]
        return ir.Table(name=name, axes=[axis], layout=(axis,), labels={axis: col_labels},
                        label_spans={axis: [self.span(c.token) for c in col_cells]},
                        cells=cells, span=span)

    def _label_list(self, cells: list[GridCell], what: str, unique: bool = True
                    ) -> list[str] | None:
        labels: list[str] = []
        seen: set[str] = set()  # a set: a header of 10^5 labels must not take minutes
        for c in cells:
            tok = c.token
            if tok.type != "NAME" or c.tunable:
                self.sink.error("table-header", f"a {what} holds term labels, found '{tok}'",
                                self.span(tok))
                return None
            if unique and str(tok) in seen:
                self.sink.error("duplicate", f"label '{tok}' appears twice in the {what}",
                                self.span(tok))
                return None
            seen.add(str(tok))
            labels.append(str(tok))
        return labels

    def _cell(self, cell: GridCell, key: tuple[str, ...]) -> ir.Cell:
        tok = cell.token
        span = self.span(cell.meta)
        if tok.type == "EMPTY_CELL":
            return ir.Cell(key=key, tunable=False, span=span)
        if tok.type == "SIGNED_NUMBER":
            num = ir.Num(value=float(tok), text=str(tok), span=self.span(tok))
            if not math.isfinite(num.value):
                self.not_finite(str(tok), self.span(tok))
            return ir.Cell(key=key, value=num, tunable=cell.tunable, span=span)
        return ir.Cell(key=key, label=str(tok), tunable=cell.tunable, span=span)
