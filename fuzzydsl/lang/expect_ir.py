"""The IR of `expect` statements: what a model says it does (docs/language.md, "Expectations").

Lowered by `lowering.expect`, resolved by `checks.expectations`, evaluated by `expectations`.
Like every IR node, spans are kept out of equality. `ir.Model` holds these nodes, so this
module does not import `ir`: its base class mirrors `ir.Node`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from .diagnostics import Span
from .node import MeaningNode


class Node(MeaningNode):
    """Base of the expectation nodes: frozen, spans excluded from dumps and equality."""


BinaryOp = Literal["+", "-", "*", "/", "^"]
CompareOp = Literal["=", "<=", "<", ">=", ">"]
# What a run clause may compare, per scenario (the columns of `fuzzydsl run`).
RUN_METRICS = ("J", "shortest", "clearance", "time", "paper_before", "paper_after")
# The functions an expectation's expression may call besides the target's outputs.
EXPECT_FUNCTIONS = {"abs": (1, 1), "min": (2, None), "max": (2, None)}
# Used where no `within` is written: an equality or a bound holds up to rounding.
DEFAULT_TOLERANCE = 1e-9


class ExpectExpr(Node):
    """An arithmetic expression of an expectation: numbers, names, calls, + - * / ^."""

    op: Literal["num", "ref", "call", "neg", "+", "-", "*", "/", "^"]
    value: float | None = None
    text: str = Field(default="", exclude=True, repr=False)  # a number as written
    name: str | None = None  # ref: an input or output; call: an output or a function
    args: list[ExpectExpr] = Field(default_factory=list)

    def refs(self) -> list[ExpectExpr]:
        """Every `ref` and `call` node, outermost first."""
        found = [self] if self.op in ("ref", "call") else []
        for a in self.args:
            found.extend(a.refs())
        return found

    def source(self, within: int = 0) -> str:
        """The expression as .fz text (for messages), parenthesised only where needed."""
        if self.op == "num":
            return self.text or f"{self.value:g}"
        if self.op == "ref":
            return self.name or ""
        if self.op == "call":
            return f"{self.name}({', '.join(a.source() for a in self.args)})"
        if self.op == "neg":
            return f"-{self.args[0].source(3)}"
        prec = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 4}[self.op]
        left = self.args[0].source(prec + (self.op == "^"))
        right = self.args[1].source(prec + (self.op != "^"))
        text = f"{left} {self.op} {right}" if prec < 4 else f"{left}^{right}"
        return f"({text})" if prec < within else text


class Comparison(Node):
    """`a op b op c ...`: every neighbouring pair must hold (`within` loosens = and <=)."""

    ops: list[CompareOp]
    terms: list[ExpectExpr]
    within: ExpectExpr | None = None

    def source(self) -> str:
        text = self.terms[0].source()
        for op, term in zip(self.ops, self.terms[1:], strict=True):
            text += f" {op} {term.source()}"
        return text + (f" within {self.within.source()}" if self.within else "")


class PointArg(Node):
    port: str
    value: ExpectExpr


class PointValue(Node):
    output: str
    value: ExpectExpr
    within: ExpectExpr | None = None


class PointExpectation(Node):
    """`expect k(x = 1, y = 2) -> out = 3 within 0.1, ...`."""

    kind: Literal["point"] = "point"
    target: str
    target_span: Span | None = Field(default=None, exclude=True, repr=False)
    args: list[PointArg]
    values: list[PointValue]


class PropertyExpectation(Node):
    """`expect k: comparison`, over the target's whole input space."""

    kind: Literal["property"] = "property"
    target: str
    target_span: Span | None = Field(default=None, exclude=True, repr=False)
    comparison: Comparison


class MonotoneExpectation(Node):
    """`expect k: out increasing in x` (or decreasing): never against it, within rounding."""

    kind: Literal["monotone"] = "monotone"
    target: str
    target_span: Span | None = Field(default=None, exclude=True, repr=False)
    output: str
    output_span: Span | None = Field(default=None, exclude=True, repr=False)
    direction: Literal["increasing", "decreasing"]
    input: str
    input_span: Span | None = Field(default=None, exclude=True, repr=False)


class RunOutcome(Node):
    """`reached all`, `collided none`, ...: a count of scenarios."""

    what: Literal["reached", "collided"]
    quantifier: Literal["all", "none"]


class RunExpectation(Node):
    """`expect run "file.yaml": clause, ...`: the model's main declaration in closed loop."""

    kind: Literal["run"] = "run"
    path: str
    path_span: Span | None = Field(default=None, exclude=True, repr=False)
    clauses: list[RunOutcome | Comparison]


Expectation = PointExpectation | PropertyExpectation | MonotoneExpectation | RunExpectation
TARGETED = (PointExpectation, PropertyExpectation, MonotoneExpectation)
