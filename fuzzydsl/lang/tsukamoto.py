"""Tsukamoto consequents: the inverse of each monotone shape, z = g(w), mu(g(w)) = w.

A Tsukamoto rule concluding `OUT is TERM` gives the crisp value g_TERM(w) at its firing
strength w (fuzzylite's `Term.tsukamoto`, the same equations at height 1). Each inverse is
a `Shape` (not registered in `membership.SHAPES`: no term is declared with it) whose input
is the degree, so every code writer spells it as it spells a membership: the NumPy
`formula`, and the `scalar` statement template for the per-sample targets.

Degrees are read within [0, 1] (an `or unbounded_sum` may exceed 1): a degree above 1
reads as 1, where each inverse reaches the end of its term's rise.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .membership import SHAPES, Array, Shape


def ramp_inverse(w: Array, start: Array, end: Array) -> Array:
    """start + (end - start) w."""
    return start + (end - start) * np.minimum(w, 1.0)


def sigmoid_inverse(w: Array, a: Array, c: Array) -> Array:
    """c + log(1 / w - 1) / -a: -inf/a at 0 and +inf/a at 1 (the sigmoid never gets there)."""
    with np.errstate(divide="ignore"):  # 1 / 0 at w = 0, log(0) at w = 1: the infinities
        return np.where(w >= 1.0, c + np.inf / a,
                        c + np.log(np.maximum(1.0 / w - 1.0, 0.0)) / -a)


def sshape_inverse(w: Array, a: Array, b: Array) -> Array:
    """a + (b - a) sqrt(w / 2) up to w = 1/2, then b - (b - a) sqrt((1 - w) / 2)."""
    w = np.minimum(w, 1.0)
    return np.where(w <= 0.5, a + (b - a) * np.sqrt(w / 2.0),
                    b - (b - a) * np.sqrt((1.0 - w) / 2.0))


def zshape_inverse(w: Array, a: Array, b: Array) -> Array:
    """b - (b - a) sqrt(w / 2) up to w = 1/2, then a + (b - a) sqrt((1 - w) / 2)."""
    w = np.minimum(w, 1.0)
    return np.where(w <= 0.5, b - (b - a) * np.sqrt(w / 2.0),
                    a + (b - a) * np.sqrt((1.0 - w) / 2.0))


def concave_inverse(w: Array, inflection: Array, end: Array) -> Array:
    """(i - e) / w + 2 e - i (rising and falling alike); infinite at w = 0."""
    w = np.minimum(w, 1.0)
    with np.errstate(divide="ignore"):
        return (inflection - end) / w + 2.0 * end - inflection


def _inverse(shape: str, formula: Callable[..., Array], scalar: str) -> Shape:
    forward = SHAPES[shape]
    return Shape(f"{shape}_inverse", forward.code, forward.params, formula, (),
                 f"the inverse of {shape}", scalar)


# `{x}` is the degree here. Written so that no branch divides by zero or takes log(0).
INVERSES: dict[str, Shape] = {s.name.removesuffix("_inverse"): s for s in (
    _inverse("ramp", ramp_inverse, "{mu} = {start} + ({end} - {start}) * _fmin({x}, 1.0)"),
    _inverse("sigmoid", sigmoid_inverse,
             "{mu} = ({c} + math.inf / {a} if {x} >= 1.0 else ({c} - math.inf / {a} "
             "if {x} <= 0.0 else {c} + math.log(1.0 / {x} - 1.0) / -{a}))"),
    _inverse("sshape", sshape_inverse,
             "{mu} = ({a} + ({b} - {a}) * math.sqrt({x} / 2.0) if {x} <= 0.5 else "
             "{b} - ({b} - {a}) * math.sqrt((1.0 - _fmin({x}, 1.0)) / 2.0))"),
    _inverse("zshape", zshape_inverse,
             "{mu} = ({b} - ({b} - {a}) * math.sqrt({x} / 2.0) if {x} <= 0.5 else "
             "{a} + ({b} - {a}) * math.sqrt((1.0 - _fmin({x}, 1.0)) / 2.0))"),
    _inverse("concave", concave_inverse,
             "{mu} = (({inflection} - {end}) / _fmin({x}, 1.0) + 2.0 * {end} - {inflection} "
             "if {x} > 0.0 else (math.inf if {inflection} > {end} else -math.inf))"),
)}
MONOTONE_SHAPES = tuple(INVERSES)
