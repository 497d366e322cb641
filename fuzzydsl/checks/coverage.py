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
            xs = x[:, 0][gap]
            sink.warning("coverage", f"input '{var.name}' is uncovered on "
                         f"[{xs.min():.4g}, {xs.max():.4g}]: every term's membership is below "
                         f"{THRESHOLD:g} there, so no rule can fire", var.span,
                         "widen the terms or add one")
