"""Canonical text of an `expect` statement (for `fmt`), from its parse tree.

`fmt` passes its own expression printer in, so expressions read the same everywhere.
"""

from __future__ import annotations

from collections.abc import Callable

from lark import Token, Tree, v_args
from lark.visitors import Interpreter

from ..lang.lowering.expect import COMPARE

Node = Tree[Token]
ExprText = Callable[[Node | Token], str]


def _within(node: Node | Token | None, expr_text: ExprText) -> str:
    return f" within {expr_text(node.children[1])}" if isinstance(node, Tree) else ""


def _compare(node: Node, expr_text: ExprText) -> str:
    parts: list[str] = []
    within = ""
    for child in node.children:
        if isinstance(child, Tree) and child.data in COMPARE:
            parts.append(COMPARE[child.data])
        elif isinstance(child, Tree) and child.data == "expect_within":
            within = _within(child, expr_text)
        elif child is not None:
            parts.append(expr_text(child))
    return " ".join(parts) + within


@v_args(inline=True)
class ExpectPhrases(Interpreter[Token, str]):
    """The text of each `expect` rule, a method per rule with its children named (as
    fmt's `Phrases`); `visit(statement)`."""

    def __init__(self, expr_text: ExprText) -> None:
        self.expr_text = expr_text

    def expect_stmt(self, _expect: Token, body: Node) -> str:
        return f"expect {self.visit(body)}"

    def expect_point(self, controller: Token, *parts: Node | None) -> str:
        args = [self.visit(a) for a in parts if isinstance(a, Tree) and a.data == "expect_arg"]
        values = [self.visit(v) for v in parts
                  if isinstance(v, Tree) and v.data == "expect_value"]
        return f"{controller}({', '.join(args)}) -> {', '.join(values)}"

    def expect_arg(self, name: Token, value: Node | Token) -> str:
        return f"{name} = {self.expr_text(value)}"

    def expect_value(self, name: Token, value: Node | Token, within: Node | None) -> str:
        return f"{name} = {self.expr_text(value)}{_within(within, self.expr_text)}"

    def expect_property(self, target: Token, prop: Node) -> str:
        if prop.data == "expect_compare":
            return f"{target}: {_compare(prop, self.expr_text)}"
        return f"{target}: {self.visit(prop)}"

    def expect_monotone(self, output: Token, direction: Token, input_: Token) -> str:
        return f"{output} {direction} in {input_}"

    def expect_run(self, _run: Token, scenarios: Token, *clauses: Node) -> str:
        texts = [" ".join(str(t) for t in c.children) if c.data == "run_outcome"
                 else _compare(c, self.expr_text) for c in clauses]
        return f"run {scenarios}: {', '.join(texts)}"


def expect_text(node: Node, expr_text: ExprText) -> str:
    """`expect ...` on one line, spaced like the rest of fmt's output."""
    return ExpectPhrases(expr_text).visit(node)
