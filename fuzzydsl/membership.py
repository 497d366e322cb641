"""Membership shapes: their parameters, validity rules and vectorised NumPy formulas.

One table (`SHAPES`) drives the checker, the compiler, the emitters and the docs, so a
shape is added in one place. Every formula is elementwise over arrays broadcast
together: `x` shaped (N, 1) against parameters shaped (T,) or (N, T) gives (N, T).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _safe_div(num: Array, den: Array) -> Array:
    """num/den where den != 0, else +inf*sign (callers clip to [0, 1])."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den != 0, num / np.where(den != 0, den, 1.0), np.inf)


def gauss(x: Array, a: Array, sigma: Array) -> Array:
    """Paper eq. (5): exp(-((x - a) / sigma)^2)."""
    # A tiny sigma (1e-300) overflows z * z to inf, and exp(-inf) = 0 is the right value.
    with np.errstate(over="ignore"):
        z = (x - a) / sigma
        return np.exp(-(z * z))


def gauss_sd(x: Array, mean: Array, sd: Array) -> Array:
    """The standard-deviation Gaussian of MATLAB and fuzzylite: exp(-(x-m)^2 / (2 sd^2))."""
    with np.errstate(over="ignore"):  # as in `gauss`: overflow means membership 0
        z = (x - mean) / sd
        return np.exp(-0.5 * (z * z))


def tri(x: Array, a: Array, b: Array, c: Array) -> Array:
    """Triangle with feet a, c and peak b (a == b or b == c make a shoulder)."""
    return trap(x, a, b, b, c)  # a trapezoid whose shoulders meet: the same operations


def trap(x: Array, a: Array, b: Array, c: Array, d: Array) -> Array:
    """Trapezoid with feet a, d and shoulders b, c."""
    rise = np.where(x < b, _safe_div(x - a, b - a), 1.0)
    fall = np.where(x > c, _safe_div(d - x, d - c), 1.0)
    mu = np.minimum(rise, fall)
    mu = np.where((x < a) | (x > d), 0.0, mu)
    return np.clip(mu, 0.0, 1.0)


def bell(x: Array, a: Array, b: Array, c: Array) -> Array:
    """Generalised bell: 1 / (1 + |(x - c) / a|^(2b))."""
    with np.errstate(over="ignore"):  # a tiny width: |.|^(2b) = inf, membership 0
        return 1.0 / (1.0 + np.abs((x - c) / a) ** (2.0 * b))


def sigmoid(x: Array, a: Array, c: Array) -> Array:
    """Sigmoid with slope a and inflection c: 1 / (1 + exp(-a (x - c)))."""
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-a * (x - c)))


def singleton(x: Array, x0: Array) -> Array:
    """1 exactly at x0, else 0 (for Mamdani outputs: at the nearest grid point)."""
    return np.where(x == x0, 1.0, 0.0)


def rect(x: Array, a: Array, b: Array) -> Array:
    """1 on [a, b], else 0."""
    return np.where((x >= a) & (x <= b), 1.0, 0.0)


Check = Callable[[Sequence[float]], str | None]


def _positive(index: int, name: str) -> Check:
    return lambda p: None if p[index] > 0 else f"{name} must be > 0 (got {p[index]:g})"


def _ordered(names: str) -> Check:
    def check(p: Sequence[float]) -> str | None:
        for i in range(len(p) - 1):
            if p[i] > p[i + 1]:
                got = ", ".join(f"{v:g}" for v in p)
                return f"parameters must satisfy {' <= '.join(names)} (got {got})"
        if p[0] == p[-1]:
            return f"{names[0]} must be < {names[-1]} (the shape has no width)"
        return None

    return check


@dataclass(frozen=True)
class Shape:
    """A membership shape: its parameter names, checks and formula."""

    name: str
    params: tuple[str, ...]
    formula: Callable[..., Array]
    checks: tuple[Check, ...]
    summary: str

    def validate(self, values: Sequence[float]) -> list[str]:
        """Messages for every violated parameter rule (empty when valid)."""
        if any(not math.isfinite(v) for v in values):
            return ["parameters must be finite numbers"]
        return [m for c in self.checks if (m := c(values)) is not None]


SHAPES: dict[str, Shape] = {
    s.name: s
    for s in (
        Shape("gauss", ("a", "sigma"), gauss, (_positive(1, "sigma"),),
              "exp(-((x - a) / sigma)^2), the paper's eq. (5)"),
        Shape("gauss_sd", ("mean", "sd"), gauss_sd, (_positive(1, "sd"),),
              "exp(-(x - mean)^2 / (2 sd^2)), MATLAB gaussmf / fuzzylite Gaussian"),
        Shape("tri", ("a", "b", "c"), tri, (_ordered("abc"),), "triangle: feet a, c; peak b"),
        Shape("trap", ("a", "b", "c", "d"), trap, (_ordered("abcd"),),
              "trapezoid: feet a, d; shoulders b, c"),
        Shape("bell", ("a", "b", "c"), bell, (_positive(0, "a"), _positive(1, "b")),
              "generalised bell: 1 / (1 + |(x - c) / a|^(2b))"),
        Shape("sigmoid", ("a", "c"), sigmoid, (), "1 / (1 + exp(-a (x - c)))"),
        Shape("singleton", ("x0",), singleton, (), "1 at x0, 0 elsewhere"),
        Shape("rect", ("a", "b"), rect, (_ordered("ab"),), "1 on [a, b], 0 elsewhere"),
    )
}

# Partition shorthands: `A B C = gauss_partition()` lays evenly spaced terms over the
# universe; neighbours cross at membership 0.5 unless `cross` is given.
PARTITIONS: dict[str, str] = {
    "gauss_partition": "gauss",
    "tri_partition": "tri",
}


def partition_params(kind: str, lo: float, hi: float, n: int,
                     cross: float = 0.5) -> list[list[float]]:
    """Parameters of `n` evenly spaced terms of a partition over [lo, hi]."""
    if n == 1:
        centres = [0.5 * (lo + hi)]
        step = hi - lo
    else:
        step = (hi - lo) / (n - 1)
        centres = [lo + i * step for i in range(n)]
    if kind == "gauss_partition":
        # exp(-((step/2)/sigma)^2) = cross  =>  sigma = (step/2) / sqrt(-ln cross)
        sigma = (step / 2.0) / math.sqrt(-math.log(cross))
        return [[c, sigma] for c in centres]
    if kind == "tri_partition":
        return [[c - step, c, c + step] for c in centres]
    raise KeyError(kind)


def evaluate(shape: str, x: Array, params: Array) -> Array:
    """Membership degrees of `shape`: x (N, 1) and params (..., P) broadcast to (N, T)."""
    s = SHAPES[shape]
    cols = [params[..., i] for i in range(len(s.params))]
    return np.asarray(s.formula(x, *cols), dtype=np.float64)
