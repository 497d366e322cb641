"""Membership shapes: their parameters, validity rules and vectorised NumPy formulas.

One registry (`SHAPES`) drives the checker, the compiler, every backend and the docs, so a
shape is added in one place: each entry owns its code, parameters, validity rules, NumPy
form and scalar form, and backends look an entry up by name or code, never by position.

Every formula is elementwise over arrays broadcast together: `x` shaped (N, 1) against
parameters shaped (T,) or (N, T) gives (N, T).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from .wording import plural

Array = NDArray[np.float64]


def _safe_div(num: Array, den: Array) -> Array:
    """num/den where den != 0, else +inf*sign (callers clip to [0, 1])."""
    # A subnormal den (a trapezoid edge 1e-320 wide) overflows to inf: the clip makes it 1.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.where(den != 0, num / np.where(den != 0, den, 1.0), np.inf)


def gaussian(x: Array, centre: Array, width: Array, scale: float) -> Array:
    """exp(scale ((x - centre) / width)^2): every Gaussian shape, by its registry scale."""
    # A tiny width (1e-300) overflows z * z to inf, and exp(-inf) = 0 is the right value.
    with np.errstate(over="ignore"):
        z = (x - centre) / width
        return np.exp(scale * (z * z))


def gauss(x: Array, a: Array, sigma: Array) -> Array:
    """Paper eq. (5): exp(-((x - a) / sigma)^2)."""
    return gaussian(x, a, sigma, -1.0)  # -1.0 * v is -v exactly


def gauss_sd(x: Array, mean: Array, sd: Array) -> Array:
    """The standard-deviation Gaussian of MATLAB and fuzzylite: exp(-(x-m)^2 / (2 sd^2))."""
    return gaussian(x, mean, sd, -0.5)


def tri(x: Array, a: Array, b: Array, c: Array) -> Array:
    """Triangle with feet a, c and peak b (a == b or b == c make a shoulder)."""
    return trap(x, a, b, b, c)  # a trapezoid whose shoulders meet: the same operations


def trap(x: Array, a: Array, b: Array, c: Array, d: Array) -> Array:
    """Trapezoid with feet a, d and shoulders b, c."""
    rise = np.where(x < b, _safe_div(x - a, b - a), 1.0)
    fall = np.where(x > c, _safe_div(d - x, d - c), 1.0)
    mu = np.minimum(rise, fall)
    # Outside [a, d], and at NaN (no comparison holds), 0: never the shoulders' 1.
    mu = np.where((x >= a) & (x <= d), mu, 0.0)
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


def zshape(x: Array, a: Array, b: Array) -> Array:
    """1 up to a, 0 from b, two parabolas meeting at 0.5 midway (fuzzylite ZShape, MATLAB
    zmf)."""
    mid = 0.5 * (a + b)
    return np.where(x <= a, 1.0, np.where(
        x < mid, 1.0 - 2.0 * np.square((x - a) / (b - a)),
        np.where(x < b, 2.0 * np.square((x - b) / (b - a)), 0.0)))


def sshape(x: Array, a: Array, b: Array) -> Array:
    """0 up to a, 1 from b, two parabolas meeting at 0.5 midway (fuzzylite SShape, MATLAB
    smf)."""
    mid = 0.5 * (a + b)
    # Tested from the top so that NaN (no comparison holds) reads 0, never 1.
    return np.where(x >= b, 1.0, np.where(x > a, np.where(
        x <= mid, 2.0 * np.square((x - a) / (b - a)),
        1.0 - 2.0 * np.square((x - b) / (b - a))), 0.0))


def pishape(x: Array, a: Array, b: Array, c: Array, d: Array) -> Array:
    """sshape(a, b) times zshape(c, d) (fuzzylite PiShape, MATLAB pimf)."""
    return sshape(x, a, b) * zshape(x, c, d)


def ramp(x: Array, start: Array, end: Array) -> Array:
    """0 at start, 1 at end, linear between and flat beyond (either direction)."""
    up, down = start < end, start > end
    # The unused branch may divide by zero (start == end is refused): silence it.
    with np.errstate(divide="ignore", invalid="ignore"):
        rising = np.where(up & (x > start) & (x < end), (x - start) / (end - start),
                          np.where(up & (x >= end), 1.0, 0.0))
        return np.where(down & (x < start) & (x > end), (start - x) / (start - end),
                        np.where(down & (x <= end), 1.0, rising))


def cosine(x: Array, centre: Array, width: Array) -> Array:
    """0.5 (1 + cos(2 pi (x - centre) / width)) within width / 2 of centre, else 0."""
    inside = (x >= centre - 0.5 * width) & (x <= centre + 0.5 * width)
    return np.where(inside, 0.5 * (1.0 + np.cos(2.0 / width * np.pi * (x - centre))), 0.0)


def concave(x: Array, inflection: Array, end: Array) -> Array:
    """fuzzylite Concave: 1 from `end` on (away from the inflection), 0.5 at the
    inflection, (e - i) / (2e - i - x) between and beyond."""
    i, e = inflection, end
    # 1 only where x is past the end (NaN reads 0, never 1).
    with np.errstate(divide="ignore", invalid="ignore"):  # the branch not taken
        rising = np.where(x < e, (e - i) / (2.0 * e - i - x), np.where(x >= e, 1.0, 0.0))
        falling = np.where(x > e, (i - e) / (i - 2.0 * e + x), np.where(x <= e, 1.0, 0.0))
    return np.where(i < e, rising, falling)


def spike(x: Array, centre: Array, width: Array) -> Array:
    """exp(-|10 (x - centre) / width|) (fuzzylite Spike)."""
    return np.exp(-np.abs(10.0 / width * (x - centre)))


def binary(x: Array, start: Array, direction: Array) -> Array:
    """1 from start on in the direction's sign (x >= start for > 0, x <= start for < 0)."""
    return np.where(((direction > 0) & (x >= start)) | ((direction < 0) & (x <= start)),
                    1.0, 0.0)


def psigmoid(x: Array, a1: Array, c1: Array, a2: Array, c2: Array) -> Array:
    """sigmoid(a1, c1) times sigmoid(a2, c2) (MATLAB psigmf, fuzzylite SigmoidProduct)."""
    return sigmoid(x, a1, c1) * sigmoid(x, a2, c2)


def dsigmoid(x: Array, a1: Array, c1: Array, a2: Array, c2: Array) -> Array:
    """|sigmoid(a1, c1) - sigmoid(a2, c2)| (fuzzylite SigmoidDifference; MATLAB dsigmf
    without the absolute value, equal wherever its difference is >= 0)."""
    return np.abs(sigmoid(x, a1, c1) - sigmoid(x, a2, c2))


def gauss2(x: Array, mean1: Array, sd1: Array, mean2: Array, sd2: Array) -> Array:
    """Left half of gauss_sd(mean1, sd1) below mean1, right half of gauss_sd(mean2, sd2)
    above mean2, 1 between (MATLAB gauss2mf, fuzzylite GaussianProduct)."""
    # The 1s are chosen by the comparisons that fail at NaN: a NaN input reads NaN.
    left = np.where(x >= mean1, 1.0, gauss_sd(x, mean1, sd1))
    return left * np.where(x <= mean2, 1.0, gauss_sd(x, mean2, sd2))


def points(x: Array, *xy: Array) -> Array:
    """Piecewise linear through the points (x1, y1), (x2, y2), ...: y1 before x1, the last
    y after the last x (fuzzylite Discrete, numpy.interp; an FCL point list).

    The plan pads a term's list to its controller's width with NaN points, which no
    comparison selects, so every term of a group is evaluated by the same loop.
    """
    # Arrays even where a writer passes numbers: a vertical step divides by zero.
    xs = [np.asarray(v, dtype=np.float64) for v in xy[0::2]]
    ys = [np.asarray(v, dtype=np.float64) for v in xy[1::2]]
    mu = np.where(x < xs[0], ys[0], 0.0)  # NaN reads 0
    with np.errstate(divide="ignore", invalid="ignore"):  # a vertical step: never selected
        for k in range(len(xs)):
            # From x_k on, the segment to the next point; past it (or at a padding NaN),
            # flat at y_k until a later point takes over. numpy.interp's slope form.
            seg = ys[k] if k + 1 == len(xs) else np.where(
                x < xs[k + 1], (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]) * (x - xs[k]) + ys[k],
                ys[k])
            mu = np.where(x >= xs[k], seg, mu)
    return np.asarray(mu, dtype=np.float64)


def arc(x: Array, start: Array, end: Array) -> Array:
    """A quarter circle from 0 at start to 1 at end, 1 beyond end (fuzzylite 8 Arc):
    sqrt(r^2 - (x - end)^2) / |r| with r = end - start."""
    r = end - start
    rising, falling = start < end, start > end
    on = (rising & (x >= start) & (x <= end)) | (falling & (x >= end) & (x <= start))
    past = (rising & (x > end)) | (falling & (x < end))
    with np.errstate(invalid="ignore"):  # the square root off the arc: not selected
        return np.where(on, np.sqrt(r * r - np.square(x - end)) / np.abs(r),
                        np.where(past, 1.0, 0.0))


def semi_ellipse(x: Array, start: Array, end: Array) -> Array:
    """Half an ellipse of height 1 over [start, end] (fuzzylite 8 SemiEllipse):
    sqrt(r^2 - (x - c)^2) / r with c the middle and r the half width."""
    r = 0.5 * (end - start)
    c = start + r
    with np.errstate(invalid="ignore"):
        return np.where((x >= start) & (x <= end), np.sqrt(r * r - np.square(x - c)) / r, 0.0)


Check = Callable[[Sequence[float]], str | None]

# The most points a point list may have: a term's list is a plan row, and every term of
# its controller is padded to the longest row.
MAX_POINTS = 1000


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


def _less(i: int, j: int, names: Sequence[str]) -> Check:
    def check(p: Sequence[float]) -> str | None:
        if p[i] < p[j]:
            return None
        return f"{names[0]} must be < {names[1]} (got {p[i]:g}, {p[j]:g})"

    return check


def _differ(i: int, j: int, names: Sequence[str]) -> Check:
    return lambda p: (None if p[i] != p[j] else
                      f"{names[0]} must differ from {names[1]} (both {p[i]:g})")


def _points_check(p: Sequence[float]) -> str | None:
    xs, ys = p[0::2], p[1::2]
    for k in range(len(xs) - 1):
        if xs[k] > xs[k + 1]:
            return (f"the points' x must not decrease (x{k + 1} = {xs[k]:g} > "
                    f"x{k + 2} = {xs[k + 1]:g})")
    if xs[0] == xs[-1]:
        return f"the first x must be < the last (both {xs[0]:g}: the shape has no width)"
    for k, y in enumerate(ys):
        if not 0.0 <= y <= 1.0:
            return f"y{k + 1} must lie in [0, 1] (got {y:g})"
    return None


def _nonzero(index: int, name: str) -> Check:
    return lambda p: None if p[index] != 0 else f"{name} must be > 0 or < 0 (got 0)"


class ShapeCode(IntEnum):
    """The plan's code of each built-in shape (`ControllerPlan.term_shape`)."""

    GAUSS = 0
    GAUSS_SD = 1
    TRI = 2
    TRAP = 3
    BELL = 4
    SIGMOID = 5
    SINGLETON = 6
    RECT = 7
    ZSHAPE = 8
    SSHAPE = 9
    PISHAPE = 10
    RAMP = 11
    COSINE = 12
    CONCAVE = 13
    SPIKE = 14
    BINARY = 15
    PSIGMOID = 16
    DSIGMOID = 17
    GAUSS2 = 18
    POINTS = 19
    ARC = 20
    SEMI_ELLIPSE = 21


# Scalar forms are statement templates for the per-sample code writers (the numba backend):
# `{x}` is the input, `{mu}` the variable to set, and each parameter is named `{<param>}`.
# Helper functions they call are listed in `scalar_support` as (name, undecorated source).
_TRAP_SCALAR = ("_trap", """def _trap(x, a, b, c, d):
    rise = _sdiv(x - a, b - a) if x < b else 1.0
    fall = _sdiv(d - x, d - c) if x > c else 1.0
    mu = _fmin(rise, fall)
    if not (x >= a and x <= d):  # outside, or NaN: 0, as trap
        mu = 0.0
    return _clamp(mu, 0.0, 1.0)
""")
_TRI_SCALAR = ("_tri", '''def _tri(x, a, b, c):
    """membership.tri: a trapezoid whose shoulders meet."""
    return _trap(x, a, b, b, c)
''')


_ZSHAPE_SCALAR = ("_zshape", """def _zshape(x, a, b):
    if x <= a:
        return 1.0
    if x < 0.5 * (a + b):
        return 1.0 - 2.0 * ((x - a) / (b - a)) ** 2
    if x < b:
        return 2.0 * ((x - b) / (b - a)) ** 2
    return 0.0
""")
_SSHAPE_SCALAR = ("_sshape", """def _sshape(x, a, b):
    if x >= b:
        return 1.0
    if not x > a:  # at or below a, or NaN
        return 0.0
    if x <= 0.5 * (a + b):
        return 2.0 * ((x - a) / (b - a)) ** 2
    return 1.0 - 2.0 * ((x - b) / (b - a)) ** 2
""")
_RAMP_SCALAR = ("_ramp", """def _ramp(x, start, end):
    if start < end:
        if x > start and x < end:
            return (x - start) / (end - start)
        return 1.0 if x >= end else 0.0
    if start > end:
        if x < start and x > end:
            return (start - x) / (start - end)
        return 1.0 if x <= end else 0.0
    return 0.0
""")
_CONCAVE_SCALAR = ("_concave", """def _concave(x, i, e):
    if i < e:
        if x < e:
            return (e - i) / (2.0 * e - i - x)
        return 1.0 if x >= e else 0.0
    if x > e:
        return (i - e) / (i - 2.0 * e + x)
    return 1.0 if x <= e else 0.0
""")
_SIGMOID_SCALAR = ("_sigmoid", """def _sigmoid(x, a, c):
    return 1.0 / (1.0 + math.exp(-a * (x - c)))
""")
_POINTS_SCALAR = ("_points_segment", """def _points_segment(x, xa, ya, xb, yb):
    if x < xb:
        return (yb - ya) / (xb - xa) * (x - xa) + ya
    return ya
""")


def _points_scalar(x: str, params: Sequence[str], mu: str) -> list[str]:
    """`points` on scalars for one term's own points: membership.points unrolled."""
    xs, ys = params[0::2], params[1::2]
    lines = [f"{mu} = {ys[0]} if {x} < {xs[0]} else 0.0"]
    for k in range(len(xs)):
        seg = (ys[k] if k + 1 == len(xs) else
               f"_points_segment({x}, {xs[k]}, {ys[k]}, {xs[k + 1]}, {ys[k + 1]})")
        lines += [f"if {x} >= {xs[k]}:", f"    {mu} = {seg}"]
    return lines


_GAUSS_SD_SCALAR = ("_gauss_sd", """def _gauss_sd(x, mean, sd):
    z = (x - mean) / sd
    return math.exp(-0.5 * (z * z))
""")


_ARC_SCALAR = ("_arc", """def _arc(x, start, end):
    r = end - start
    if (start < end and x >= start and x <= end) or (start > end and x >= end and x <= start):
        return math.sqrt(r * r - (x - end) * (x - end)) / abs(r)
    if (start < end and x > end) or (start > end and x < end):
        return 1.0
    return 0.0
""")
_SEMI_ELLIPSE_SCALAR = ("_semi_ellipse", """def _semi_ellipse(x, start, end):
    if x >= start and x <= end:
        r = 0.5 * (end - start)
        c = start + r
        return math.sqrt(r * r - (x - c) * (x - c)) / r
    return 0.0
""")


def _gaussian_scalar(scale: float, centre: str, width: str) -> str:
    """`gaussian` on scalars, as statements (z is a scratch variable)."""
    factor = "-" if scale == -1.0 else f"{scale!r} * "
    return f"z = ({{x}} - {{{centre}}}) / {{{width}}}\n{{mu}} = math.exp({factor}(z * z))"


@dataclass(frozen=True)
class Shape:
    """A membership shape: its code, parameter names, checks and every form of its formula.

    `formula` is the vectorised NumPy form (the reference, and what emitted Python copies,
    with the functions it calls in `formula_support`); `scalar` the per-sample statement
    template. `exp_scale` marks a Gaussian, exp(exp_scale ((x - p0) / p1)^2), which the
    separable grid paths factor.
    """

    name: str
    code: int
    params: tuple[str, ...]
    formula: Callable[..., Array]
    checks: tuple[Check, ...]
    summary: str
    scalar: str
    scalar_support: tuple[tuple[str, str], ...] = ()
    formula_support: tuple[Callable[..., Array], ...] = ()
    exp_scale: float | None = None
    # > 0: `params` names one group, written `repeated` times or more up to MAX_POINTS
    # (a point list's (x, y) pairs); `scalar_writer` then spells the scalar form for the
    # term's own count, and the plan pads a shorter list with NaN groups (`padded`).
    repeated: int = 0
    scalar_writer: Callable[[str, Sequence[str], str], list[str]] | None = None

    def arity_problem(self, n: int) -> str | None:
        """Why `n` parameters cannot be this shape's (None when they can)."""
        if not self.repeated:
            if n == len(self.params):
                return None
            return (f"'{self.name}' takes {len(self.params)} parameters "
                    f"({', '.join(self.params)}), got {n}")
        group = len(self.params)
        if n % group or not self.repeated <= n // group <= MAX_POINTS:
            return (f"'{self.name}' takes {self.repeated} to {MAX_POINTS} groups of "
                    f"({', '.join(self.params)}), got {plural(n, 'number')}")
        return None

    def param_names(self, n: int) -> tuple[str, ...]:
        """The names of a term's `n` parameters (a repeated group numbered: x1, y1, x2, ...)."""
        if not self.repeated:
            return self.params
        return tuple(f"{p}{k // len(self.params) + 1}" for k, p in
                     zip(range(n), self.params * (n // len(self.params) + 1), strict=False))

    def padded(self, values: Sequence[float], width: int) -> list[float]:
        """A term's parameters as a plan row of `width` (0 after a fixed list, NaN groups
        after a repeated one, which its formula never selects)."""
        fill = math.nan if self.repeated else 0.0
        return [*values, *[fill] * (width - len(values))]

    def arity_of(self, row: Sequence[float]) -> int:
        """How many of a plan row's values are the term's own (`padded` undone)."""
        if not self.repeated:
            return len(self.params)
        return next((k for k, v in enumerate(row) if math.isnan(v)), len(row))

    @property
    def signature(self) -> str:
        """The parameters as a reader sees them: `a, sigma`, or `x1, y1, x2, y2, ...`."""
        if not self.repeated:
            return ", ".join(self.params)
        return ", ".join([*self.param_names(2 * len(self.params)), "..."])

    def columns(self, width: int) -> int:
        """How many columns of a plan row of `width` the formula reads."""
        return width - width % len(self.params) if self.repeated else len(self.params)

    def validate(self, values: Sequence[float]) -> list[str]:
        """Messages for every violated parameter rule (empty when valid)."""
        if any(not math.isfinite(v) for v in values):
            return ["parameters must be finite numbers"]
        return [m for c in self.checks if (m := c(values)) is not None]

    def scalar_lines(self, x: str, params: Sequence[str], mu: str) -> list[str]:
        """The scalar form for input expression `x` and parameter expressions, setting `mu`."""
        if self.scalar_writer is not None:
            return self.scalar_writer(x, params, mu)
        names = dict(zip(self.params, params, strict=False))
        return self.scalar.format(x=x, mu=mu, **names).split("\n")


class ShapeRegistry(Mapping[str, Shape]):
    """Shapes by name (in declaration order) and by code: the one table every stage asks."""

    def __init__(self, shapes: Iterable[Shape]) -> None:
        self._by_name: dict[str, Shape] = {}
        self._by_code: dict[int, Shape] = {}
        for shape in shapes:
            self.register(shape)

    def __getitem__(self, name: str) -> Shape:
        return self._by_name[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_name)

    def __len__(self) -> int:
        return len(self._by_name)

    def by_code(self, code: int) -> Shape:
        """The shape a plan's `term_shape` code stands for."""
        return self._by_code[int(code)]

    def register(self, shape: Shape, *, first: bool = False) -> None:
        """Add a shape (at the front with `first`); its name and code must be new."""
        if shape.name in self._by_name or int(shape.code) in self._by_code:
            raise ValueError(f"shape '{shape.name}' (code {shape.code}) is already registered")
        old = list(self._by_name.values())
        entries = [shape, *old] if first else [*old, shape]
        self._by_name = {s.name: s for s in entries}
        self._by_code = {int(s.code): s for s in entries}

    def unregister(self, name: str) -> None:
        """Remove a shape (tests register scratch shapes and take them out again)."""
        shape = self._by_name.pop(name)
        del self._by_code[int(shape.code)]

    @contextmanager
    def extended(self, shape: Shape, *, first: bool = False) -> Iterator[Shape]:
        """The registry with `shape` added for the duration of a `with` block."""
        self.register(shape, first=first)
        try:
            yield shape
        finally:
            self.unregister(shape.name)


SHAPES = ShapeRegistry((
    Shape("gauss", ShapeCode.GAUSS, ("a", "sigma"), gauss, (_positive(1, "sigma"),),
          "exp(-((x - a) / sigma)^2), the paper's eq. (5)",
          _gaussian_scalar(-1.0, "a", "sigma"), formula_support=(gaussian,), exp_scale=-1.0),
    Shape("gauss_sd", ShapeCode.GAUSS_SD, ("mean", "sd"), gauss_sd, (_positive(1, "sd"),),
          "exp(-(x - mean)^2 / (2 sd^2)), MATLAB gaussmf / fuzzylite Gaussian",
          _gaussian_scalar(-0.5, "mean", "sd"), formula_support=(gaussian,), exp_scale=-0.5),
    Shape("tri", ShapeCode.TRI, ("a", "b", "c"), tri, (_ordered("abc"),),
          "triangle: feet a, c; peak b", "{mu} = _tri({x}, {a}, {b}, {c})",
          (_TRI_SCALAR, _TRAP_SCALAR), (trap, _safe_div)),
    Shape("trap", ShapeCode.TRAP, ("a", "b", "c", "d"), trap, (_ordered("abcd"),),
          "trapezoid: feet a, d; shoulders b, c", "{mu} = _trap({x}, {a}, {b}, {c}, {d})",
          (_TRAP_SCALAR,), (_safe_div,)),
    Shape("bell", ShapeCode.BELL, ("a", "b", "c"), bell, (_positive(0, "a"), _positive(1, "b")),
          "generalised bell: 1 / (1 + |(x - c) / a|^(2b))",
          "{mu} = 1.0 / (1.0 + abs(({x} - {c}) / {a}) ** (2.0 * {b}))"),
    Shape("sigmoid", ShapeCode.SIGMOID, ("a", "c"), sigmoid, (), "1 / (1 + exp(-a (x - c)))",
          "{mu} = 1.0 / (1.0 + math.exp(-{a} * ({x} - {c})))"),
    Shape("singleton", ShapeCode.SINGLETON, ("x0",), singleton, (), "1 at x0, 0 elsewhere",
          "{mu} = 1.0 if {x} == {x0} else 0.0"),
    Shape("rect", ShapeCode.RECT, ("a", "b"), rect, (_ordered("ab"),),
          "1 on [a, b], 0 elsewhere",
          "{mu} = 1.0 if ({x} >= {a} and {x} <= {b}) else 0.0"),
    Shape("zshape", ShapeCode.ZSHAPE, ("a", "b"), zshape, (_less(0, 1, "ab"),),
          "1 to a, 0 from b, parabolas meeting at 0.5 midway (MATLAB zmf, fuzzylite ZShape)",
          "{mu} = _zshape({x}, {a}, {b})", (_ZSHAPE_SCALAR,)),
    Shape("sshape", ShapeCode.SSHAPE, ("a", "b"), sshape, (_less(0, 1, "ab"),),
          "0 to a, 1 from b, parabolas meeting at 0.5 midway (MATLAB smf, fuzzylite SShape)",
          "{mu} = _sshape({x}, {a}, {b})", (_SSHAPE_SCALAR,)),
    Shape("pishape", ShapeCode.PISHAPE, ("a", "b", "c", "d"), pishape,
          (_less(0, 1, "ab"), _less(2, 3, "cd")),
          "sshape(a, b) zshape(c, d) (MATLAB pimf, fuzzylite PiShape)",
          "{mu} = _sshape({x}, {a}, {b}) * _zshape({x}, {c}, {d})",
          (_SSHAPE_SCALAR, _ZSHAPE_SCALAR), (sshape, zshape)),
    Shape("ramp", ShapeCode.RAMP, ("start", "end"), ramp,
          (_differ(0, 1, ("start", "end")),),
          "0 at start, 1 at end, linear between, flat beyond (fuzzylite Ramp)",
          "{mu} = _ramp({x}, {start}, {end})", (_RAMP_SCALAR,)),
    Shape("cosine", ShapeCode.COSINE, ("centre", "width"), cosine,
          (_positive(1, "width"),),
          "0.5 (1 + cos(2 pi (x - centre) / width)) within width / 2 of centre (fuzzylite Cosine)",
          "{mu} = 0.5 * (1.0 + math.cos(2.0 / {width} * math.pi * ({x} - {centre}))) "
          "if ({x} >= {centre} - 0.5 * {width} and {x} <= {centre} + 0.5 * {width}) else 0.0"),
    Shape("concave", ShapeCode.CONCAVE, ("inflection", "end"), concave,
          (_differ(0, 1, ("inflection", "end")),),
          "(e - i) / (2e - i - x) towards end, 1 beyond (fuzzylite Concave)",
          "{mu} = _concave({x}, {inflection}, {end})", (_CONCAVE_SCALAR,)),
    Shape("spike", ShapeCode.SPIKE, ("centre", "width"), spike, (_positive(1, "width"),),
          "exp(-|10 (x - centre) / width|) (fuzzylite Spike)",
          "{mu} = math.exp(-abs(10.0 / {width} * ({x} - {centre})))"),
    Shape("binary", ShapeCode.BINARY, ("start", "direction"), binary,
          (_nonzero(1, "direction"),),
          "1 from start on towards the direction's sign, else 0 (fuzzylite Binary)",
          "{mu} = 1.0 if (({direction} > 0 and {x} >= {start}) or "
          "({direction} < 0 and {x} <= {start})) else 0.0"),
    Shape("psigmoid", ShapeCode.PSIGMOID, ("a1", "c1", "a2", "c2"), psigmoid, (),
          "sigmoid(a1, c1) sigmoid(a2, c2) (MATLAB psigmf, fuzzylite SigmoidProduct)",
          "{mu} = _sigmoid({x}, {a1}, {c1}) * _sigmoid({x}, {a2}, {c2})",
          (_SIGMOID_SCALAR,), (sigmoid,)),
    Shape("dsigmoid", ShapeCode.DSIGMOID, ("a1", "c1", "a2", "c2"), dsigmoid, (),
          "|sigmoid(a1, c1) - sigmoid(a2, c2)| (MATLAB dsigmf, fuzzylite SigmoidDifference)",
          "{mu} = abs(_sigmoid({x}, {a1}, {c1}) - _sigmoid({x}, {a2}, {c2}))",
          (_SIGMOID_SCALAR,), (sigmoid,)),
    Shape("gauss2", ShapeCode.GAUSS2, ("mean1", "sd1", "mean2", "sd2"), gauss2,
          (_positive(1, "sd1"), _positive(3, "sd2")),
          "gauss_sd(mean1, sd1) below mean1, gauss_sd(mean2, sd2) above mean2, their product "
          "(MATLAB gauss2mf, fuzzylite GaussianProduct)",
          "{mu} = (1.0 if {x} >= {mean1} else _gauss_sd({x}, {mean1}, {sd1})) * "
          "(1.0 if {x} <= {mean2} else _gauss_sd({x}, {mean2}, {sd2}))",
          (_GAUSS_SD_SCALAR,), (gauss_sd, gaussian)),
    Shape("points", ShapeCode.POINTS, ("x", "y"), points, (_points_check,),
          "piecewise linear through (x1, y1), (x2, y2), ..., flat before the first and after "
          "the last (fuzzylite Discrete, an FCL point list)",
          "", (_POINTS_SCALAR,), repeated=2, scalar_writer=_points_scalar),
    Shape("arc", ShapeCode.ARC, ("start", "end"), arc, (_differ(0, 1, ("start", "end")),),
          "a quarter circle from 0 at start to 1 at end, 1 beyond end (fuzzylite Arc)",
          "{mu} = _arc({x}, {start}, {end})", (_ARC_SCALAR,)),
    Shape("semi_ellipse", ShapeCode.SEMI_ELLIPSE, ("start", "end"), semi_ellipse,
          (_less(0, 1, ("start", "end")),),
          "half an ellipse of height 1 over [start, end] (fuzzylite SemiEllipse)",
          "{mu} = _semi_ellipse({x}, {start}, {end})", (_SEMI_ELLIPSE_SCALAR,)),
))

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
    cols = [params[..., i] for i in range(s.columns(params.shape[-1]))]
    return np.asarray(s.formula(x, *cols), dtype=np.float64)
