"""Tree to IR: turn one file's lark tree into IR declarations, with a span on every node.

Lowering checks what one file can check on its own (grid shapes, header names against
the table's signature, constant expressions, units); checks that need the whole model
(names across imports, terms against variables) live in `checks`.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any

from lark import Token, Tree

from . import ir
from .diagnostics import DiagnosticSink, Span
from .membership import PARTITIONS, SHAPES, partition_params
from .operators import Aggregation, Defuzzifier, Implication, SNorm, TNorm
from .wording import plural

KNOWN_UNITS = {
    "mm", "cm", "m", "rad", "deg", "s", "ms", "mm/s", "cm/s", "m/s", "rad/s", "deg/s", "%",
    "none",
}
BUILTIN_CONSTANTS = {"pi": math.pi, "e": math.e}
BUILTIN_FUNCTIONS = {"sum", "min", "max", "clip", "abs"}
MAX_GRID_CELLS = 100_000
# A Mamdani output's universe is sampled at `resolution` points for every input sample
# and rule: 10^6 points is ~1 s and 8 MB a sample; 10^10 would ask for 74 GiB.
MAX_RESOLUTION = 1_000_000
# Every instance of a system is compiled, drawn and explained one by one: 10^8 of them
# (`c[i] = k(a) for i in 1..100000000`) took minutes and gigabytes in `explain`.
MAX_INSTANCES = 10_000
# Universes and Sugeno consequents lie within ±MAX_MAGNITUDE: a weighted sum over
# 10^5 rules (or a centroid over 10^6 grid points) of such values stays finite.
MAX_MAGNITUDE = 1e300
MAX_INDEX_RANGE = 10_000
MAX_INDEX_DIGITS = 18


@dataclass
class FileDecls:
    """What one file declares, in source order."""

    path: str
    imports: list[tuple[str, Span]] = field(default_factory=list)
    variables: list[ir.Variable] = field(default_factory=list)
    const_sets: list[ir.ConstSet] = field(default_factory=list)
    tables: list[ir.Table] = field(default_factory=list)
    controllers: list[ir.Controller] = field(default_factory=list)
    systems: list[ir.System] = field(default_factory=list)
    broken_tables: set[str] = field(default_factory=set)  # declared, dropped for errors


class NotConstant(Exception):
    """An expression that should be a number refers to something else."""

    def __init__(self, message: str, span: Span) -> None:
        super().__init__(message)
        self.span = span


class Lowerer:
    """Lower one parsed file."""

    def __init__(self, path: str, sink: DiagnosticSink) -> None:
        self.path = path
        self.sink = sink

    # ---- spans ------------------------------------------------------------------
    def span(self, node: Tree[Token] | Token) -> Span:
        if isinstance(node, Token):
            return Span(
                file=self.path, line=node.line or 1, column=node.column or 1,
                end_line=node.end_line or node.line or 1,
                end_column=node.end_column or (node.column or 1) + 1,
                start=node.start_pos or 0, end=node.end_pos or (node.start_pos or 0) + 1,
            )
        meta = node.meta
        if getattr(meta, "empty", True):
            return Span.point(self.path)
        return Span(
            file=self.path, line=meta.line, column=meta.column, end_line=meta.end_line,
            end_column=meta.end_column, start=meta.start_pos, end=meta.end_pos,
        )

    # ---- entry --------------------------------------------------------------------
    def lower(self, tree: Tree[Token]) -> FileDecls:
        out = FileDecls(self.path)
        for item in tree.children:
            if not isinstance(item, Tree):
                continue
            handler = getattr(self, f"_{item.data}", None)
            if handler is None:  # pragma: no cover - grammar and lowerer out of step
                continue
            handler(item, out)
        return out

    # ---- numbers ------------------------------------------------------------------
    def const_value(self, node: Tree[Token] | Token) -> float:
        """Evaluate a constant expression: numbers, pi, e and + - * / ^."""
        if isinstance(node, Token):
            raise NotConstant(f"expected a number, found '{node}'", self.span(node))
        kind = node.data
        kids = node.children
        if kind == "number":
            value = float(str(kids[0]))
            if not math.isfinite(value):  # even where the expression would be (pi / 1e999)
                raise NotConstant(_not_finite_message(str(kids[0])), self.span(node))
            return value
        if kind == "ref":
            name = str(kids[0])
            if name in BUILTIN_CONSTANTS:
                return BUILTIN_CONSTANTS[name]
            raise NotConstant(f"'{name}' is not a number here (only pi and e are known)",
                              self.span(node))
        if kind == "neg":
            return -self.const_value(kids[0])
        binary = {"add": float.__add__, "sub": float.__sub__, "mul": float.__mul__}
        if kind in binary:
            return binary[kind](self.const_value(kids[0]), self.const_value(kids[1]))
        if kind == "div":
            den = self.const_value(kids[1])
            if den == 0:
                raise NotConstant("division by zero", self.span(node))
            return self.const_value(kids[0]) / den
        if kind == "pow":
            base, exponent = self.const_value(kids[0]), self.const_value(kids[1])
            try:
                value = base ** exponent
            except OverflowError:  # Python's text is "(34, 'Numerical result out of range')"
                raise NotConstant(f"{base:g} ^ {exponent:g} is too large for a number "
                                  "(above 1.8e308)", self.span(node)) from None
            except ZeroDivisionError:
                raise NotConstant("0 cannot be raised to a negative power",
                                  self.span(node)) from None
            if isinstance(value, complex):
                raise NotConstant("the power is not a real number", self.span(node))
            return value
        raise NotConstant("expected a number", self.span(node))

    def num(self, node: Tree[Token] | Token) -> ir.Num:
        """A plain number (no tunable marker) from an expression node."""
        span = self.span(node)
        try:
            value = self.const_value(node)
        except NotConstant as exc:
            self.sink.error("not-a-number", str(exc), exc.span)
            value = math.nan
        except RecursionError:
            self.sink.error("syntax", "expression nested too deeply", span)
            value = math.nan
        if not math.isfinite(value) and not math.isnan(value):
            self.not_finite(self._text(node), span)
        return ir.Num(value=value, text=self._text(node), span=span)

    def not_finite(self, text: str, span: Span) -> None:
        """Report a number that overflowed to infinity (`1e999`, `1e200 * 1e200`)."""
        self.sink.error("not-a-number", _not_finite_message(text), span)

    def _text(self, node: Tree[Token] | Token) -> str:
        if isinstance(node, Token):
            return str(node)
        if node.data == "number":
            return str(node.children[0])
        return ""

    def slot_value(self, node: Tree[Token] | Token) -> ir.Num:
        """`expr` or `expr tunable [lo, hi]`."""
        assert isinstance(node, Tree)
        expr, tun = node.children[0], node.children[1]
        base = self.num(expr)
        if tun is None:
            return base
        assert isinstance(tun, Tree)
        bounds = self.bounds(tun.children[0])
        return ir.Num(value=base.value, text=base.text, tunable=bounds, span=base.span)

    def bounds(self, node: Tree[Token] | Token | None) -> ir.Bounds:
        assert isinstance(node, Tree)
        lo = self.num(node.children[0])
        hi = self.num(node.children[1])
        span = self.span(node)
        if lo.value >= hi.value:
            self.sink.error("bounds", f"bounds need lo < hi (got [{lo.value:g}, {hi.value:g}])",
                            span)
        return ir.Bounds(lo=lo.value, hi=hi.value, span=span)

    # ---- imports ----------------------------------------------------------------------
    def _import_stmt(self, node: Tree[Token], out: FileDecls) -> None:
        tok = node.children[0]
        assert isinstance(tok, Token)
        out.imports.append((str(tok)[1:-1], self.span(tok)))

    # ---- units ------------------------------------------------------------------------
    def unit(self, node: Tree[Token] | Token | None) -> str | None:
        if node is None:
            return None
        text = str(node) if isinstance(node, Token) else "/".join(str(t) for t in node.children)
        if text not in KNOWN_UNITS:
            from .diagnostics import did_you_mean

            self.sink.error("unit", f"unknown unit '{text}'", self.span(node),
                            did_you_mean(text, KNOWN_UNITS)
                            or f"known units: {', '.join(sorted(KNOWN_UNITS))}")
            return text
        return None if text == "none" else text

    # ---- constant sets ------------------------------------------------------------------
    def _consts_decl(self, node: Tree[Token], out: FileDecls) -> None:
        name_tok, *rest = node.children
        unit_node = None
        items = []
        for child in rest:
            if isinstance(child, Tree) and child.data == "const_item":
                items.append(child)
            elif child is not None:
                unit_node = child
        consts = []
        seen: dict[str, Span] = {}
        for item in items:
            cname = str(item.children[0])
            cspan = self.span(item.children[0])
            if cname in seen:
                self.sink.error("duplicate", f"constant '{cname}' is defined twice in this set",
                                cspan, f"first defined at line {seen[cname].line}")
                continue
            seen[cname] = cspan
            value = self.slot_value(item.children[1])
            consts.append(ir.Const(name=cname, value=value, span=cspan))
        out.const_sets.append(ir.ConstSet(
            name=str(name_tok), unit=self.unit(unit_node), consts=consts, span=self.span(node)))

    # ---- variables ------------------------------------------------------------------------
    def _var_decl(self, node: Tree[Token], out: FileDecls) -> None:
        role_tok, name_tok, universe, *rest = node.children
        unit_node: Any = None
        resolution: int | None = None
        term_block: Tree[Token] | None = None
        for child in rest:
            if child is None:
                continue
            if isinstance(child, Tree) and child.data == "resolution":
                resolution = self._resolution(child)
            elif isinstance(child, Tree) and child.data == "term_block":
                term_block = child
            else:
                unit_node = child
        assert isinstance(universe, Tree)
        lo = self.num(universe.children[0])
        hi = self.num(universe.children[1])
        if lo.value >= hi.value:
            self.sink.error("universe", f"the universe needs lo < hi "
                            f"(got [{lo.value:g}, {hi.value:g}])", self.span(universe))
        elif math.isfinite(lo.value) and math.isfinite(hi.value) and not math.isfinite(
            hi.value - lo.value
        ):
            # Every grid, partition and membership computes hi - lo: an inf width makes
            # no rule fire and a Mamdani output inf.
            self.sink.error("universe", f"the universe [{lo.value:g}, {hi.value:g}] is too "
                            f"wide: its width hi - lo is not finite", self.span(universe),
                            f"keep hi - lo below {sys.float_info.max:.3g}")
        elif max(abs(lo.value), abs(hi.value)) > MAX_MAGNITUDE:
            # Outputs are sums over rules (and over grid points): bounded universes
            # keep those sums finite.
            self.sink.error("universe", f"the universe [{lo.value:g}, {hi.value:g}] is too "
                            f"large: its bounds lie within ±{MAX_MAGNITUDE:g}",
                            self.span(universe))
        terms: list[ir.Term] = []
        declared: set[str] = set()
        if term_block is not None:
            terms = self._terms(term_block, lo.value, hi.value)
            declared = {str(t) for d in term_block.children if isinstance(d, Tree)
                        for t in [c for c in d.children if isinstance(c, Token)][:-1]}
        out.variables.append(ir.Variable(
            name=str(name_tok), role=str(role_tok), lo=lo, hi=hi,
            unit=self.unit(unit_node), terms=terms, resolution=resolution,
            broken_terms=frozenset(declared - {t.name for t in terms}),
            span=self.span(name_tok),
        ))

    def _resolution(self, node: Tree[Token]) -> int:
        """`resolution N`: 2 to MAX_RESOLUTION points (an error, reported, when outside)."""
        text = str(node.children[0])
        span = self.span(node.children[0])
        # Compared as text first: int() refuses numbers of more than 4300 digits.
        if len(text.lstrip("0")) > len(str(MAX_RESOLUTION)) or int(text) > MAX_RESOLUTION:
            self.sink.error("resolution", f"resolution {text} is more than the "
                            f"{MAX_RESOLUTION:,} points a universe may have", span)
            return MAX_RESOLUTION  # the model fails to load; no "needs a resolution" too
        resolution = int(text)
        if resolution < 2:
            self.sink.error("resolution", "resolution must be at least 2 points",
                            self.span(node))
        return resolution

    def _terms(self, block: Tree[Token], lo: float, hi: float) -> list[ir.Term]:
        terms: list[ir.Term] = []
        seen: dict[str, Span] = {}
        for decl in block.children:
            assert isinstance(decl, Tree)
            names = [c for c in decl.children if isinstance(c, Token)]
            args = [c for c in decl.children if isinstance(c, Tree)]
            *label_toks, fn_tok = names
            fn = str(fn_tok)
            fn_span = self.span(fn_tok)
            for tok in label_toks:
                if str(tok) in seen:
                    self.sink.error("duplicate", f"term '{tok}' is defined twice",
                                    self.span(tok), f"first defined at line {seen[str(tok)].line}")
                seen[str(tok)] = self.span(tok)
            if fn in PARTITIONS:
                terms.extend(self._partition(fn, label_toks, args, lo, hi, fn_span))
                continue
            if fn not in SHAPES:
                from .diagnostics import did_you_mean

                # Before the count of names: `A B = tri_partiton()` is a misspelt partition.
                self.sink.error("shape", f"unknown membership shape '{fn}'", fn_span,
                                did_you_mean(fn, [*SHAPES, *PARTITIONS])
                                or f"known shapes: {', '.join([*SHAPES, *PARTITIONS])}")
                continue
            if len(label_toks) != 1:
                self.sink.error("shape", f"'{fn}' defines one term, but {len(label_toks)} "
                                "names stand before '='", self.span(label_toks[1]),
                                "use a partition such as gauss_partition() for several terms")
                continue
            params = [self.slot_value(a) for a in args]
            shape = SHAPES[fn]
            if len(params) != len(shape.params):
                self.sink.error("arity", f"'{fn}' takes {len(shape.params)} parameters "
                                f"({', '.join(shape.params)}), got {len(params)}", fn_span)
                continue
            if any(math.isnan(p.value) for p in params):
                continue  # a parameter that failed to evaluate is reported already
            for msg in shape.validate([p.value for p in params]):
                self.sink.error("membership", f"invalid {fn} parameters: {msg}",
                                self.span(decl))
            terms.append(ir.Term(name=str(label_toks[0]), shape=fn, params=params,
                                 span=self.span(label_toks[0])))
        return terms

    def _partition(self, fn: str, labels: list[Token], args: list[Tree[Token]], lo: float,
                   hi: float, span: Span) -> list[ir.Term]:
        cross = 0.5
        if args and fn == "tri_partition":
            # Triangles of a partition always cross at 0.5: an argument would be ignored.
            self.sink.error("arity", "tri_partition() takes no parameters (neighbouring "
                            "triangles cross at 0.5)", span)
            return []
        if args:
            cross = self.slot_value(args[0]).value
            if len(args) > 1 or not 0 < cross < 1:
                self.sink.error("arity", f"{fn}(cross) takes one optional crossing level "
                                "in (0, 1)", span)
                return []
        if not math.isfinite(lo) or not math.isfinite(hi) or lo >= hi:
            return []
        shape = PARTITIONS[fn]
        rows = partition_params(fn, lo, hi, len(labels), cross)
        return [
            ir.Term(name=str(tok), shape=shape,
                    params=[ir.Num(value=v, span=span) for v in row],
                    partition=f"{fn}({cross:g})" if args else f"{fn}()",
                    span=self.span(tok))
            for tok, row in zip(labels, rows, strict=True)
        ]

    # ---- tables -------------------------------------------------------------------------
    def _table_decl(self, node: Tree[Token], out: FileDecls) -> None:
        kids = node.children
        name_tok = kids[0]
        axes_toks: list[Token] = []
        value_set: str | None = None
        bounds: ir.Bounds | None = None
        all_tunable = False
        grid: Tree[Token] | None = None
        for child in kids[1:]:
            if isinstance(child, Token):
                axes_toks.append(child)
            elif child is None:
                continue
            elif child.data == "value_type":
                value_set = str(child.children[0])
            elif child.data == "table_tunable":
                all_tunable = True
                if child.children and child.children[0] is not None:
                    bounds = self.bounds(child.children[0])
            elif child.data == "table_bounds":
                bounds = self.bounds(child.children[0])
            elif child.data == "grid":
                grid = child
        axes = [str(t) for t in axes_toks]
        span = self.span(name_tok)
        for i, tok in enumerate(axes_toks):
            if str(tok) in axes[:i]:
                self.sink.error("duplicate", f"axis '{tok}' appears twice in the table's inputs",
                                self.span(tok))
        if grid is None:
            self.sink.error("table-shape", f"table '{name_tok}' has no grid", span)
            out.broken_tables.add(str(name_tok))
            return
        if len(axes) not in (1, 2, 3):
            self.sink.error("table-shape", "a table grid has 1, 2 or 3 inputs "
                            f"(got {len(axes)}); write larger rule bases rule by rule", span)
            out.broken_tables.add(str(name_tok))
            return
        table = self._grid(str(name_tok), axes, grid, span)
        if table is None:
            out.broken_tables.add(str(name_tok))
            return
        out.tables.append(table.model_copy(update={
            "value_set": value_set, "bounds": bounds, "all_tunable": all_tunable,
        }))

    def _grid_items(self, line: Tree[Token]) -> list[Tree[Token]]:
        """The cells of a grid line; `|` separators are layout only."""
        return [c for c in line.children if isinstance(c, Tree) and c.data == "cell"]

    def _grid(self, name: str, axes: list[str], grid: Tree[Token], span: Span
              ) -> ir.Table | None:
        lines = [c for c in grid.children if isinstance(c, Tree)]
        head = lines[0]
        if head.data != "grid_head":
            self.sink.error("table-header", "a table grid starts with its header, "
                            f"like '{axes[0]} \\ {axes[-1]} | ...'", self.span(head))
            return None
        head_names = [c for c in head.children if isinstance(c, Token) and c.type == "NAME"]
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
        col_cells = self._grid_items(head)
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
            if not body or not body[0].children or not _starts_with_pipe(body[0]):
                where = body[0] if body else head
                self.sink.error("table-header", "a 3-input grid needs a second header line "
                                "of sub-column labels starting with '|'", self.span(where))
                return None
            sub_cells = self._grid_items(body[0])
            # Each group repeats the sub-column labels: check duplicates group by group.
            subs = self._label_list(sub_cells, "sub-column header", unique=False)
            body = body[1:]
            if subs is None:
                return None
            n_groups = len(col_labels)
            if n_groups == 0 or len(subs) % n_groups:
                self.sink.error("table-shape", f"{len(subs)} sub-column labels do not split "
                                f"evenly under {n_groups} column groups", self.span(sub_cells[0]))
                return None
            per = len(subs) // n_groups
            sub_labels = subs[:per]
            if len(set(sub_labels)) != per:
                self.sink.error("duplicate", "a label appears twice under one column group",
                                self.span(sub_cells[0]))
                return None
            for g in range(1, n_groups):
                group = subs[g * per:(g + 1) * per]
                if group != sub_labels:
                    self.sink.error("table-header", f"sub-columns under group "
                                    f"'{col_labels[g]}' read {' '.join(group)}; every group "
                                    f"must repeat {' '.join(sub_labels)}",
                                    self.span(sub_cells[g * per]))
                    ok = False
            labels[layout[2]] = sub_labels
            spans[layout[2]] = [self.span(c.children[0]) for c in sub_cells[:per]]
        labels[col_axis] = col_labels
        spans[col_axis] = [self.span(c.children[0]) for c in col_cells]
        n_cols = len(col_labels) * (len(sub_labels) if sub_labels else 1)
        row_labels: list[str] = []
        row_spans: list[Span] = []
        seen_rows: set[str] = set()
        cells: list[ir.Cell] = []
        for line in body:
            if line.data == "grid_head":
                self.sink.error("table-shape", "a second header inside the grid",
                                self.span(line))
                ok = False
                continue
            items = self._grid_items(line)
            if not items:
                continue
            row_tok = items[0].children[0]
            assert isinstance(row_tok, Token)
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
                                f"the header has {plural(n_cols, 'column')}", self.span(line))
                ok = False
                continue
            if len(cells) + n_cols > MAX_GRID_CELLS:
                self.sink.error("table-shape", "the grid is too large", self.span(line))
                return None
            for j, cell_node in enumerate(values):
                placed = {row_axis: row}
                if sub_labels:
                    placed[col_axis] = col_labels[j // len(sub_labels)]
                    placed[layout[2]] = sub_labels[j % len(sub_labels)]
                else:
                    placed[col_axis] = col_labels[j]
                key = tuple(placed[a] for a in axes)
                cells.append(self._cell(cell_node, key))
        labels[row_axis] = row_labels
        spans[row_axis] = row_spans
        if not ok:
            return None
        return ir.Table(name=name, axes=axes, layout=layout, labels=labels, cells=cells,
                        label_spans=spans, span=span)

    def _grid_1d(self, name: str, axis: str, head: Tree[Token], col_cells: list[Tree[Token]],
                 body: list[Tree[Token]], span: Span) -> ir.Table | None:
        """One-input grid: `x \\ out | A B C` then one row `out | v v v`."""
        col_labels = self._label_list(col_cells, "column header")
        if col_labels is None:
            return None
        if len(body) != 1:
            self.sink.error("table-shape", "a one-input grid has exactly one row of values",
                            self.span(head))
            return None
        items = self._grid_items(body[0])[1:]
        if len(items) != len(col_labels):
            self.sink.error("table-shape", f"the row has {plural(len(items), 'cell')}; the "
                            f"header has {plural(len(col_labels), 'column')}", self.span(body[0]))
            return None
        cells = [self._cell(c, (lab,)) for c, lab in zip(items, col_labels, strict=True)]
        return ir.Table(name=name, axes=[axis], layout=(axis,), labels={axis: col_labels},
                        label_spans={axis: [self.span(c.children[0]) for c in col_cells]},
                        cells=cells, span=span)

    def _label_list(self, cells: list[Tree[Token]], what: str, unique: bool = True
                    ) -> list[str] | None:
        labels: list[str] = []
        seen: set[str] = set()  # a set: a header of 10^5 labels must not take minutes
        for c in cells:
            tok = c.children[0]
            assert isinstance(tok, Token)
            if tok.type != "NAME" or (len(c.children) > 1 and c.children[1] is not None):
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

    def _cell(self, node: Tree[Token], key: tuple[str, ...]) -> ir.Cell:
        tok = node.children[0]
        assert isinstance(tok, Token)
        tunable = len(node.children) > 1 and node.children[1] is not None
        span = self.span(node)
        if tok.type == "EMPTY_CELL":
            return ir.Cell(key=key, tunable=False, span=span)
        if tok.type == "SIGNED_NUMBER":
            num = ir.Num(value=float(tok), text=str(tok), span=self.span(tok))
            if not math.isfinite(num.value):
                self.not_finite(str(tok), self.span(tok))
            return ir.Cell(key=key, value=num, tunable=tunable, span=span)
        return ir.Cell(key=key, label=str(tok), tunable=tunable, span=span)

    # ---- controllers ------------------------------------------------------------------------
    def _ports(self, node: Tree[Token]) -> list[ir.Port]:
        ports = []
        for p in node.children:
            assert isinstance(p, Tree)
            name_tok, var_tok = p.children
            name = str(name_tok)
            var = str(var_tok) if var_tok is not None else name
            ports.append(ir.Port(name=name, var=var, span=self.span(p)))
        return ports

    def _controller_decl(self, node: Tree[Token], out: FileDecls) -> None:
        name_tok, ins, outs, *items = node.children
        assert isinstance(ins, Tree) and isinstance(outs, Tree)
        fields: dict[str, Any] = {}
        inputs = self._ports(ins)
        outputs = self._ports(outs)
        defaults: dict[str, ir.Num] = {}
        tables: list[ir.TableUse] = []
        blocks: list[ir.RuleBlock] = []
        simple = {
            "ctrl_kind": ("kind", {"sugeno", "mamdani"}),
            "ctrl_and": ("and_op", set(TNorm.spellings())),
            "ctrl_or": ("or_op", set(SNorm.spellings())),
            "ctrl_implication": ("implication", set(Implication.spellings())),
            "ctrl_aggregation": ("aggregation", set(Aggregation.spellings())),
            "ctrl_defuzzify": ("defuzzify", set(Defuzzifier.spellings())),
            "ctrl_nan": ("nan policy", set(ir.NAN_POLICIES)),  # the field nan_policy
        }
        seen_setting: dict[str, Span] = {}
        input_names = {p.name for p in inputs}
        for item in items:
            if not isinstance(item, Tree):
                continue
            if item.data in simple:
                key, allowed = simple[item.data]
                value = str(item.children[0])
                vspan = self.span(item.children[0])
                if key in seen_setting:
                    self.sink.error("duplicate", f"'{key.removesuffix('_op')}' is set twice",
                                    self.span(item),
                                    f"first set at line {seen_setting[key].line}")
                seen_setting[key] = self.span(item)
                if value not in allowed:
                    from .diagnostics import did_you_mean

                    self.sink.error("operator", f"unknown {key.removesuffix('_op')} '{value}'",
                                    vspan, did_you_mean(value, allowed)
                                    or f"expected one of {', '.join(sorted(allowed))}")
                    continue
                if key == "nan policy":  # None is the default, error: dumps stay as they were
                    fields["nan_policy"] = None if value == "error" else value
                    continue
                fields[key] = value
            elif item.data == "ctrl_default":
                for d in item.children:
                    assert isinstance(d, Tree)
                    out_tok, value_node = d.children
                    num = (self.slot_value(value_node) if isinstance(value_node, Tree) else
                           ir.Num(value=math.nan, text="nan", span=self.span(value_node)))
                    targets = [str(out_tok)] if out_tok is not None else [p.name for p in outputs]
                    for t in targets:
                        defaults[t] = num
                    if out_tok is not None and str(out_tok) not in {p.name for p in outputs}:
                        self.sink.error("undefined", f"'{out_tok}' is not an output of "
                                        f"controller '{name_tok}'", self.span(out_tok))
            elif item.data == "table_use":
                tables.append(self._table_use(item))
            elif item.data == "rule_block":
                blocks.append(self._rule_block(item, input_names))
        out.controllers.append(ir.Controller(
            name=str(name_tok), inputs=inputs, outputs=outputs, defaults=defaults,
            tables=tables, rule_blocks=blocks, span=self.span(name_tok), **fields,
        ))

    def _table_use(self, node: Tree[Token]) -> ir.TableUse:
        toks = [c for c in node.children if isinstance(c, Token)]
        out_tok = toks[0]
        copy = len(toks) > 1 and toks[1].type == "COPY"
        rest = toks[2:] if copy else toks[1:]
        table_tok, *bind_toks = rest
        return ir.TableUse(output=str(out_tok), table=str(table_tok),
                           bindings=[str(b) for b in bind_toks], copy_=copy,
                           span=self.span(node))

    def _rule_block(self, node: Tree[Token], inputs: set[str]) -> ir.RuleBlock:
        value_set = None
        rules = []
        for child in node.children:
            if isinstance(child, Tree) and child.data == "value_type":
                value_set = str(child.children[0])
            elif isinstance(child, Tree) and child.data == "rule":
                rules.append(self._rule(child, inputs))
        return ir.RuleBlock(value_set=value_set, rules=rules, span=self.span(node))

    def _rule(self, node: Tree[Token], inputs: set[str]) -> ir.Rule:
        cond_node, *rest = node.children
        cond = self._condition(cond_node)
        consequents = []
        weight = None
        for child in rest:
            if not isinstance(child, Tree):
                continue
            if child.data == "rule_weight":
                weight = self.slot_value(child.children[0])
                if not 0 <= weight.value <= 1:
                    self.sink.error("weight", f"a rule weight lies in [0, 1] "
                                    f"(got {weight.value:g})", weight.span)
                b = weight.tunable
                if b is not None and not 0 <= b.lo < b.hi <= 1:
                    # a tuner must not reach a weight outside [0, 1] either
                    self.sink.error("weight", f"a tunable rule weight's bounds lie in [0, 1] "
                                    f"(got [{b.lo:g}, {b.hi:g}])", b.span)
            elif child.data == "conseq_term":
                out_tok, term_tok = child.children
                consequents.append(ir.Consequent(output=str(out_tok), term=str(term_tok),
                                                 span=self.span(child)))
            elif child.data == "conseq_value":
                consequents.append(self._conseq_value(child, inputs))
        return ir.Rule(condition=cond, consequents=consequents, weight=weight,
                       span=self.span(node))

    def _conseq_value(self, node: Tree[Token], inputs: set[str]) -> ir.Consequent:
        out_tok, slot = node.children
        assert isinstance(slot, Tree)
        expr = slot.children[0]
        span = self.span(node)
        if isinstance(expr, Tree) and expr.data == "ref" and str(expr.children[0]) not in (
            inputs | set(BUILTIN_CONSTANTS)
        ):
            if slot.children[1] is not None:
                self.sink.error("tunable", "mark the constant itself tunable, or write a "
                                "number here", self.span(slot))
            return ir.Consequent(output=str(out_tok), label=str(expr.children[0]), span=span)
        assert isinstance(expr, Tree)
        if not _mentions(expr, inputs):
            return ir.Consequent(output=str(out_tok), value=self.slot_value(slot), span=span)
        try:
            coeffs, const = self._linear(expr, inputs)
        except NotConstant as exc:
            self.sink.error("linear", str(exc), exc.span)
            return ir.Consequent(output=str(out_tok), value=ir.Num(value=math.nan), span=span)
        espan = self.span(expr)
        return ir.Consequent(
            output=str(out_tok),
            value=ir.Num(value=const, span=espan),
            linear={k: ir.Num(value=v, span=espan) for k, v in coeffs.items()},
            span=span,
        )

    def _linear(self, node: Tree[Token], inputs: set[str]) -> tuple[dict[str, float], float]:
        """A first-order consequent as (coefficient per input, constant)."""
        kind = node.data
        kids = [c for c in node.children if isinstance(c, Tree)]
        if kind == "ref" and str(node.children[0]) in inputs:
            return {str(node.children[0]): 1.0}, 0.0
        if not _mentions(node, inputs):
            return {}, self.const_value(node)
        if kind == "neg":
            c, k = self._linear(kids[0], inputs)
            return {n: -v for n, v in c.items()}, -k
        if kind in ("add", "sub"):
            (ca, ka), (cb, kb) = self._linear(kids[0], inputs), self._linear(kids[1], inputs)
            sign = 1.0 if kind == "add" else -1.0
            merged = dict(ca)
            for n, v in cb.items():
                merged[n] = merged.get(n, 0.0) + sign * v
            return merged, ka + sign * kb
        if kind == "mul":
            a, b = kids
            if not _mentions(a, inputs):
                a, b = b, a
            if _mentions(b, inputs):
                raise NotConstant("a first-order Sugeno consequent must be linear in the "
                                  "inputs (a product of two inputs is not)", self.span(node))
            factor = self.const_value(b)
            c, k = self._linear(a, inputs)
            return {n: v * factor for n, v in c.items()}, k * factor
        if kind == "div" and not _mentions(kids[1], inputs):
            den = self.const_value(kids[1])
            if den == 0:
                raise NotConstant("division by zero", self.span(node))
            c, k = self._linear(kids[0], inputs)
            return {n: v / den for n, v in c.items()}, k / den
        raise NotConstant("a first-order Sugeno consequent must be linear in the inputs",
                          self.span(node))

    def _condition(self, node: Tree[Token] | Token | None) -> ir.Condition:
        assert isinstance(node, Tree)
        span = self.span(node)
        if node.data == "cond_is":
            toks = [c for c in node.children if isinstance(c, Token)]
            port_tok = toks[0]
            negated = any(t.type == "NOT" for t in toks[1:])
            term_tok = toks[-1]
            leaf = ir.Condition(op="is", port=str(port_tok), term=str(term_tok), span=span)
            return ir.Condition(op="not", args=[leaf], span=span) if negated else leaf
        if node.data == "cond_not":
            inner = next(c for c in node.children if isinstance(c, Tree))
            return ir.Condition(op="not", args=[self._condition(inner)], span=span)
        op = "and" if node.data == "cond_and" else "or"
        args: list[ir.Condition] = []
        for child in node.children:
            sub = self._condition(child)
            # Flatten a and b and c into one n-ary node.
            args.extend(sub.args if sub.op == op else [sub])
        return ir.Condition(op=op, args=args, span=span)

    # ---- systems ------------------------------------------------------------------------------
    def _sys_ports(self, node: Tree[Token]) -> list[ir.SysPort]:
        ports = []
        for p in node.children:
            assert isinstance(p, Tree)
            name_tok, rng, var_tok = p.children
            count = None
            if rng is not None:
                assert isinstance(rng, Tree)
                lo_tok, hi_tok = rng.children
                assert isinstance(lo_tok, Token) and isinstance(hi_tok, Token)
                count = self._index_range(lo_tok, hi_tok, self.span(rng))
            ports.append(ir.SysPort(name=str(name_tok), var=str(var_tok), count=count,
                                    span=self.span(p)))
        return ports

    def _system_decl(self, node: Tree[Token], out: FileDecls) -> None:
        name_tok, ins, outs, *items = node.children
        assert isinstance(ins, Tree) and isinstance(outs, Tree)
        instances: list[ir.Instance] = []
        consts: list[ir.SysConst] = []
        assigns: list[ir.Assign] = []
        total = 0  # controller instances, arrays counted element by element
        too_many = False
        for item in items:
            if not isinstance(item, Tree):
                continue
            span = self.span(item)
            if item.data == "sys_const":
                cname, slot = item.children
                consts.append(ir.SysConst(name=str(cname), value=self.slot_value(slot),
                                          span=self.span(cname)))
            elif item.data == "sys_assign":
                target, expr_node = item.children
                assert isinstance(expr_node, Tree)
                if expr_node.data == "call" and str(expr_node.children[0]) not in BUILTIN_FUNCTIONS:
                    total += 1
                    instances.append(ir.Instance(
                        name=str(target), controller=str(expr_node.children[0]),
                        args=self._call_args(expr_node), span=self.span(target)))
                else:
                    assigns.append(ir.Assign(name=str(target), expr=self.expr(expr_node),
                                             span=self.span(target)))
            elif item.data == "sys_instances":
                target, idx, expr_node, var, lo, hi = item.children
                assert isinstance(expr_node, Tree)
                if str(idx) != str(var):
                    self.sink.error("index", f"'{target}[{idx}]' is indexed by '{idx}' but "
                                    f"the loop variable is '{var}'", self.span(idx))
                if expr_node.data != "call" or str(expr_node.children[0]) in BUILTIN_FUNCTIONS:
                    self.sink.error("instance", "an indexed definition instantiates a "
                                    "controller: name[i] = controller(args) for i in a..b", span)
                    continue
                assert isinstance(lo, Token) and isinstance(hi, Token)
                ilo, ihi = self._index_range(lo, hi, span)
                if ihi - ilo + 1 <= MAX_INDEX_RANGE:  # a longer range is reported already
                    total += max(0, ihi - ilo + 1)
                if total > MAX_INSTANCES and not too_many:
                    too_many = True
                    self.sink.error("instance", f"system '{name_tok}' has more than "
                                    f"{MAX_INSTANCES:,} controller instances", span)
                instances.append(ir.Instance(
                    name=str(target), controller=str(expr_node.children[0]),
                    args=self._call_args(expr_node), index_var=str(var), lo=ilo, hi=ihi,
                    span=self.span(target)))
        out.systems.append(ir.System(
            name=str(name_tok), inputs=self._sys_ports(ins), outputs=self._sys_ports(outs),
            instances=instances, consts=consts, assigns=assigns, span=self.span(name_tok)))

    def _index_range(self, lo_tok: Token, hi_tok: Token, span: Span,
                     report_empty: bool = True) -> tuple[int, int]:
        """`lo..hi` of at most MAX_INDEX_RANGE indices (each error reported here)."""
        bounds = []
        for tok in (lo_tok, hi_tok):
            text = str(tok).lstrip("0") or "0"
            if len(text) > MAX_INDEX_DIGITS:  # int() refuses more than 4300 digits anyway
                self.sink.error("index", f"the index {tok} is too large",
                                self.span(tok))
                return 0, 10**MAX_INDEX_DIGITS  # stands in for the range: no cascade
            bounds.append(int(text))
        lo, hi = bounds
        if lo > hi:
            if report_empty:  # a sum's empty range is reported by the graph check
                self.sink.error("index", f"index range {lo}..{hi} is empty", span)
        elif hi - lo + 1 > MAX_INDEX_RANGE:
            self.sink.error("index", f"the range {lo}..{hi} has {hi - lo + 1:,} indices; "
                            f"at most {MAX_INDEX_RANGE:,} are allowed", span)
        return lo, hi

    def _call_args(self, call: Tree[Token]) -> list[ir.Expr]:
        args_node = call.children[1]
        if args_node is None:
            return []
        assert isinstance(args_node, Tree)
        if args_node.data == "generator":
            self.sink.error("instance", "a controller takes a list of arguments, not a "
                            "generator", self.span(args_node))
            return []
        return [self.expr(a) for a in args_node.children]

    def expr(self, node: Tree[Token] | Token) -> ir.Expr:
        """A system expression."""
        assert isinstance(node, Tree)
        span = self.span(node)
        kind = node.data
        kids = node.children
        if kind == "number":
            value = float(str(kids[0]))
            if not math.isfinite(value):
                self.not_finite(str(kids[0]), span)
            return ir.Expr(op="num", num=ir.Num(value=value, text=str(kids[0]), span=span),
                           span=span)
        if kind == "ref":
            name = str(kids[0])
            if name in BUILTIN_CONSTANTS:
                return ir.Expr(op="num", num=ir.Num(value=BUILTIN_CONSTANTS[name], span=span),
                               span=span)
            return ir.Expr(op="ref", name=name, span=span)
        if kind == "attr":
            return ir.Expr(op="attr", name=str(kids[1]), args=[self.expr(kids[0])],
                           span=span)
        if kind == "index":
            return ir.Expr(op="index", args=[self.expr(kids[0]), self.expr(kids[1])],
                           span=span)
        if kind == "neg":
            return ir.Expr(op="neg", args=[self.expr(kids[0])], span=span)
        ops = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "^"}
        if kind in ops:
            return ir.Expr(op=ops[kind], args=[self.expr(k) for k in kids], span=span)
        if kind == "call":
            fname = str(kids[0])
            args_node = kids[1]
            if isinstance(args_node, Tree) and args_node.data == "generator":
                body, var, lo, hi = args_node.children
                if fname != "sum":
                    self.sink.error("call", f"only sum(... for i in a..b) takes a generator, "
                                    f"not {fname}", span)
                assert isinstance(lo, Token) and isinstance(hi, Token)
                ilo, ihi = self._index_range(lo, hi, span, report_empty=False)
                return ir.Expr(op="sum", name=str(var), args=[self.expr(body)],
                               lo=ilo, hi=ihi, span=span)
            assert args_node is None or isinstance(args_node, Tree)
            args = [] if args_node is None else [self.expr(a) for a in args_node.children]
            return ir.Expr(op="call", name=fname, args=args, span=span)
        self.sink.error("syntax", "unsupported expression", span)  # pragma: no cover
        return ir.Expr(op="num", num=ir.Num(value=math.nan), span=span)


def _not_finite_message(text: str) -> str:
    what = f"the number {text}" if text else "the value"
    return f"{what} is not finite: a number lies within ±{sys.float_info.max:.3g}"


def _starts_with_pipe(line: Tree[Token]) -> bool:
    first = line.children[0]
    return isinstance(first, Token) and first.type == "PIPE"


def _mentions(node: Tree[Token] | Token, names: set[str]) -> bool:
    if isinstance(node, Token):
        return False
    if node.data == "ref":
        return str(node.children[0]) in names
    return any(_mentions(c, names) for c in node.children if c is not None)
