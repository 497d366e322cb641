"""The base of every IR node (the model's and the expectations'): frozen, with a span that
is left out of dumps and equality, so two nodes are equal when they mean the same."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from .diagnostics import Span


class MeaningNode(BaseModel):
    """Frozen; spans excluded from dumps and equality."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    span: Span | None = Field(default=None, exclude=True, repr=False)

    def __eq__(self, other: object) -> bool:
        if type(self) is not type(other):
            return NotImplemented
        assert isinstance(other, MeaningNode)
        return self.model_dump() == other.model_dump()

    def __hash__(self) -> int:
        return hash(self.model_dump_json())

    def semantic(self) -> dict[str, Any]:
        """The node's meaning as plain data: spans and source formatting left out."""
        return self.model_dump()
