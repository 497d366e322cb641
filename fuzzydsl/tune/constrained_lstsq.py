"""Least squares in the genes of tuning constraints: ties summed, order kept exactly.

`tune --data` solves the consequents of a weighted Sugeno controller by least squares
(`fuzzydsl.tune.least_squares`). Under `tie` and `monotone` those consequents are the genes
of a `Genome`: a tie is one gene, so the tied slots' columns of the linear map are summed
into one column; a monotone relation `gene[p] <= gene[q]` is a linear inequality. The
solve is then a convex quadratic programme,

    min |A E z - y|^2 + ridge |E z - prior|^2   subject to   lower <= z <= upper,
                                                              z[p] <= z[q] for each relation,

E the 0/1 matrix that gives each slot its gene. It is solved exactly (to rounding) by a
primal active-set method. The cumulative-increments reparametrisation (z = base + sum of
non-negative steps) is not used: it keeps the order as box bounds, but turns the upper
bound of the last cell of a line into a bound on a sum, which no box-bounded solver keeps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .genome import Genome
from .least_squares import Solver, bvls, cross

F64 = NDArray[np.float64]

# A step shorter than this (relative to the values' scale) is no step: the point is the
# minimum on its working set.
STEP_TOLERANCE = 1e-11


def gene_solver(genome: Genome, free: list[int] | tuple[int, ...], ridge: float = 0.0
                ) -> Solver:
    """The solver `fit_linear_slots` takes for the slots `free` under `genome` (ridge
    pulling toward their current values, as the unconstrained solve does)."""
    slots = np.asarray(free, dtype=np.int64)

    def solve(a: F64, y: F64, weights: F64 | None, current: F64) -> F64:
        return gene_lstsq(a, y, genome, slots, current, ridge=ridge, weights=weights)

    return solve


def gene_lstsq(a: F64, y: F64, genome: Genome, slots: NDArray[np.int64], start: F64, *,
               ridge: float = 0.0, prior: F64 | None = None,
               weights: F64 | None = None) -> F64:
    """The values of `slots` (the columns of `a`, each one of `genome.indices`) that best fit
    `y` while keeping the genome's ties, order relations and bounds; `start` holds their
    current values (they keep the constraints, as every model that loads does)."""
    position = {s: k for k, s in enumerate(genome.indices)}
    genes = genome.gene_of[[position[int(s)] for s in slots]]
    spread = np.zeros((len(slots), genome.size))  # E: slot k takes gene genes[k]
    spread[np.arange(len(slots)), genes] = 1.0
    a = np.asarray(a, dtype=np.float64) @ spread  # tied columns summed
    y = np.asarray(y, dtype=np.float64)
    if weights is not None:
        w = np.sqrt(np.asarray(weights, dtype=np.float64))
        a, y = a * w[:, None], y * w
    gram = cross(a, a)
    rhs = a.T @ y
    if ridge > 0:
        p = np.asarray(start if prior is None else prior, dtype=np.float64)
        gram = gram + ridge * np.diag(spread.sum(axis=0))
        rhs = rhs + ridge * (spread.T @ p)
    pairs = [(p, g) for g in range(genome.size) for p in genome.below[g]]
    z0 = _genes_of(genome, slots, np.asarray(start, dtype=np.float64))
    if pairs:
        z = ordered_qp(gram, rhs, genome.lower, genome.upper, pairs, z0)
    else:
        z = bvls(gram, rhs, genome.lower, genome.upper, 10 * genome.size + 10)
    # Through the decoding: values that keep the relations come back as they are, and a
    # rounding error of the solve cannot leave a relation broken by an ulp.
    values = genome.decode(z[None, :])[0]
    return values[[position[int(s)] for s in slots]]


def _genes_of(genome: Genome, slots: NDArray[np.int64], values: F64) -> F64:
    """The genes of slot values given in `slots` order, made feasible by the decoding."""
    full = np.zeros(len(genome.indices))
    position = {s: k for k, s in enumerate(genome.indices)}
    full[[position[int(s)] for s in slots]] = values
    return genome.encode(genome.decode(genome.encode(full)[None, :])[0])


def ordered_qp(gram: F64, rhs: F64, lower: F64, upper: F64, pairs: list[tuple[int, int]],
               start: F64, max_iterations: int | None = None) -> F64:
    """argmin 0.5 z'Gz - rhs'z over lower <= z <= upper and z[p] <= z[q] for (p, q) in
    `pairs`, from the feasible point `start` (Nocedal & Wright's primal active set,
    algorithm 16.3). Every iterate is feasible, so a run cut short still keeps the
    constraints; G may be singular (a rule that never fires), as least squares gives it."""
    n = len(start)
    rows: list[F64] = []
    bounds: list[float] = []
    for i in range(n):  # -z_i <= -lower_i and z_i <= upper_i
        for sign, b in ((-1.0, -lower[i]), (1.0, upper[i])):
            if np.isfinite(b):
                r = np.zeros(n)
                r[i] = sign
                rows.append(r)
                bounds.append(float(b))
    for p, q in pairs:
        r = np.zeros(n)
        r[p], r[q] = 1.0, -1.0
        rows.append(r)
        bounds.append(0.0)
    c, d = np.array(rows).reshape(-1, n), np.array(bounds)
    x = np.array(start, dtype=np.float64)
    scale = max(1.0, float(np.max(np.abs(x), initial=0.0)), float(np.max(np.abs(c @ x - d),
                                                                           initial=0.0)))
    working: list[int] = []
    for _ in range(max_iterations or 20 * (n + len(d)) + 20):
        g = gram @ x - rhs
        aw = c[working]
        k = len(working)
        kkt = np.zeros((n + k, n + k))
        kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = gram, aw.T, aw
        sol = np.linalg.lstsq(kkt, np.concatenate([-g, np.zeros(k)]), rcond=None)[0]
        step, multipliers = sol[:n], sol[n:]
        if np.max(np.abs(step), initial=0.0) <= STEP_TOLERANCE * scale:
            if k == 0 or multipliers.min() >= -STEP_TOLERANCE * scale:
                break
            working.pop(int(np.argmin(multipliers)))  # leave the face it pulls away from
            continue
        # The longest step toward the working set's minimum that keeps every constraint.
        toward = c @ step
        slack = d - c @ x
        alpha, blocking = 1.0, -1
        for i in np.flatnonzero(toward > STEP_TOLERANCE * scale).tolist():
            if i in working:
                continue
            t = max(0.0, float(slack[i])) / float(toward[i])
            if t < alpha:
                alpha, blocking = t, i
        x = x + alpha * step
        if blocking >= 0:
            working.append(blocking)
            _snap(x, c[blocking], d[blocking])
    # Steps within the working set move its variables by rounding errors: clipped here,
    # and the order restored exactly by the genome's decoding in `gene_lstsq`.
    return np.clip(x, lower, upper)


def _snap(x: F64, row: F64, bound: float) -> None:
    """Put `x` exactly on the constraint it just reached (the step lands an ulp off)."""
    touched = np.flatnonzero(row)
    if len(touched) == 1:
        x[touched[0]] = bound * row[touched[0]]  # the row is +-1 on one variable
    else:
        x[touched] = x[touched].mean()  # z_p = z_q
