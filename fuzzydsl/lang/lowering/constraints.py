"""Tree to IR for the tuning constraints: `tie`, `monotone` and `ordered` statements.

What one statement can check on its own is checked here (its direction words, that every
side of a tie names the same axes); what needs the model (the tables, their shapes, the
slots and their starting values) is checked by `fuzzydsl.lang.constraints`.
"""

from __future__ import annotations

from collections.abc import Callable

from lark import Token, Tree

from .. import ir
from ..diagnostics import DiagnosticSink, Span, did_you_mean
from .base import Lowering

SpanOf = Callable[[Tree[Token] | Token], Span]

# The grammar rules (fz.lark) this module lowers: top-level items, one IR node each.
CONSTRAINT_RULES = frozenset({"tie_decl", "monotone_decl", "ordered_decl"})


def lower_constraint(node: Tree[Token], span: SpanOf, sink: DiagnosticSink
                     ) -> ir.Constraint | None:
    """The IR of one constraint statement; None (with the errors in `sink`) if malformed."""
    if node.data == "tie_decl":
        return _tie(node, span, sink)
    if node.data == "ordered_decl":
        return ir.Ordered(variable=str(node.children[1]), span=span(node))
    return _monotone(node, span, sink)


def _tie(node: Tree[Token], span: SpanOf, sink: DiagnosticSink) -> ir.Tie | None:
    sides = [c for c in node.children if isinstance(c, Tree)]
    kinds = {s.data for s in sides}
    if len(kinds) > 1:
        sink.error("constraint", "a tie joins whole tables (`T(a, b)`) or single slots "
                   "(`speed.S`), not both", span(node))
        return None
    if kinds == {"tie_slot"}:
        return ir.Tie(sides=[_tie_slot(s, span) for s in sides], span=span(node))
    tables = [_tie_table(s, span) for s in sides]
    ok = True
    first = tables[0]
    for side in tables:
        seen: set[str] = set()
        for name, where in zip(side.axes, side.axis_spans, strict=True):
            if name in seen:
                sink.error("constraint", f"axis name '{name}' appears twice in "
                           f"{side.table}(...)", where)
                ok = False
            seen.add(name)
    for side in tables[1:]:
        unknown = [(n, w) for n, w in zip(side.axes, side.axis_spans, strict=True)
                   if n not in first.axes]
        for name, where in unknown:
            sink.error("constraint", f"{side.table}(...) names axis '{name}', which "
                       f"{first.table}(...) does not: every side of a tie names the "
                       "same axes", where, did_you_mean(name, first.axes))
        missing = [a for a in first.axes if a not in side.axes]
        if missing and not unknown:
            sink.error("constraint", f"{side.table}(...) does not name axis "
                       f"'{missing[0]}' of {first.table}(...): every side of a tie names "
                       "the same axes", side.span)
        ok = ok and not unknown and not missing
    return ir.Tie(sides=list(tables), span=span(node)) if ok else None


def _tie_table(node: Tree[Token], span: SpanOf) -> ir.TieTable:
    name = node.children[0]
    assert isinstance(name, Token)
    axes, reversed_, spans = [], [], []
    for axis in node.children[1:]:
        assert isinstance(axis, Tree)
        tok = axis.children[-1]
        assert isinstance(tok, Token)
        axes.append(str(tok))
        reversed_.append(axis.data == "axis_reversed")
        spans.append(span(axis))
    return ir.TieTable(table=str(name), axes=axes, reversed=reversed_, axis_spans=spans,
                       span=span(node))


def _tie_slot(node: Tree[Token], span: SpanOf) -> ir.TieSlot:
    path = node.children[0]
    assert isinstance(path, Tree)
    parts = [str(t) for t in path.children if isinstance(t, Token)]
    key = next((c for c in path.children if isinstance(c, Tree)), None)
    name = ".".join(parts)
    if key is not None:
        name += "[" + ",".join(str(t) for t in key.children) + "]"
    return ir.TieSlot(name=name, span=span(path))


def _monotone(node: Tree[Token], span: SpanOf, sink: DiagnosticSink) -> ir.Monotone | None:
    table = node.children[1]
    assert isinstance(table, Token)
    axes: list[ir.MonotoneAxis] = []
    ok = True
    for item in node.children[3:]:
        assert isinstance(item, Tree)
        axis, direction = (tok for tok in item.children if isinstance(tok, Token))
        if str(direction) not in ir.MONOTONE_DIRECTIONS:
            sink.error("constraint", f"unknown direction '{direction}' (give nondecreasing "
                       "or nonincreasing)", span(direction),
                       did_you_mean(str(direction), ir.MONOTONE_DIRECTIONS))
            ok = False
            continue
        if any(a.axis == str(axis) for a in axes):
            sink.error("constraint", f"axis '{axis}' is given twice", span(axis))
            ok = False
            continue
        axes.append(ir.MonotoneAxis(axis=str(axis), direction=str(direction),
                                    span=span(item)))
    if not ok:
        return None
    return ir.Monotone(table=str(table), axes=axes, span=span(node))


class ConstraintLowering(Lowering):
    """`tie`, `monotone` and `ordered` statements, in file order."""

    def transform(self, tree: Tree[Token]) -> None:
        constraint = lower_constraint(tree, self.span, self.sink)
        if constraint is not None:
            self.out.constraints.append(constraint)
