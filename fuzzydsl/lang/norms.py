"""The NumPy forms of the t-norms and s-norms, as fuzzylite defines them (its norm.py).

Each is a binary elementwise function; an n-ary use is a left fold (every one here is
associative and commutative, so the order changes results by rounding only). Minimum,
product, maximum and the sums keep their ufunc forms in `evaluate` and `mamdani`; these
serve the others there and are copied into emitted Python. Degrees are in [0, 1] except
under an unbounded sum.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .operators import Aggregation, Implication, SNorm, TNorm

Array = NDArray[np.float64]
Norm = Callable[[Array, Array], Array]


def bounded_difference(a: Array, b: Array) -> Array:
    """max(0, a + b - 1) (Lukasiewicz)."""
    return np.maximum(0.0, a + b - 1.0)


def drastic_product(a: Array, b: Array) -> Array:
    """min(a, b) where either is 1, else 0."""
    return np.where(np.maximum(a, b) == 1.0, np.minimum(a, b), 0.0)


def einstein_product(a: Array, b: Array) -> Array:
    """a b / (2 - (a + b - a b))."""
    return (a * b) / (2.0 - (a + b - a * b))


def hamacher_product(a: Array, b: Array) -> Array:
    """a b / (a + b - a b), 0 where a + b = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):  # the branch not taken
        return np.where(a + b != 0.0, (a * b) / (a + b - a * b), 0.0)


def nilpotent_minimum(a: Array, b: Array) -> Array:
    """min(a, b) where a + b > 1, else 0."""
    return np.where(a + b > 1.0, np.minimum(a, b), 0.0)


def minimum(a: Array, b: Array) -> Array:
    return np.minimum(a, b)


def product(a: Array, b: Array) -> Array:
    return a * b


def maximum(a: Array, b: Array) -> Array:
    return np.maximum(a, b)


def algebraic_sum(a: Array, b: Array) -> Array:
    """a + b - a b, in fuzzylite's order of operations."""
    return a + b - a * b


def bounded_sum(a: Array, b: Array) -> Array:
    """min(1, a + b)."""
    return np.minimum(1.0, a + b)


def drastic_sum(a: Array, b: Array) -> Array:
    """max(a, b) where either is 0, else 1."""
    return np.where(np.minimum(a, b) == 0.0, np.maximum(a, b), 1.0)


def einstein_sum(a: Array, b: Array) -> Array:
    """(a + b) / (1 + a b)."""
    return (a + b) / (1.0 + a * b)


def hamacher_sum(a: Array, b: Array) -> Array:
    """(a + b - 2 a b) / (1 - a b), 1 where a b = 1."""
    with np.errstate(divide="ignore", invalid="ignore"):  # the branch not taken
        return np.where(a * b != 1.0, (a + b - 2.0 * a * b) / (1.0 - a * b), 1.0)


def nilpotent_maximum(a: Array, b: Array) -> Array:
    """max(a, b) where a + b < 1, else 1."""
    return np.where(a + b < 1.0, np.maximum(a, b), 1.0)


def normalized_sum(a: Array, b: Array) -> Array:
    """(a + b) / max(1, a + b)."""
    return (a + b) / np.maximum(1.0, a + b)


def unbounded_sum(a: Array, b: Array) -> Array:
    """a + b (not bounded at 1)."""
    return a + b


T_NORMS: dict[str, Norm] = {
    "min": minimum, "product": product, "bounded_difference": bounded_difference,
    "drastic_product": drastic_product, "einstein_product": einstein_product,
    "hamacher_product": hamacher_product, "nilpotent_minimum": nilpotent_minimum,
}
S_NORMS: dict[str, Norm] = {
    "max": maximum, "probor": algebraic_sum, "bounded_sum": bounded_sum,
    "drastic_sum": drastic_sum, "einstein_sum": einstein_sum, "hamacher_sum": hamacher_sum,
    "nilpotent_maximum": nilpotent_maximum, "normalized_sum": normalized_sum,
    "unbounded_sum": unbounded_sum,
}

# Each operator code's binary form; `sum` is bounded as `or`, unbounded as aggregation.
TNORM_FORMS: dict[TNorm, Norm] = {m: T_NORMS[m.spelling] for m in TNorm}
IMPLICATION_FORMS: dict[int, Norm] = {m: T_NORMS[m.spelling] for m in Implication}
SNORM_FORMS: dict[SNorm, Norm] = {
    m: S_NORMS["bounded_sum" if m is SNorm.SUM else m.spelling] for m in SNorm}
AGGREGATION_FORMS: dict[int, Norm] = {
    m: S_NORMS["unbounded_sum" if m is Aggregation.SUM else m.spelling] for m in Aggregation}


def fold_literals(norm: Norm, ext: Array, lits: NDArray[np.int64], pad: int) -> Array:
    """norm folded left over each clause's literals (N, C), skipping the padding column
    `pad` (a clause of padding only is 1): T(a, 1) = a holds, but not always to the bit."""
    out = np.ones((ext.shape[0], lits.shape[0]))
    started = np.zeros(lits.shape[0], dtype=bool)
    for k in range(lits.shape[1]):
        col = lits[:, k]
        real = col != pad
        v = ext[:, col]
        out = np.where(real, np.where(started, norm(out, v), v), out)
        started |= real
    return out


def fold_clauses(norm: Norm, conj: Array, starts: NDArray[np.int64]) -> Array:
    """norm folded left over each rule's clauses, columns starts[r]:starts[r + 1] of conj
    (the last rule's end is conj's width), as np.ufunc.reduceat would."""
    ends = np.append(starts[1:], conj.shape[1])
    count = ends - starts
    out = conj[:, starts]
    for k in range(1, int(count.max(initial=1))):
        valid = k < count
        v = conj[:, np.where(valid, starts + k, starts)]
        out = np.where(valid, norm(out, v), out)
    return out
