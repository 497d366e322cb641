"""`import "path.fz"` statements."""

from __future__ import annotations

from lark import Token, v_args
from lark.tree import Meta

from .base import Lowering


@v_args(inline=True, meta=True)
class ImportLowering(Lowering):
    def import_stmt(self, meta: Meta, path: Token) -> None:
        self.out.imports.append((str(path)[1:-1], self.span(path)))
