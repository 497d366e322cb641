"""Counted nouns in messages: '1 rule', '2 rules', '0 rules', never '1 rules'."""

from __future__ import annotations


def plural(n: int, noun: str, many: str | None = None) -> str:
    """`n` and `noun` in the number `n` asks for (`many` for irregular plurals)."""
    return f"{n} {noun if n == 1 else many or noun + 's'}"
