"""Tree to IR for `expect` statements: one `expect_stmt` subtree to one expectation node.

Checks what the statement can check on its own (the words of a run clause and of a
monotonicity, constant values where a number is wanted); names are resolved against the
whole model by `checks.expectations`.
"""

from __future__ import annotations

import math

from lark import Token, Tree

from .. import expect_ir as x
from ..diagnostics import DiagnosticSink, Span, did_you_mean
from .base import Lowering

CONSTANTS = {"pi": math.pi, "e": math.e}
BINARY = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "^"}
COMPARE = {"cmp_eq": "=", "cmp_le": "<=", "cmp_lt": "<", "cmp_ge": ">=", "cmp_gt": ">"}
OUTCOMES = ("reached", "collided")
QUANTIFIERS = ("all", "none")
DIRECTIONS = ("increasing", "decreasing")

Item = Tree[Token] | Token


def span_of(path: str, node: Item) -> Span:
    """The span of a token or subtree (lark's positions, 1-based lines and columns)."""
    if isinstance(node, Token):
        return Span(file=path, line=node.line or 1, column=node.column or 1,
                    end_line=node.end_line or node.line or 1,
                    end_column=node.end_column or (node.column or 1) + 1,
                    start=node.start_pos or 0, end=node.end_pos or (node.start_pos or 0) + 1)
    meta = node.meta
    if getattr(meta, "empty", True):
        return Span.point(path)
    return Span(file=path, line=meta.line, column=meta.column, end_line=meta.end_line,
                end_column=meta.end_column, start=meta.start_pos, end=meta.end_pos)


def constant(expr: x.ExpectExpr) -> float | None:
    """The value of an expression of numbers, pi and e; None when it names anything else."""
    if expr.op == "num":
        return expr.value
    if expr.op == "neg":
        inner = constant(expr.args[0])
        return None if inner is None else -inner
    if expr.op in ("ref", "call"):
        return None
    a, b = constant(expr.args[0]), constant(expr.args[1])
    if a is None or b is None:
        return None
    try:
        value = {"+": a + b, "-": a - b, "*": a * b}.get(expr.op)
        if value is None:
            value = a / b if expr.op == "/" else a ** b
    except (ZeroDivisionError, OverflowError):
        return math.nan
    return value if isinstance(value, float) else math.nan


class ExpectLowerer:
    """Lower one `expect_stmt` of the file `path`, reporting problems to `sink`."""

    def __init__(self, path: str, sink: DiagnosticSink) -> None:
        self.path = path
        self.sink = sink

    def span(self, node: Item) -> Span:
        return span_of(self.path, node)

    def statement(self, node: Tree[Token]) -> x.Expectation | None:
        body = next(c for c in node.children if isinstance(c, Tree))
        span = self.span(node)
        if body.data == "expect_point":
            return self.point(body, span)
        if body.data == "expect_property":
            return self.property(body, span)
        return self.run(body, span)

    # ---- expressions ----------------------------------------------------------------
    def expr(self, node: Item) -> x.ExpectExpr:
        span = self.span(node)
        if isinstance(node, Token):  # pragma: no cover - the grammar wraps every atom
            return x.ExpectExpr(op="ref", name=str(node), span=span)
        kind, kids = node.data, node.children
        if kind == "number":
            value = float(str(kids[0]))
            if not math.isfinite(value):
                self.sink.error("not-a-number", f"the number {kids[0]} is not finite", span)
            return x.ExpectExpr(op="num", value=value, text=str(kids[0]), span=span)
        if kind == "ref":
            name = str(kids[0])
            if name in CONSTANTS:
                return x.ExpectExpr(op="num", value=CONSTANTS[name], text=name, span=span)
            return x.ExpectExpr(op="ref", name=name, span=span)
        if kind == "neg":
            return x.ExpectExpr(op="neg", args=[self.expr(kids[0])], span=span)
        if kind in BINARY:
            return x.ExpectExpr(op=BINARY[kind], args=[self.expr(k) for k in kids if k is not None],
                                span=span)
        if kind == "call":
            args_node = kids[1]
            if isinstance(args_node, Tree) and args_node.data == "generator":
                self.sink.error("expect", "an expectation's call takes a list of arguments, "
                                "not a generator", self.span(args_node))
                return x.ExpectExpr(op="call", name=str(kids[0]), span=span)
            args = [self.expr(a) for a in args_node.children] \
                if isinstance(args_node, Tree) else []
            return x.ExpectExpr(op="call", name=str(kids[0]), args=args, span=span)
        self.sink.error("expect", "an expectation compares numbers, inputs and outputs "
                        "(no '.' or '[...]' here)", span)
        return x.ExpectExpr(op="num", value=math.nan, span=span)

    def number(self, node: Item, what: str) -> x.ExpectExpr:
        """An expression that must be a constant (a point's input, a tolerance)."""
        expr = self.expr(node)
        value = constant(expr)
        if value is None:
            self.sink.error("expect", f"{what} is a number (numbers, pi and e, + - * / ^)",
                            expr.span)
        elif not math.isfinite(value):
            self.sink.error("expect", f"{what} is not a finite number", expr.span)
        return expr

    def within(self, node: Item | None) -> x.ExpectExpr | None:
        if node is None:
            return None
        assert isinstance(node, Tree)
        tol = self.number(node.children[1], "a tolerance")
        value = constant(tol)
        if value is not None and value < 0:
            self.sink.error("expect", "a tolerance cannot be negative", tol.span)
        return tol

    def comparison(self, node: Tree[Token]) -> x.Comparison:
        terms: list[x.ExpectExpr] = []
        ops: list[x.CompareOp] = []
        within = None
        for child in node.children:
            if isinstance(child, Tree) and child.data in COMPARE:
                ops.append(COMPARE[child.data])  # type: ignore[arg-type]
            elif isinstance(child, Tree) and child.data == "expect_within":
                within = self.within(child)
            elif child is not None:
                terms.append(self.expr(child))
        return x.Comparison(ops=ops, terms=terms, within=within, span=self.span(node))

    # ---- the three forms -------------------------------------------------------------
    def point(self, node: Tree[Token], span: Span) -> x.PointExpectation:
        target = node.children[0]
        args: list[x.PointArg] = []
        values: list[x.PointValue] = []
        seen: dict[str, Span] = {}
        for child in node.children[1:]:
            if not isinstance(child, Tree):
                continue
            name_tok = child.children[0]
            name_span = self.span(name_tok)
            key = f"{child.data}:{name_tok}"
            if key in seen:
                what = "input" if child.data == "expect_arg" else "output"
                self.sink.error("expect", f"{what} '{name_tok}' is given twice", name_span,
                                f"first at column {seen[key].column}")
                continue
            seen[key] = name_span
            if child.data == "expect_arg":
                args.append(x.PointArg(port=str(name_tok),
                                       value=self.number(child.children[1], "an input's value"),
                                       span=name_span))
            else:
                values.append(x.PointValue(
                    output=str(name_tok), value=self.number(child.children[1],
                                                            "an expected output"),
                    within=self.within(child.children[2]), span=self.span(child)))
        return x.PointExpectation(target=str(target), target_span=self.span(target), args=args,
                                  values=values, span=span)

    def property(self, node: Tree[Token], span: Span) -> x.Expectation:
        target, body = node.children
        assert isinstance(body, Tree)
        if body.data == "expect_compare":
            return x.PropertyExpectation(target=str(target), target_span=self.span(target),
                                         comparison=self.comparison(body), span=span)
        output, direction, input_ = body.children
        assert isinstance(direction, Token)
        word = str(direction)
        if word not in DIRECTIONS:
            self.sink.error("expect", f"'{word}' is not a direction; write 'increasing' or "
                            "'decreasing'", self.span(direction),
                            did_you_mean(word, DIRECTIONS))
            word = DIRECTIONS[0]
        return x.MonotoneExpectation(
            target=str(target), target_span=self.span(target), output=str(output),
            output_span=self.span(output), direction=word,
            input=str(input_), input_span=self.span(input_), span=span)

    def run(self, node: Tree[Token], span: Span) -> x.RunExpectation:
        _run, path_tok, *clauses = node.children
        items: list[x.RunOutcome | x.Comparison] = []
        for clause in clauses:
            assert isinstance(clause, Tree)
            if clause.data == "expect_compare":
                items.append(self.comparison(clause))
                continue
            what, quantifier = (str(t) for t in clause.children)
            ok = True
            for word, allowed, tok in ((what, OUTCOMES, clause.children[0]),
                                       (quantifier, QUANTIFIERS, clause.children[1])):
                if word not in allowed:
                    self.sink.error("expect", f"'{word}' is not one of "
                                    f"{', '.join(allowed)} here", self.span(tok),
                                    did_you_mean(word, allowed)
                                    or "a run clause reads like 'reached all' or "
                                    "'collided none'")
                    ok = False
            if ok:
                items.append(x.RunOutcome(what=what, quantifier=quantifier,
                                          span=self.span(clause)))
        path = str(path_tok)[1:-1]
        return x.RunExpectation(path=path, path_span=self.span(path_tok), clauses=items,
                                span=span)


def lower_expectation(node: Tree[Token], path: str, sink: DiagnosticSink
                      ) -> x.Expectation | None:
    """The expectation an `expect_stmt` subtree of file `path` states."""
    return ExpectLowerer(path, sink).statement(node)


class ExpectLowering(Lowering):
    """`expect` statements: lowered by `ExpectLowerer` from the raw tree, in file order."""

    def transform(self, tree: Tree[Token]) -> None:
        expectation = lower_expectation(tree, self.path, self.sink)
        if expectation is not None:
            self.out.expectations.append(expectation)
