"""`consts NAME [unit] { NAME = value ... }`: a set of Sugeno consequent values."""

from __future__ import annotations

from dataclasses import dataclass

from lark import Token, v_args
from lark.tree import Meta

from .. import ir
from ..diagnostics import Span
from .base import Lowering, Slot


@dataclass(frozen=True)
class ConstItem:
    name: Token
    slot: Slot


@v_args(inline=True, meta=True)
class ConstsLowering(Lowering):
    def const_item(self, meta: Meta, name: Token, slot: Slot) -> ConstItem:
        return ConstItem(name, slot)

    def consts_decl(self, meta: Meta, name: Token, *rest: ConstItem | str | None) -> None:
        unit = next((r for r in rest if not isinstance(r, ConstItem)), None)
        consts = []
        seen: dict[str, Span] = {}
        for item in rest:
            if not isinstance(item, ConstItem):
                continue
            cname = str(item.name)
            cspan = self.span(item.name)
            if cname in seen:
                self.sink.error("duplicate", f"constant '{cname}' is defined twice in this set",
                                cspan, f"first defined at line {seen[cname].line}")
                continue  # its value is not evaluated: one error for the line
            seen[cname] = cspan
            consts.append(ir.Const(name=cname, value=self.value(item.slot), span=cspan))
        self.out.const_sets.append(ir.ConstSet(
            name=str(name), unit=unit, consts=consts, span=self.span(meta)))
