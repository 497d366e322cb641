"""The genes an optimiser searches when slots are constrained, and how they decode to slots.

A tie makes its slots one gene. An order relation (`monotone`) is kept by construction: a
gene vector decodes to slot values that satisfy every relation exactly, whatever the genes,
so the GA, CMA-ES or any other search never sees an infeasible individual, and there is no
penalty to tune. The decoding, gene by gene in an order where each gene comes after those it
must not fall below:

    up[g]   = max(gene[g], up[p] for every p that must be <= g)     (forward pass)
    down[g] = min(gene[g], down[s] for every s that must be >= g)   (backward pass)
    value[g] = (up[g] + down[g]) / 2

Both passes satisfy every relation, and so does their mean (floating-point rounding is
monotone). Genes that already satisfy the relations decode to themselves, so the model's
own values seed generation 0 exactly; and the mean of the two repairs keeps a random
individual from drifting up (as the forward pass alone would) or down. Chosen over a base
value plus non-negative increments, whose base gene moves a whole column at once and whose
sum must be squeezed into the bounds.

Each gene's bounds are its slots' bounds narrowed by the fixed cells it is ordered against
(a non-tunable cell of a monotone column), carried along the relations, so that a gene
inside its bounds stays inside them through both passes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..lang.constraints import SlotConstraints
from ..lang.slots import SlotTable

F64 = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Genome:
    """Genes for slots `indices`: `decode` gives their values, `encode` the genes back."""

    indices: tuple[int, ...]  # the slots decoded: the selection and every slot tied to it
    gene_of: NDArray[np.intp]  # the gene of each slot of `indices`
    lower: F64  # bounds of each gene
    upper: F64
    order: tuple[int, ...]  # the genes, each after every gene it must not fall below
    below: tuple[tuple[int, ...], ...]  # per gene, the genes that must be <= it
    above: tuple[tuple[int, ...], ...]  # per gene, the genes that must be >= it

    @property
    def size(self) -> int:
        return len(self.lower)

    def decode(self, genes: F64) -> F64:
        """Slot values, shape (P, len(indices)), of genes of shape (P, size)."""
        x = np.clip(np.asarray(genes, dtype=np.float64), self.lower, self.upper)
        up = x.copy()
        for g in self.order:
            for p in self.below[g]:
                np.maximum(up[:, g], up[:, p], out=up[:, g])
        down = x.copy()
        for g in reversed(self.order):
            for s in self.above[g]:
                np.minimum(down[:, g], down[:, s], out=down[:, g])
        values = (up + down) / 2.0
        return values[:, self.gene_of]

    def encode(self, values: F64) -> F64:
        """The genes of slot values (one row, in `indices` order) that satisfy the
        constraints: each gene takes the value of its first slot."""
        _, first = np.unique(self.gene_of, return_index=True)
        return np.asarray(values, dtype=np.float64)[first]


def genome_for(constraints: SlotConstraints, slots: SlotTable, selected: list[int]) -> Genome:
    """The genome of the slots `selected` (closed under ties) under `constraints`.

    A relation with a slot outside the decoded ones holds that slot at its current value,
    as a fixed cell is held.
    """
    chosen = set(selected)
    for group in constraints.ties:
        if chosen.intersection(group):
            chosen.update(group)
    indices = tuple(sorted(chosen))
    position = {slot: k for k, slot in enumerate(indices)}
    gene_of = list(range(len(indices)))
    for group in constraints.ties:
        if group[0] in position:
            for slot in group:
                gene_of[position[slot]] = position[group[0]]
    # Renumber genes 0..G-1 in order of their first slot.
    first = sorted(set(gene_of))
    renumber = {g: k for k, g in enumerate(first)}
    gene_of = [renumber[g] for g in gene_of]
    size = len(first)
    lower = np.array([slots.slots[indices[g]].lo for g in first], dtype=np.float64)
    upper = np.array([slots.slots[indices[g]].hi for g in first], dtype=np.float64)
    values = slots.values
    below: list[set[int]] = [set() for _ in range(size)]
    above: list[set[int]] = [set() for _ in range(size)]

    def gene(end: int | float) -> int | float:
        """The gene of a relation's end, or the fixed value it stands for."""
        if isinstance(end, int):
            return gene_of[position[end]] if end in position else float(values[end])
        return end

    for rel in constraints.order:
        low, high = gene(rel.low), gene(rel.high)
        if isinstance(low, int) and isinstance(high, int):
            if low != high:
                below[high].add(low)
                above[low].add(high)
        elif isinstance(high, int):
            lower[high] = max(lower[high], low)
        elif isinstance(low, int):
            upper[low] = min(upper[low], high)
    order = _topological(below, above)
    for g in order:  # a gene is at least as high as anything below it ...
        for p in below[g]:
            lower[g] = max(lower[g], lower[p])
    for g in reversed(order):  # ... and at most as high as anything above it
        for s in above[g]:
            upper[g] = min(upper[g], upper[s])
    return Genome(indices, np.array(gene_of, dtype=np.intp), lower, upper, tuple(order),
                  tuple(tuple(sorted(b)) for b in below), tuple(tuple(sorted(a)) for a in above))


def _topological(below: list[set[int]], above: list[set[int]]) -> list[int]:
    """The genes in an order where each comes after all genes below it (Kahn's algorithm;
    the relations were checked to have no cycle when the model loaded)."""
    waiting = [len(b) for b in below]
    ready = [g for g, n in enumerate(waiting) if n == 0]
    out: list[int] = []
    while ready:
        g = ready.pop(0)
        out.append(g)
        for s in sorted(above[g]):
            waiting[s] -= 1
            if waiting[s] == 0:
                ready.append(s)
    if len(out) != len(below):  # pragma: no cover - refused by fuzzydsl.lang.constraints
        raise ValueError("the order relations go round")
    return out


@dataclass(frozen=True, eq=False)
class SearchSpace:
    """What the optimiser searches for the slots `indices`: the slots themselves when no
    constraint touches them (the arrays the GA always had), else the genes of `genome`."""

    indices: list[int]
    lower: F64
    upper: F64
    genome: Genome | None

    def genes(self, values: F64) -> F64:
        """The genes of one row of slot values (in `indices` order)."""
        return values if self.genome is None else self.genome.encode(values)

    def values(self, genes: F64) -> F64:
        """Slot values, shape (P, len(indices)), of a population of genes (P, size)."""
        return genes if self.genome is None else self.genome.decode(genes)

    def value(self, genes: F64) -> F64:
        """The slot values of one individual."""
        return self.values(np.asarray(genes)[None, :])[0]


def search_space(constraints: SlotConstraints, slots: SlotTable, selected: list[int]
                 ) -> SearchSpace:
    """The search space of the slots `selected` under the model's constraints."""
    touched = set(selected)
    relevant = any(touched.intersection(g) for g in constraints.ties) or any(
        (isinstance(o.low, int) and o.low in touched)
        or (isinstance(o.high, int) and o.high in touched) for o in constraints.order)
    if not relevant:
        return SearchSpace(selected, slots.lower[selected], slots.upper[selected], None)
    genome = genome_for(constraints, slots, selected)
    return SearchSpace(list(genome.indices), genome.lower, genome.upper, genome)
