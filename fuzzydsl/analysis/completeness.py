"""Completeness: the smallest total firing strength over a controller's input space.

Exact (to the precision of a refined 1-D search) for an output fed by one full product
grid of unit-weight rules: there the total is the product over the grid's inputs of the
sum of their terms' memberships, so its minimum is the product of the 1-D minima.
Elsewhere a dense grid sample, which can miss a narrower gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..backends.evaluate import clamp_inputs, firing, memberships
from ..compiler.plan import ControllerPlan, GridBlock
from ..lang.operators import TNorm

F64 = np.ndarray
SAMPLE_BUDGET = 40_000
MIN_SAMPLES = 1_000
FIRING_BUDGET = 5_000_000  # samples x rules evaluated at most (beyond MIN_SAMPLES)
BLOCK_VALUES = 2_000_000  # firing strengths held at once
LINE_SAMPLES = 4001


@dataclass(frozen=True)
class Completeness:
    """The least total firing strength of the rules feeding `outputs`, and where."""

    outputs: tuple[str, ...]
    minimum: float
    at: dict[str, float]  # input -> value; inputs the rules do not read are left out
    exact: bool
    samples: int  # 0 when exact


def output_rules(plan: ControllerPlan, o: int) -> np.ndarray:
    """Indices of the rules that give output `o` a value."""
    if plan.kind_of(o) in ("mamdani", "tsukamoto"):
        return np.flatnonzero(plan.cons_term[:, o] >= 0)
    return np.flatnonzero(plan.cons_mask[:, o])


def _grid_terms(plan: ControllerPlan, block: GridBlock, j: int) -> list[int]:
    cells = int(np.prod(block.shape))
    lits = plan.clause_lits[block.rule_start:block.rule_start + cells].ravel()
    lits = lits[lits < plan.n_terms]
    return sorted({int(t) for t in lits if plan.term_input[t] == j})


def _line_sum(plan: ControllerPlan, j: int, terms: list[int], x: F64) -> F64:
    grid = np.tile(plan.input_lo, (x.shape[0], 1))
    grid[:, j] = x
    return memberships(plan, grid, plan.term_params)[:, terms].sum(axis=1)


def _line_minimum(plan: ControllerPlan, j: int, terms: list[int]) -> tuple[float, float]:
    """(min, argmin) over input j's universe of the summed memberships of `terms`."""
    lo, hi = float(plan.input_lo[j]), float(plan.input_hi[j])
    x = np.linspace(lo, hi, LINE_SAMPLES)
    s = _line_sum(plan, j, terms, x)
    i = int(np.argmin(s))
    a, b = x[max(i - 1, 0)], x[min(i + 1, len(x) - 1)]
    best_x, best = float(x[i]), float(s[i])
    for _ in range(60):  # golden-section refinement inside the bracketing samples
        m1, m2 = b - 0.618 * (b - a), a + 0.618 * (b - a)
        f1, f2 = _line_sum(plan, j, terms, np.array([m1, m2]))
        if f1 < f2:
            b = m2
        else:
            a = m1
        for xv, fv in ((m1, f1), (m2, f2)):
            if fv < best:
                best_x, best = float(xv), float(fv)
    return best, best_x


def _exact(plan: ControllerPlan, rules: np.ndarray) -> tuple[float, dict[str, float]] | None:
    if plan.and_code != TNorm.PRODUCT or not np.all(plan.rule_weight[rules] == 1.0):
        return None
    for block in plan.grid_blocks:
        cells = int(np.prod(block.shape))
        if np.array_equal(rules, np.arange(block.rule_start, block.rule_start + cells)):
            total, at = 1.0, {}
            for j in block.inputs:
                m, x = _line_minimum(plan, j, _grid_terms(plan, block, j))
                total *= m
                at[plan.inputs[j]] = x
            return total, at
    return None


def sample_budget(plan: ControllerPlan, wanted: int) -> int:
    """Fewer samples for a large rule base: a sample costs one firing per rule."""
    return max(MIN_SAMPLES, min(wanted, FIRING_BUDGET // max(plan.n_rules, 1)))


def points_per_axis(budget: int, n_in: int) -> int:
    """Points per input of a regular grid of at most `budget` points (at least 2)."""
    return max(2, int(budget ** (1.0 / max(n_in, 1)) + 1e-9))


def sample_grid(plan: ControllerPlan, budget: int = SAMPLE_BUDGET) -> F64:
    """A regular grid over the input universes, at most `budget` points, (N, n_in)."""
    n_in = len(plan.inputs)
    per = points_per_axis(budget, n_in)
    axes = [np.linspace(plan.input_lo[j], plan.input_hi[j], per) for j in range(n_in)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=-1)


def _firing_rows(plan: ControllerPlan, x: F64) -> F64:
    """Firing strengths (N, R) at inputs x, computed in blocks of rows (memory bound)."""
    rows = max(1, BLOCK_VALUES // max(plan.n_rules, 1))
    parts = []
    for a in range(0, x.shape[0], rows):
        xc = clamp_inputs(plan, x[a:a + rows])
        parts.append(firing(plan, memberships(plan, xc, plan.term_params), plan.rule_weight))
    return np.concatenate(parts, axis=0)


def completeness(plan: ControllerPlan) -> list[Completeness]:
    """One result per group of outputs fed by the same rules."""
    groups: dict[tuple[int, ...], list[str]] = {}
    for o, name in enumerate(plan.outputs):
        groups.setdefault(tuple(output_rules(plan, o).tolist()), []).append(name)
    results: list[Completeness] = []
    x = fire = None
    for rule_tuple, names in groups.items():
        rules = np.array(rule_tuple, dtype=np.int64)
        exact = _exact(plan, rules) if rules.size else None
        if exact is not None:
            results.append(Completeness(tuple(names), exact[0], exact[1], True, 0))
            continue
        if x is None:
            x = sample_grid(plan, sample_budget(plan, SAMPLE_BUDGET))
            fire = _firing_rows(plan, x)
        assert fire is not None
        total = fire[:, rules].sum(axis=1) if rules.size else np.zeros(x.shape[0])
        i = int(np.argmin(total))
        results.append(Completeness(tuple(names), float(total[i]),
                                    {n: float(x[i, j]) for j, n in enumerate(plan.inputs)},
                                    False, int(x.shape[0])))
    return results
