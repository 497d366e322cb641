"""What every declaration's lowering shares: spans, numbers, units and the rules for them.

Each declaration kind has its own lark `Transformer` (one module each, as `checks/` has a
module per check), built on `Lowering` here. A transformer works bottom-up, so the rules
whose lowering reports errors only when their declaration decides it (a duplicate
constant's value is never evaluated, nor the parameters of an unknown shape) are turned
into small records (`Slot`) and evaluated by the declaration, in source order.
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass, field
from typing import Any

from lark import Token, Transformer, Tree, v_args
from lark.tree import Meta

from .. import ir
from ..diagnostics import DiagnosticSink, Span, did_you_mean
from ..expect_ir import Expectation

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

Node = Tree[Token] | Token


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
    expectations: list[Expectation] = field(default_factory=list)
    constraints: list[ir.Constraint] = field(default_factory=list)


class NotConstant(Exception):
    """An expression that should be a number refers to something else."""

    def __init__(self, message: str, span: Span) -> None:
        super().__init__(message)
        self.span = span


@dataclass(frozen=True)
class Slot:
    """`expr` or `expr tunable [lo, hi]`, not yet evaluated (see the module docstring)."""

    expr: Node
    bounds: Tree[Token] | None  # the `[lo, hi]` after `tunable`
    meta: Meta


@dataclass(frozen=True)
class ValueType:
    """`: NAME` after a table or `rules`: the constant set (or output) its labels name."""

    name: str


# The grammar's expression rules: no transformer gives them a method of their own.
EXPRESSION_RULES = ("number", "ref", "attr", "index", "call", "args", "generator", "neg",
                    "add", "sub", "mul", "div", "pow")


@functools.cache
def _rule_methods(cls: type) -> tuple[str, ...]:
    """The rule methods of a transformer class (those lark's `v_args` wrapped)."""
    return tuple(name for name in dir(cls) if not name.startswith("_")
                 and type(getattr(cls, name, None)).__name__ == "_VArgsWrapper")


@v_args(inline=True, meta=True)
class Syntax(Transformer[Token, Any]):
    """Names the children of the rules several declarations share, evaluating nothing
    (`fmt` reads the same records as lowering)."""

    def __init__(self) -> None:
        super().__init__(visit_tokens=False)
        # lark looks a rule's method up on every node, and each lookup of a `v_args` method
        # builds a new wrapper: bound once here, lowering takes a third less time.
        for name in _rule_methods(type(self)):
            self.__dict__[name] = getattr(self, name)
        keep = self._keep
        for name in EXPRESSION_RULES:
            self.__dict__.setdefault(name, keep)

    @v_args(tree=True)
    def _keep(self, tree: Tree[Token]) -> Tree[Token]:
        """An expression stays a tree (its meaning depends on where it stands)."""
        return tree

    def slot_value(self, meta: Meta, expr: Node, tunable: Tree[Token] | None) -> Slot:
        return Slot(expr, tunable, meta)

    def tunable(self, meta: Meta, bounds: Tree[Token]) -> Tree[Token]:
        return bounds

    def value_type(self, meta: Meta, name: Token) -> ValueType:
        return ValueType(str(name))


class Lowered:
    """Spans and numbers for a transformer that has `path` and `sink`.

    A plain class on purpose: lark's `v_args` on a transformer class wraps each public
    method of that class, and a wrapped method costs a new wrapper on every call.
    """

    path: str
    sink: DiagnosticSink

    # ---- spans ----------------------------------------------------------------------------
    def span(self, node: Node | Meta) -> Span:
        if isinstance(node, Token):
            return Span(
                file=self.path, line=node.line or 1, column=node.column or 1,
                end_line=node.end_line or node.line or 1,
                end_column=node.end_column or (node.column or 1) + 1,
                start=node.start_pos or 0, end=node.end_pos or (node.start_pos or 0) + 1,
            )
        meta = node.meta if isinstance(node, Tree) else node
        if getattr(meta, "empty", True):
            return Span.point(self.path)
        return Span(
            file=self.path, line=meta.line, column=meta.column, end_line=meta.end_line,
            end_column=meta.end_column, start=meta.start_pos, end=meta.end_pos,
        )

    # ---- numbers ------------------------------------------------------------------------
    def const_value(self, node: Node) -> float:
        """Evaluate a constant expression: numbers, pi, e and + - * / ^."""
        if isinstance(node, Token):
            raise NotConstant(f"expected a number, found '{node}'", self.span(node))
        kind = node.data
        kids = node.children
        if kind == "number":
            value = float(str(kids[0]))
            if not math.isfinite(value):  # even where the expression would be (pi / 1e999)
                raise NotConstant(not_finite_message(str(kids[0])), self.span(node))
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

    def num(self, node: Node) -> ir.Num:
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
            self.not_finite(number_text(node), span)
        return ir.Num(value=value, text=number_text(node), span=span)

    def not_finite(self, text: str, span: Span) -> None:
        """Report a number that overflowed to infinity (`1e999`, `1e200 * 1e200`)."""
        self.sink.error("not-a-number", not_finite_message(text), span)

    def value(self, slot: Slot) -> ir.Num:
        """A slot's number, with its bounds when it is tunable."""
        base = self.num(slot.expr)
        if slot.bounds is None:
            return base
        bounds = self.bounds(slot.bounds)
        return ir.Num(value=base.value, text=base.text, tunable=bounds, span=base.span)

    def bounds(self, node: Tree[Token]) -> ir.Bounds:
        """`[lo, hi]`, reported unless lo < hi."""
        lo_expr, hi_expr = node.children
        lo, hi = self.num(lo_expr), self.num(hi_expr)
        span = self.span(node)
        if lo.value >= hi.value:
            self.sink.error("bounds", f"bounds need lo < hi (got [{lo.value:g}, {hi.value:g}])",
                            span)
        return ir.Bounds(lo=lo.value, hi=hi.value, span=span)

    def indices(self, lo_tok: Token, hi_tok: Token, span: Span,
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



@v_args(inline=True, meta=True)
class Lowering(Syntax, Lowered):
    """Base of the declaration transformers: one instance lowers one declaration into `out`.

    Expression rules have no method here, so expressions stay parse trees: what they mean
    (a constant, a system signal, a first-order consequent) depends on where they stand.
    """

    def __init__(self, path: str, sink: DiagnosticSink, out: FileDecls) -> None:
        super().__init__()
        self.path = path
        self.sink = sink
        self.out = out

    # ---- rules shared by several declarations ----------------------------------------------
    def unit(self, meta: Meta, *names: Token) -> str | None:
        """A unit, checked: None for `none`."""
        text = "/".join(str(t) for t in names)
        if text not in KNOWN_UNITS:
            self.sink.error("unit", f"unknown unit '{text}'", self.span(meta),
                            did_you_mean(text, KNOWN_UNITS)
                            or f"known units: {', '.join(sorted(KNOWN_UNITS))}")
            return text
        return None if text == "none" else text


def not_finite_message(text: str) -> str:
    what = f"the number {text}" if text else "the value"
    return f"{what} is not finite: a number lies within ±{sys.float_info.max:.3g}"


def number_text(node: Node) -> str:
    """How a plain number was written (tune splices keep it); "" for an expression."""
    if isinstance(node, Token):
        return str(node)
    if node.data == "number":
        return str(node.children[0])
    return ""
