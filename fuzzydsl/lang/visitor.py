"""Walking IR trees by node class: `NodeVisitor.visit(node)` calls `visit_<ClassName>`.

As in jinja's `visitor.py`, a consumer of the IR is one class with one method per node
class it handles. The method is looked up along the node's class hierarchy, so
`visit_BinaryExpr` serves every arithmetic operator unless a visitor also defines, say,
`visit_PowExpr`. A node class with no method raises `MissingVisit` naming both classes;
`tests/test_visitors.py` walks an instance of every node class in `visits` through every
visitor, so a new node class without its methods fails a test, not a user.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, ClassVar, Generic, TypeVar

from .ir import Node

R = TypeVar("R")


class MissingVisit(NotImplementedError):
    """A visitor met a node class it has no method for (a bug, never bad input)."""


class NodeVisitor(Generic[R]):
    """Base of the IR visitors; `visits` lists the node classes a subclass must handle."""

    visits: ClassVar[tuple[type[Node], ...]] = ()

    def visit(self, node: Node, *args: Any, **kwargs: Any) -> R:
        """What the visitor's method for `node`'s class gives back."""
        result: R = self.method_for(node)(node, *args, **kwargs)
        return result

    def method_for(self, node: Node) -> Callable[..., Any]:
        """The bound `visit_<Class>` method for `node` (its class's, else a base class's)."""
        method: Callable[..., Any] = getattr(self, self.method_name(type(node)))
        return method

    @classmethod
    @functools.cache  # (visitor class, node class) -> name: looked up once per pair
    def method_name(cls, node_class: type[Node]) -> str:
        """The name of the method that visits `node_class`; MissingVisit when there is none."""
        for base in node_class.__mro__:
            if base is Node:
                break
            name = f"visit_{base.__name__}"
            if hasattr(cls, name):
                return name
        raise MissingVisit(f"{cls.__name__} has no visit_{node_class.__name__} method "
                           "(an IR node class it does not handle)")
