"""Hedges: words before a term in a condition (`x is very not LOW`) that reshape its degree.

Each entry owns its formula, written once over a small set of operations (`Ops`) that the
NumPy interpreter and every code writer target spell, so all backends compute the same
expression. The definitions are fuzzylite's (its `hedge.py`), operation for operation:

    not        1 - m
    very       m^2                                    (m * m)
    somewhat   sqrt(m)
    seldom     sqrt(m / 2) where m <= 1/2, else 1 - sqrt((1 - m) / 2)
    extremely  2 m^2 where m <= 1/2, else 1 - 2 (1 - m)^2

Hedges compose right to left, as written: `very not LOW` is very(not(LOW)). `any` is a hedge
with no term after it (`x is any`, `x is not any`): its degree is 1 whatever x is (NaN
too), then the hedges before it apply (so `not any` is 0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

V = TypeVar("V")

# The hedge words of the language, in fuzzylite's order from mildest to strongest.
TERM_HEDGES = ("seldom", "somewhat", "very", "extremely", "not")
ANY = "any"
HEDGE_WORDS = (*TERM_HEDGES, ANY)


class Ops(Protocol[V]):
    """What a hedge's formula is written with: a backend's values and operations."""

    def const(self, v: float) -> V: ...
    def sub(self, a: V, b: V) -> V: ...
    def mul(self, a: V, b: V) -> V: ...
    def sqrt(self, a: V) -> V: ...
    def where_le_half(self, m: V, a: V, b: V) -> V:
        """a where m <= 0.5, else b (NaN takes b, as NumPy's `where`)."""
        ...


def _not(o: Ops[V], m: V) -> V:
    return o.sub(o.const(1.0), m)


def _very(o: Ops[V], m: V) -> V:
    return o.mul(m, m)


def _somewhat(o: Ops[V], m: V) -> V:
    return o.sqrt(m)


def _seldom(o: Ops[V], m: V) -> V:
    low = o.sqrt(o.mul(o.const(0.5), m))
    high = o.sub(o.const(1.0), o.sqrt(o.mul(o.const(0.5), o.sub(o.const(1.0), m))))
    return o.where_le_half(m, low, high)


def _extremely(o: Ops[V], m: V) -> V:
    low = o.mul(o.const(2.0), o.mul(m, m))
    c = o.sub(o.const(1.0), m)
    high = o.sub(o.const(1.0), o.mul(o.const(2.0), o.mul(c, c)))
    return o.where_le_half(m, low, high)


# Each hedge's formula, by its word (the module docstring's table).
FORMULAS: dict[str, Callable[[Ops[Any], Any], Any]] = {
    "not": _not, "very": _very, "somewhat": _somewhat, "seldom": _seldom,
    "extremely": _extremely}


def hedge(ops: Ops[V], name: str, m: V) -> V:
    """The hedge `name` applied to the degree m."""
    result: V = FORMULAS[name](ops, m)
    return result


def apply(ops: Ops[V], hedges: Sequence[str], m: V) -> V:
    """The degree `m` under `hedges` as written (the last one applies first)."""
    for name in reversed(hedges):
        m = hedge(ops, name, m)
    return m


def split_any(hedges: Sequence[str]) -> tuple[tuple[str, ...], bool]:
    """(the hedges that apply to a degree, whether the chain ends in `any`)."""
    if hedges and hedges[-1] == ANY:
        return tuple(hedges[:-1]), True
    return tuple(hedges), False


F64 = NDArray[np.float64]


class NumpyOps:
    """Hedges on arrays, for the NumPy interpreter and the tests."""

    def const(self, v: float) -> F64:
        return np.float64(v)  # type: ignore[return-value]

    def sub(self, a: F64, b: F64) -> F64:
        return np.subtract(a, b)

    def mul(self, a: F64, b: F64) -> F64:
        return np.multiply(a, b)

    def sqrt(self, a: F64) -> F64:
        return np.sqrt(a)

    def where_le_half(self, m: F64, a: F64, b: F64) -> F64:
        return np.where(m <= 0.5, a, b)


def hedged(hedges: Sequence[str], mu: F64) -> F64:
    """A degree array under `hedges` (ending in `any`: ones, of mu's shape, then the rest)."""
    rest, is_any = split_any(hedges)
    base = np.ones_like(mu) if is_any else mu
    return np.asarray(apply(NumpyOps(), rest, base), dtype=np.float64)
