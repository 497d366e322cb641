"""Coverage: warn where some point of an input universe has every term nearly zero."""

from __future__ import annotations

import math

import numpy as np

from ..diagnostics import DiagnosticSink
from ..ir import Model
from ..membership import SHAPES, evaluate

THRESHOLD = 1e-3
SAMPLES = 2001


def check_coverage(model: Model, sink: DiagnosticSink) -> None:
    """No rule could fire where every term of an input is below 1e-3: say where."""
    for var in model.variables.values():
        if var.role != "input" or not var.terms or var.broken_terms:
            continue
        lo, hi = var.lo.value, var.hi.value
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            continue
        values = [[p.value for p in t.params] for t in var.terms]
        if any(t.shape not in SHAPES or SHAPES[t.shape].validate(v)
               for t, v in zip(var.terms, values, strict=True)):
            continue  # invalid parameters are reported by lowering
        x = np.linspace(lo, hi, SAMPLES)[:, None]
        best = np.zeros(SAMPLES)
        for term, params in zip(var.terms, values, strict=True):
            mu = evaluate(term.shape, x, np.asarray([params], dtype=np.float64))[:, 0]
            best = np.maximum(best, np.nan_to_num(mu))
        gap = best < THRESHOLD
        if gap.any():
            where = " and ".join(f"[{a:.4g}, {b:.4g}]" if a != b else f"{a:.4g}"
                                 for a, b in _runs(x[:, 0], gap))
            sink.warning("coverage", f"input '{var.name}' is uncovered on {where}: every "
                         f"term's membership is below {THRESHOLD:g} there, so no rule can fire",
                         var.span, "widen the terms or add one")


def _runs(x: np.ndarray, gap: np.ndarray, shown: int = 3) -> list[tuple[float, float]]:
    """The intervals of `x` where `gap` holds, each run of samples apart (the first few)."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], gap.astype(np.int8), [0]))))
    return [(float(x[a]), float(x[b - 1])) for a, b in zip(edges[::2], edges[1::2],
                                                            strict=True)][:shown]
