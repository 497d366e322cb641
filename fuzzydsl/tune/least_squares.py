"""Consequents fitted by least squares: the exact half of ANFIS-style hybrid learning.

A Sugeno controller whose outputs are weighted averages (or sums) of its rules' consequents
is linear in those consequents once the memberships are fixed: y = A s + b, where A holds
the normalised firing strengths and b what the other (fixed) numbers contribute. So the
consequent slots that best fit a data set are one bounded least-squares solve, no search.

The map (A, b) is read from the compiled evaluator itself, by evaluating it at the current
slot values and at one unit change of each slot; no evaluator internals are needed, and a
slot that does not enter linearly (a membership parameter, a rule weight, a Mamdani
output) is found by checking the map at a random point, and refused.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

# The map must reproduce the evaluator at a random point to this relative tolerance
# (rounding in a weighted average is a few ulps; a nonlinear slot misses by far more).
LINEAR_RTOL = 1e-9


class NotLinear(ValueError):
    """The outputs are not affine in these slots; `slots` names the slots at fault."""

    def __init__(self, slots: Sequence[int]) -> None:
        super().__init__(f"outputs are not linear in slots {list(slots)}")
        self.slots = list(slots)


@dataclass(frozen=True)
class LinearMap:
    """y = A @ s[free] + b over a data set: A (N*O, K), b (N*O,), rows output-major."""

    a: F64
    b: F64
    free: I64  # the slot indices the columns of A stand for


def linear_map(evaluate: Callable[[F64], F64], slots: F64, free: Sequence[int],
               *, rng: np.random.Generator | None = None,
               lo: F64 | None = None, hi: F64 | None = None) -> LinearMap:
    """The affine map from the `free` slots to the outputs (N, O) that `evaluate` gives.

    `evaluate(slot_vector) -> (N, O)`. Columns come from moving each free slot alone
    across its range (`lo`..`hi`, default the current value +- 1); the map is then
    checked at a random point of the ranges (the fixed slots as in `slots`), and
    `NotLinear` names the slots that do not enter linearly.
    """
    s0 = np.array(slots, dtype=np.float64)
    idx = np.asarray(free, dtype=np.int64)
    # Probe from the point of each free slot's range nearest zero, one slot at a time to
    # the far end of its range: with cells in [0, hi] a column is then one slot's output
    # alone, without cancellation between two evaluations, and no slot leaves its range.
    low = s0[idx] - 1.0 if lo is None else np.asarray(lo, dtype=np.float64)
    high = s0[idx] + 1.0 if hi is None else np.asarray(hi, dtype=np.float64)
    start = np.clip(0.0, low, high)
    far = np.where(np.abs(high - start) >= np.abs(low - start), high, low)
    origin = s0.copy()
    origin[idx] = start
    base = np.asarray(evaluate(origin), dtype=np.float64)
    flat = base.T.reshape(-1)
    cols = np.zeros((base.size, len(idx)))
    for k, j in enumerate(idx):
        if far[k] == start[k]:
            continue  # a slot fixed by its bounds moves nothing
        s = origin.copy()
        s[j] = far[k]
        cols[:, k] = (np.asarray(evaluate(s), dtype=np.float64).T.reshape(-1) - flat) / (
            far[k] - start[k])
    m = LinearMap(cols, flat - cols @ start, idx)
    _check(m, evaluate, origin, far, rng or np.random.default_rng(0))
    return m


def _check(m: LinearMap, evaluate: Callable[[F64], F64], origin: F64, far: F64,
           rng: np.random.Generator) -> None:
    """Raise NotLinear unless the map predicts `evaluate` at a random point of the ranges;
    name the slots along whose own line through that point the outputs bend (all of them
    when none does, as for a product of two slots)."""
    idx = m.free
    start = origin[idx]
    point = start + rng.uniform(0.0, 1.0, len(idx)) * (far - start)

    def outputs(values: F64) -> F64:
        s = origin.copy()
        s[idx] = values
        return np.asarray(evaluate(s), dtype=np.float64).T.reshape(-1)

    def close(got: F64, want: F64) -> bool:
        scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
        return bool(np.allclose(got, want, rtol=LINEAR_RTOL, atol=LINEAR_RTOL * scale,
                                equal_nan=True))

    if close(outputs(point), m.a @ point + m.b):
        return
    bent = []
    for k in range(len(idx)):
        ends = []
        for v in (start[k], far[k], (start[k] + far[k]) / 2):
            p = point.copy()
            p[k] = v
            ends.append(outputs(p))
        if not close(ends[2], (ends[0] + ends[1]) / 2):
            bent.append(int(idx[k]))
    raise NotLinear(bent or [int(j) for j in idx])


# OpenBLAS runs a product on one thread when m * n * k is at most 65536 * 4 (its
# GEMM_MULTITHREAD_THRESHOLD). On a busy machine its threads wait on each other: a.T @ a
# for a (20000, 70) took 2.2 s on the 2 shared cores of the bench machine, against 0.09 s
# in blocks of rows that each stay under the threshold. Python's loop over the blocks
# costs microseconds each.
SINGLE_THREAD_WORK = 65536 * 4


def cross(a: F64, b: F64) -> F64:
    """a.T @ b for tall a (N, K) and b (N, M), summed over blocks of rows small enough
    for one BLAS thread (see SINGLE_THREAD_WORK)."""
    n, k = a.shape
    m = b.shape[1]
    rows = max(1, SINGLE_THREAD_WORK // max(1, k * m))
    if rows >= n:
        return a.T @ b
    out = np.zeros((k, m))
    for start in range(0, n, rows):
        out += a[start:start + rows].T @ b[start:start + rows]
    return out


def bounded_lstsq(a: F64, y: F64, lo: F64, hi: F64, *, ridge: float = 0.0,
                  prior: F64 | None = None, weights: F64 | None = None,
                  max_iterations: int | None = None) -> F64:
    """argmin over lo <= x <= hi of sum(w (a x - y)^2) + ridge * |x - prior|^2.

    Bounded-variable least squares (Stark & Parker's BVLS): an active set of variables
    held at a bound, the others solved by ordinary least squares; a variable is freed
    when the gradient says the objective falls by moving it inward, and bound when a
    step would take it outside. Exact (to rounding) in a finite number of steps. Every
    step works on the K x K normal equations, formed once: a data set of 10^4 rows costs
    one product, not one least-squares solve per step.
    """
    a = np.asarray(a, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    n = a.shape[1]
    if weights is not None:
        w = np.sqrt(np.asarray(weights, dtype=np.float64))
        a, y = a * w[:, None], y * w
    gram = cross(a, a)
    rhs = a.T @ y  # a matrix-vector product: BLAS runs it on one thread
    if ridge > 0:
        p = np.zeros(n) if prior is None else np.asarray(prior, dtype=np.float64)
        gram = gram + ridge * np.eye(n)
        rhs = rhs + ridge * p
    return bvls(gram, rhs, lo, hi, max_iterations or 10 * n + 10)


def bvls(gram: F64, rhs: F64, lo: F64, hi: F64, max_iterations: int) -> F64:
    """BVLS on the normal equations gram x = rhs (see `bounded_lstsq`)."""
    x = np.clip(np.linalg.lstsq(gram, rhs, rcond=None)[0], lo, hi)
    at_lo, at_hi = x <= lo, x >= hi
    free = ~(at_lo | at_hi)
    for _ in range(max_iterations):
        # Solve for the free variables with the bound ones held, and step toward it.
        while free.any():
            fi, bi = np.flatnonzero(free), np.flatnonzero(~free)
            b = rhs[fi] - gram[np.ix_(fi, bi)] @ x[bi]
            z = np.linalg.lstsq(gram[np.ix_(fi, fi)], b, rcond=None)[0]
            if np.all((z > lo[fi]) & (z < hi[fi])):
                x[fi] = z
                break
            # The largest step from x toward z within the bounds; who reaches one is bound.
            d = z - x[fi]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(d < 0, (lo[fi] - x[fi]) / d,
                             np.where(d > 0, (hi[fi] - x[fi]) / d, np.inf))
            alpha = min(1.0, float(np.min(t)))
            x[fi] += alpha * d
            hit = fi[t <= alpha]
            down = d[t <= alpha] < 0
            at_lo[hit], at_hi[hit] = down, ~down
            x[hit] = np.where(down, lo[hit], hi[hit])
            free[hit] = False
        # Optimal when no bound variable would lower the objective by moving inward.
        g = rhs - gram @ x  # minus half the gradient of |a x - y|^2
        scale = max(1.0, float(np.max(np.abs(g), initial=0.0)))
        want = np.where(at_lo, g, np.where(at_hi, -g, 0.0))
        want[free] = 0.0
        best = int(np.argmax(want))
        if want[best] <= 1e-12 * scale:
            return x
        free[best], at_lo[best], at_hi[best] = True, False, False
    return x


def loss(predicted: F64, observed: F64, kind: str = "mse",
         weights: F64 | None = None) -> float:
    """The loss between (N, O) predictions and observations, each output weighted."""
    err = np.asarray(predicted, dtype=np.float64) - np.asarray(observed, dtype=np.float64)
    w = np.ones(err.shape[1]) if weights is None else np.asarray(weights, dtype=np.float64)
    if kind == "mse":
        per = np.mean(err**2, axis=0)
    elif kind == "mae":
        per = np.mean(np.abs(err), axis=0)
    elif kind == "max":
        per = np.max(np.abs(err), axis=0)
    else:
        raise ValueError(f"unknown loss '{kind}': choose mse, mae or max")
    return float(np.sum(w * per) / np.sum(w))


# A least-squares solver of the linear slots: (A, y, row weights or None, the slots'
# current values) -> their fitted values. `fuzzydsl.tune.constrained_lstsq` gives one that
# keeps tuning constraints.
Solver = Callable[[F64, F64, F64 | None, F64], F64]


def fit_linear_slots(evaluate: Callable[[F64], F64], slots: F64, free: Sequence[int],
                     lo: F64, hi: F64, observed: F64, *, ridge: float = 0.0,
                     output_weights: F64 | None = None, known: LinearMap | None = None,
                     solver: Solver | None = None) -> F64:
    """The slot vector with `free` slots fitted to `observed` (N, O) by bounded least
    squares (mse, outputs weighted; ridge pulls toward the current values). `known` is
    the map when the caller has it (`evaluate.sugeno_linear_map`); else it is probed.
    `solver` replaces the bounded solve (it then owns the bounds and the ridge)."""
    s0 = np.array(slots, dtype=np.float64)
    m = known if known is not None else linear_map(evaluate, s0, free, lo=lo, hi=hi)
    obs = np.asarray(observed, dtype=np.float64)
    n = obs.shape[0]
    w = None
    if output_weights is not None:
        w = np.repeat(np.asarray(output_weights, dtype=np.float64), n)
    rows = obs.T.reshape(-1) - m.b
    keep = np.isfinite(rows)  # a missing observation drops its row, not the fit
    kept = None if w is None else w[keep]
    if solver is None:
        x = bounded_lstsq(m.a[keep], rows[keep], lo, hi, ridge=ridge, prior=s0[m.free],
                          weights=kept)
    else:
        x = solver(m.a[keep], rows[keep], kept, s0[m.free])
    out = s0.copy()
    out[m.free] = x
    return out
