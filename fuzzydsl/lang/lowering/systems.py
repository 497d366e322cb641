"""`system NAME(inputs) -> (outputs) { constants, instances, signals }`: a controller graph."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lark import Token, Tree, v_args
from lark.tree import Meta

from .. import ir
from .base import BUILTIN_FUNCTIONS, MAX_INDEX_RANGE, MAX_INSTANCES, Slot, Syntax
from .expressions import ExprLowering


@dataclass(frozen=True)
class IndexRange:
    lo: Token
    hi: Token
    meta: Meta


@dataclass(frozen=True)
class SysPortSyntax:
    name: Token
    count: IndexRange | None
    var: Token
    meta: Meta


@dataclass(frozen=True)
class SysConst:
    name: Token
    slot: Slot


@dataclass(frozen=True)
class SysAssign:
    """`name = expr`: a signal, or a controller instance when expr calls a controller."""

    target: Token
    expr: Tree[Token]
    meta: Meta


@dataclass(frozen=True)
class SysInstances:
    """`name[idx] = controller(args) for var in lo..hi`."""

    target: Token
    index: Token
    expr: Tree[Token]
    var: Token
    lo: Token
    hi: Token
    meta: Meta


@v_args(inline=True, meta=True)
class SystemSyntax(Syntax):
    """Names the children of a system's rules (evaluating nothing)."""

    def index_range(self, meta: Meta, lo: Token, hi: Token) -> IndexRange:
        return IndexRange(lo, hi, meta)

    def sys_port(self, meta: Meta, name: Token, count: IndexRange | None, var: Token
                 ) -> SysPortSyntax:
        return SysPortSyntax(name, count, var, meta)

    def sys_port_list(self, meta: Meta, *ports: SysPortSyntax) -> list[SysPortSyntax]:
        return list(ports)

    def sys_const(self, meta: Meta, name: Token, slot: Slot) -> SysConst:
        return SysConst(name, slot)

    def sys_assign(self, meta: Meta, target: Token, expr: Tree[Token]) -> SysAssign:
        return SysAssign(target, expr, meta)

    def sys_instances(self, meta: Meta, target: Token, index: Token, expr: Tree[Token],
                      var: Token, lo: Token, hi: Token) -> SysInstances:
        return SysInstances(target, index, expr, var, lo, hi, meta)


@v_args(inline=True, meta=True)
class SystemLowering(SystemSyntax, ExprLowering):
    def system_decl(self, meta: Meta, name: Token, inputs: list[SysPortSyntax],
                    outputs: list[SysPortSyntax], *items: Any) -> None:
        instances: list[ir.Instance] = []
        consts: list[ir.SysConst] = []
        assigns: list[ir.Assign] = []
        total = 0  # controller instances, arrays counted element by element
        too_many = False
        for item in items:
            if isinstance(item, SysConst):
                consts.append(ir.SysConst(name=str(item.name), value=self.value(item.slot),
                                          span=self.span(item.name)))
            elif isinstance(item, SysAssign):
                expr = item.expr
                if instantiates(expr):
                    total += 1
                    instances.append(ir.Instance(
                        name=str(item.target), controller=str(expr.children[0]),
                        args=self.call_args(expr), span=self.span(item.target)))
                else:
                    assigns.append(ir.Assign(name=str(item.target), expr=self.expr(expr),
                                             span=self.span(item.target)))
            elif isinstance(item, SysInstances):
                span = self.span(item.meta)
                if str(item.index) != str(item.var):
                    self.sink.error("index", f"'{item.target}[{item.index}]' is indexed by "
                                    f"'{item.index}' but the loop variable is '{item.var}'",
                                    self.span(item.index))
                if not instantiates(item.expr):
                    self.sink.error("instance", "an indexed definition instantiates a "
                                    "controller: name[i] = controller(args) for i in a..b", span)
                    continue
                ilo, ihi = self.indices(item.lo, item.hi, span)
                if ihi - ilo + 1 <= MAX_INDEX_RANGE:  # a longer range is reported already
                    total += max(0, ihi - ilo + 1)
                if total > MAX_INSTANCES and not too_many:
                    too_many = True
                    self.sink.error("instance", f"system '{name}' has more than "
                                    f"{MAX_INSTANCES:,} controller instances", span)
                instances.append(ir.Instance(
                    name=str(item.target), controller=str(item.expr.children[0]),
                    args=self.call_args(item.expr), index_var=str(item.var), lo=ilo, hi=ihi,
                    span=self.span(item.target)))
        self.out.systems.append(ir.System(
            name=str(name), inputs=self._ports(inputs), outputs=self._ports(outputs),
            instances=instances, consts=consts, assigns=assigns, span=self.span(name)))

    def _ports(self, ports: list[SysPortSyntax]) -> list[ir.SysPort]:
        out = []
        for p in ports:
            count = None
            if p.count is not None:
                count = self.indices(p.count.lo, p.count.hi, self.span(p.count.meta))
            out.append(ir.SysPort(name=str(p.name), var=str(p.var), count=count,
                                  span=self.span(p.meta)))
        return out


def instantiates(expr: Tree[Token] | Token) -> bool:
    """Whether the right side of `=` calls a controller (not a built-in function)."""
    return (isinstance(expr, Tree) and expr.data == "call"
            and str(expr.children[0]) not in BUILTIN_FUNCTIONS)
