"""Tuning constraints against the model: tables, shapes, bounds and starting values."""

from __future__ import annotations

from ..constraints import resolve_constraints
from ..diagnostics import DiagnosticSink
from ..ir import Model
from ..slots import collect_slots


def check_constraints(model: Model, sink: DiagnosticSink) -> None:
    """Report every `tie` or `monotone` statement the model cannot satisfy."""
    if not model.constraints:
        return
    _, problems = resolve_constraints(model, collect_slots(model))
    sink.extend(problems)
