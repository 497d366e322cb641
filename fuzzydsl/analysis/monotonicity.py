"""Monotonicity of tables along each axis, and of controller outputs along each input.

An axis along which most (more than half) of the non-constant lines rise, or most fall,
is taken to be meant monotone: the lines that go the other way are reported, with the
steps that break the direction. An axis with no such majority, where some line both rises
and falls (the V of a steering table along the angle, or a table scrambled by tuning), is
not monotone by design or by drift: a table's is noted, not warned about.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..compiler.plan import ControllerPlan
from ..lang import ir
from .completeness import points_per_axis, sample_budget, sample_grid

F64 = np.ndarray
OUTPUT_BUDGET = 10_000


@dataclass(frozen=True)
class Break:
    """One step against the axis's direction: from index `i` to `i + 1` along the axis."""

    where: tuple[int, ...]  # the line: indices of the other axes (the axis itself is -1)
    i: int
    before: float
    after: float


@dataclass(frozen=True)
class AxisReport:
    axis: int
    direction: str | None  # "rises" / "falls"; None: not meant monotone
    lines: int  # non-constant lines
    breaks: list[Break]
    turning: int = 0  # lines that both rise and fall


def axis_report(values: F64, axis: int, tol: float = 0.0) -> AxisReport:
    """Classify the lines of `values` (NaN: an empty cell, skipped) along `axis`."""
    moved = np.moveaxis(values, axis, -1)
    kinds: list[tuple[tuple[int, ...], str, list[tuple[int, float, float]]]] = []
    for where in itertools.product(*(range(n) for n in moved.shape[:-1])):
        line = moved[where]
        idx = np.flatnonzero(~np.isnan(line))
        steps = [(int(a), float(line[a]), float(line[b]))
                 for a, b in itertools.pairwise(idx)]
        up = any(after - before > tol for _, before, after in steps)
        down = any(before - after > tol for _, before, after in steps)
        if up or down:
            kind = "both" if up and down else ("rises" if up else "falls")
            kinds.append((tuple(where), kind, steps))
    rising = sum(k == "rises" for _, k, _ in kinds)
    falling = sum(k == "falls" for _, k, _ in kinds)
    direction = None
    if rising > len(kinds) / 2:
        direction = "rises"
    elif falling > len(kinds) / 2:
        direction = "falls"
    breaks: list[Break] = []
    if direction is not None:
        sign = 1.0 if direction == "rises" else -1.0
        for where, kind, steps in kinds:
            if kind != direction:
                breaks += [Break(where, i, b, a) for i, b, a in steps if sign * (a - b) < -tol]
    turning = sum(k == "both" for _, k, _ in kinds)
    return AxisReport(axis, direction, len(kinds), breaks, turning)


def table_values(model: ir.Model, table: ir.Table) -> F64 | None:
    """The table's cells as numbers over its header labels (NaN: empty); None if unknown.

    Labelled cells read their value set's numbers; Mamdani output terms their position
    among the output variable's terms (declared in rising order, as a rule).
    """
    shape = tuple(len(table.labels[a]) for a in table.axes)
    values = np.full(shape, np.nan)
    pos = [{label: i for i, label in enumerate(table.labels[a])} for a in table.axes]
    consts = model.const_sets.get(table.value_set) if table.value_set else None
    var = model.variables.get(table.value_set) if table.value_set else None
    for cell in table.cells:
        if cell.empty:
            continue
        try:
            at = tuple(p[k] for p, k in zip(pos, cell.key, strict=True))
        except KeyError:
            return None
        if cell.value is not None:
            values[at] = cell.value.value
        elif consts is not None and (c := consts.get(cell.label or "")) is not None:
            values[at] = c.value.value
        elif var is not None and cell.label in var.term_names():
            values[at] = var.term_names().index(cell.label)
        else:
            owners = [s.get(cell.label or "") for s in model.const_sets.values()]
            found = [c for c in owners if c is not None]
            if not found:
                return None
            values[at] = found[0].value.value
    return values


@dataclass(frozen=True)
class OutputReport:
    output: str
    input: str
    report: AxisReport
    axes: list[F64]  # the sample points along each input


def output_monotonicity(evaluate: object, plan: ControllerPlan) -> list[OutputReport]:
    """Each output along each input, on a regular grid (`evaluate`: x (N, n_in) -> (N, O))."""
    budget = sample_budget(plan, OUTPUT_BUDGET)
    x = sample_grid(plan, budget)
    n_in = len(plan.inputs)
    per = points_per_axis(budget, n_in)
    axes = [np.linspace(plan.input_lo[j], plan.input_hi[j], per) for j in range(n_in)]
    y = evaluate(x)  # type: ignore[operator]
    out: list[OutputReport] = []
    for o, name in enumerate(plan.outputs):
        grid = y[:, o].reshape((per,) * n_in)
        span = float(np.nanmax(grid) - np.nanmin(grid)) if grid.size else 0.0
        for j in range(n_in):
            rep = axis_report(grid, j, tol=1e-9 * (span + 1.0))
            out.append(OutputReport(name, plan.inputs[j], rep, axes))
    return out
