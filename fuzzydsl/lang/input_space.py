"""The input space of a controller or system, and samples of it: a grid plus seeded random points.

Used by `fuzzydsl test` (properties over the input space) and `fuzzydsl diff --behaviour`.
An array port of a system (`d_o[1..8]`) is one axis of `width` columns, each sampled on
its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import ir

F64 = NDArray[np.float64]
# Points of the grid part of a sample (per-axis count: the budget's n-th root), and of the
# random part. The grid finds what lies on lines and corners; the random points what lies
# between grid lines, and the space of a system with many inputs (where a grid has too few
# points per axis to be worth it).
GRID_BUDGET = 2_000
RANDOM_POINTS = 1_000


@dataclass(frozen=True)
class Axis:
    """One port: its name, variable, universe and width (1 for a scalar port)."""

    name: str
    var: str
    lo: float
    hi: float
    width: int = 1

    @property
    def mid(self) -> float:
        return (self.lo + self.hi) / 2


@dataclass(frozen=True)
class Space:
    """A declaration's ports: what it reads and what it gives."""

    kind: str  # "controller" or "system"
    name: str
    inputs: tuple[Axis, ...]
    outputs: tuple[Axis, ...]

    def input(self, name: str) -> Axis | None:
        return next((a for a in self.inputs if a.name == name), None)

    def output(self, name: str) -> Axis | None:
        return next((a for a in self.outputs if a.name == name), None)

    @property
    def dims(self) -> int:
        """Scalar dimensions of the input space (an array port counts its columns)."""
        return sum(a.width for a in self.inputs)


def _axis(model: ir.Model, name: str, var: str, width: int = 1) -> Axis:
    v = model.variables.get(var)
    lo, hi = (v.lo.value, v.hi.value) if v is not None else (0.0, 1.0)
    return Axis(name, var, lo, hi, width)


def space_of(model: ir.Model, name: str) -> Space | None:
    """The ports of controller or system `name` (None when the model declares neither)."""
    if name in model.controllers:
        c = model.controllers[name]
        return Space("controller", name, tuple(_axis(model, p.name, p.var) for p in c.inputs),
                     tuple(_axis(model, p.name, p.var) for p in c.outputs))
    if name in model.systems:
        s = model.systems[name]

        def width(p: ir.SysPort) -> int:
            return 1 if p.count is None else max(1, p.count[1] - p.count[0] + 1)

        return Space("system", name,
                     tuple(_axis(model, p.name, p.var, width(p)) for p in s.inputs),
                     tuple(_axis(model, p.name, p.var, width(p)) for p in s.outputs))
    return None


def per_axis(budget: int, dims: int) -> int:
    """Grid points per dimension for at most `budget` points (0: no grid is worth it)."""
    if dims == 0:
        return 0
    k = int(np.floor(budget ** (1.0 / dims) + 1e-9))
    return k if k >= 3 else 0


def grid_points(axes: tuple[Axis, ...], k: int) -> dict[str, F64]:
    """Every combination of `k` evenly spaced values per dimension, universe ends included."""
    lines: list[F64] = []
    owners: list[int] = []
    for i, a in enumerate(axes):
        for _ in range(a.width):
            lines.append(np.linspace(a.lo, a.hi, k))
            owners.append(i)
    mesh = np.meshgrid(*lines, indexing="ij") if lines else []
    flat = [m.reshape(-1) for m in mesh]
    out: dict[str, F64] = {}
    for i, a in enumerate(axes):
        cols = [f for f, o in zip(flat, owners, strict=True) if o == i]
        out[a.name] = cols[0] if a.width == 1 else np.stack(cols, axis=-1)
    return out


def random_points(axes: tuple[Axis, ...], n: int, seed: int) -> dict[str, F64]:
    """`n` points drawn uniformly from the box, reproducibly (`seed`)."""
    rng = np.random.default_rng(seed)
    out: dict[str, F64] = {}
    for a in axes:
        size = (n,) if a.width == 1 else (n, a.width)
        out[a.name] = rng.uniform(a.lo, a.hi, size)
    return out


def sample(axes: tuple[Axis, ...], *, grid: int = GRID_BUDGET, random: int = RANDOM_POINTS,
           seed: int = 0) -> dict[str, F64]:
    """The grid part (when worth it) followed by the random part, per port."""
    k = per_axis(grid, sum(a.width for a in axes))
    parts = [grid_points(axes, k)] if k else []
    if random:
        parts.append(random_points(axes, random, seed))
    if not parts:
        return {a.name: np.zeros((0,) if a.width == 1 else (0, a.width)) for a in axes}
    return {a.name: np.concatenate([p[a.name] for p in parts], axis=0) for a in axes}


def count(values: dict[str, F64]) -> int:
    """The number of points of a sample."""
    return next((len(v) for v in values.values()), 0)


def point_text(values: dict[str, F64], i: int, names: list[str] | None = None) -> str:
    """Point `i` of a sample as `d = 350, phi = -0.5236` (array ports as lists)."""
    parts = []
    for name in names or list(values):
        v = values[name][i]
        if np.ndim(v) == 0:
            parts.append(f"{name} = {float(v):.6g}")
        else:
            parts.append(f"{name} = [{', '.join(f'{float(e):.6g}' for e in v)}]")
    return ", ".join(parts)
