"""Canonical text of an `expect` statement (for `fmt`), from its parse tree.

`fmt` passes its own expression printer in, so expressions read the same everywhere.
"""

from __future__ import annotations

from collections.abc import Callable

from lark import Token, Tree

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


def expect_text(node: Node, expr_text: ExprText) -> str:
    """`expect ...` on one line, spaced like the rest of fmt's output."""
    body = next(c for c in node.children if isinstance(c, Tree))
    kids = body.children
    if body.data == "expect_point":
        args = [f"{a.children[0]} = {expr_text(a.children[1])}"
                for a in kids[1:] if isinstance(a, Tree) and a.data == "expect_arg"]
        values = [f"{v.children[0]} = {expr_text(v.children[1])}"
                  f"{_within(v.children[2], expr_text)}"
                  for v in kids[1:] if isinstance(v, Tree) and v.data == "expect_value"]
        return f"expect {kids[0]}({', '.join(args)}) -> {', '.join(values)}"
    if body.data == "expect_property":
        target, prop = kids
        assert isinstance(prop, Tree)
        if prop.data == "expect_compare":
            return f"expect {target}: {_compare(prop, expr_text)}"
        output, direction, input_ = prop.children
        return f"expect {target}: {output} {direction} in {input_}"
    clauses = []
    for clause in kids[2:]:
        assert isinstance(clause, Tree)
        if clause.data == "run_outcome":
            clauses.append(" ".join(str(t) for t in clause.children))
        else:
            clauses.append(_compare(clause, expr_text))
    return f"expect run {kids[1]}: {', '.join(clauses)}"
