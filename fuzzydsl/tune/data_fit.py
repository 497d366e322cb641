"""Fitting a model to a data set: the consequents by least squares, the rest by the GA.

The slots to tune split in two. Those the outputs are linear in (table cells, rule
consequents, defaults of a weighted-average Sugeno controller) are solved exactly by
bounded least squares; those they are not (membership parameters, rule weights) are
searched by the GA, with the least-squares solve inside every evaluation: ANFIS's hybrid
forward pass, with the paper's GA in place of gradient descent. With no nonlinear slot the
fit is one solve, no search at all.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..backends.evaluate import sugeno_linear_map
from ..compiler.plan import ControllerPlan
from ..lang.constraints import SlotConstraints
from .constrained_lstsq import gene_solver
from .genome import Genome
from .least_squares import LinearMap, NotLinear, fit_linear_slots, linear_map, loss

F64 = NDArray[np.float64]

LOSSES = ("mse", "mae", "max")


@dataclass(frozen=True)
class DataSet:
    """Inputs (N, columns) and the observed outputs (N, O) that a fit compares with."""

    x: F64
    observed: F64  # NaN where a row has no observation of that output
    outputs: tuple[int, ...]  # which of the evaluator's outputs each observed column is


@dataclass(frozen=True)
class FitProblem:
    """The model as a function of its slots, a training set and the slots to tune."""

    run: Callable[[F64, F64 | None], F64]  # (x, slot vector) -> (N, all outputs)
    train: DataSet
    values: F64  # every slot's current value
    lower: F64  # every slot's bounds
    upper: F64
    linear: tuple[int, ...]  # slot indices solved by least squares
    searched: tuple[int, ...]  # slot indices searched by the GA
    loss: str = "mse"
    weights: F64 | None = None  # per observed output
    ridge: float = 0.0
    plan: ControllerPlan | None = None  # when a controller: its linear map is computed
    # The ties and order relations among the linear slots (None: no constraint touches them).
    linear_genome: Genome | None = None

    def predict(self, data: DataSet, slots: F64) -> F64:
        """The evaluator's outputs that `data` observes, (N, O)."""
        return self.run(data.x, slots)[:, list(data.outputs)]

    def score(self, data: DataSet, slots: F64) -> float:
        """The loss on `data`, rows without an observation of an output left out of it."""
        p = self.predict(data, slots)
        if not np.isnan(data.observed).any():
            return loss(p, data.observed, self.loss, self.weights)
        per = [loss(p[m, [k]], data.observed[m, [k]], self.loss)
               for k in range(p.shape[1]) for m in [~np.isnan(data.observed[:, k])]]
        w = np.ones(len(per)) if self.weights is None else self.weights
        return float(np.sum(w * np.array(per)) / np.sum(w))

    def solve(self, searched_values: F64 | None = None) -> F64:
        """Every slot: the searched ones as given, the linear ones solved for them."""
        s = self.values.copy()
        if searched_values is not None:
            s[list(self.searched)] = searched_values
        if not self.linear:
            return s
        lin = list(self.linear)
        d = self.train
        return fit_linear_slots(lambda v: self.predict(d, v), s, lin, self.lower[lin],
                                self.upper[lin], d.observed, ridge=self.ridge,
                                output_weights=self.weights, known=self.known_map(s),
                                solver=self.solver())

    def solver(self) -> Callable[[F64, F64, F64 | None, F64], F64] | None:
        """The constrained solve of the linear slots, or None for the plain bounded one."""
        if self.linear_genome is None:
            return None
        return gene_solver(self.linear_genome, self.linear, self.ridge)

    def known_map(self, slots: F64) -> LinearMap | None:
        """The linear slots' map at `slots` from the controller's plan, for the observed
        outputs; None when there is no plan or it does not give one (then it is probed)."""
        if self.plan is None:
            return None
        d = self.train
        found = sugeno_linear_map(self.plan, d.x, slots, list(self.linear))
        if found is None:
            return None
        a, b = found
        n = len(d.x)
        rows = np.concatenate([np.arange(o * n, (o + 1) * n) for o in d.outputs])
        return LinearMap(a[rows], b[rows], np.asarray(self.linear, dtype=np.int64))

    def cost(self, population: F64) -> F64:
        """The GA's cost of each row of searched values: the loss after the linear solve."""
        return np.array([self.score(self.train, self.solve(row)) for row in population])


def split_linear(run: Callable[[F64, F64 | None], F64], data: DataSet, values: F64,
                 lower: F64, upper: F64, indices: Sequence[int],
                 plan: ControllerPlan | None = None) -> tuple[list[int], list[int]]:
    """(slots the outputs are linear in, the others) among `indices`.

    With a controller's `plan`, read off it when every slot is a consequent or default
    (linear in a zero-order weighted Sugeno controller) or a membership parameter (never
    linear); otherwise, or for another plan, each slot is probed through `run`.
    """
    known = _split_by_plan(plan, data, values, indices) if plan is not None else None
    if known is not None:
        return known
    linear = list(indices)
    while linear:
        try:
            linear_map(lambda v: run(data.x, v)[:, list(data.outputs)], values, linear,
                       lo=lower[linear], hi=upper[linear])
            break
        except NotLinear as exc:
            bent = set(exc.slots)
            linear = [i for i in linear if i not in bent]
    return linear, [i for i in indices if i not in linear]


def split_constrained(constraints: SlotConstraints, linear: Sequence[int],
                      searched: Sequence[int]) -> tuple[list[int], list[int]]:
    """`split_linear`'s split moved so that no constraint joins a solved slot to a searched
    one: a tie holding slots of both kinds, or a linear slot ordered against a searched one,
    is searched (by the optimiser, in the genes) rather than solved."""
    solved, other = set(linear), set(searched)
    moved = True
    while moved:
        moved = False
        for group in constraints.ties:
            if solved.intersection(group) and not solved.issuperset(group):
                solved.difference_update(group)
                other.update(g for g in group if g in linear)
                moved = True
        for rel in constraints.order:
            ends = [e for e in (rel.low, rel.high) if isinstance(e, int)]
            if any(e in solved for e in ends) and any(e in other for e in ends):
                other.update(e for e in ends if e in solved)
                solved.difference_update(ends)
                moved = True
    return sorted(solved), sorted(other)


def _split_by_plan(plan: ControllerPlan, data: DataSet, values: F64, indices: Sequence[int]
                   ) -> tuple[list[int], list[int]] | None:
    """`split_linear` read off the plan's slot targets, or None when it cannot tell."""
    tgt = plan.slot_target
    if tgt is None:
        return None
    outputs = set(tgt.cons_slot.tolist()) | set(tgt.default_slot.tolist())
    params = set(tgt.param_slot.tolist())
    # A slot that lands on a consequent and on a membership parameter is neither.
    if any((i in outputs) == (i in params) for i in indices):
        return None
    linear = [i for i in indices if i in outputs]
    # The plan is a zero-order weighted Sugeno one exactly when it gives the map.
    if linear and sugeno_linear_map(plan, data.x[:1], values, linear) is None:
        return None
    return linear, [i for i in indices if i not in outputs]
