"""Checks on Sugeno consequent values against the universe of the output they set.

A value beyond ±MAX_MAGNITUDE is an error: the weighted sum over the rules could overflow.

A value outside its output's universe is legal (nothing clamps a Sugeno output) but is
almost always a slip: a cell of 1e300 in an output declared [0, 1]. So it is a warning,
at the value, or at the constant's definition when a constant is used.
"""

from __future__ import annotations

import math

from ..diagnostics import DiagnosticSink, Span
from ..ir import (
    ConstSet,
    Controller,
    LabelConsequent,
    Model,
    Num,
    RuleBlock,
    ValueConsequent,
    Variable,
)
from ..lower import MAX_MAGNITUDE


def check_consequents(model: Model, sink: DiagnosticSink) -> None:
    """Warn about every Sugeno consequent value outside its output's universe."""
    for ctrl in model.controllers.values():
        for port in ctrl.outputs:
            if ctrl.kind_of(port.name) != "sugeno":
                continue
            var = model.variables.get(port.var)
            if var is None or not _finite_universe(var):
                continue
            default = ctrl.defaults.get(port.name)
            if default is not None:
                _value(default, default.span, var, sink)
            _tables(model, ctrl, port.name, var, sink)
            for block in ctrl.rule_blocks:
                _rules(model, block, port.name, var, sink)


def _finite_universe(var: Variable) -> bool:
    lo, hi = var.lo.value, var.hi.value
    return math.isfinite(lo) and math.isfinite(hi) and lo < hi


def _outside(value: float, var: Variable) -> bool:
    return math.isfinite(value) and not var.lo.value <= value <= var.hi.value


def _universe(var: Variable) -> str:
    return f"[{var.lo.value:g}, {var.hi.value:g}]"


def _too_large(value: float, span: Span | None, sink: DiagnosticSink) -> bool:
    if math.isfinite(value) and abs(value) > MAX_MAGNITUDE:
        sink.error("range", f"the value {value:g} is too large: a consequent lies within "
                   f"±{MAX_MAGNITUDE:g}, so that the sum over the rules stays finite", span)
        return True
    return False


def _value(num: Num, span: Span | None, var: Variable, sink: DiagnosticSink) -> None:
    if _too_large(num.value, span, sink):
        return
    if _outside(num.value, var):
        sink.warning("range", f"the value {num.value:g} lies outside the universe "
                     f"{_universe(var)} of output '{var.name}'", span,
                     f"widen the universe of '{var.name}' or change the value")


def _const(consts: ConstSet | None, label: str, var: Variable, sink: DiagnosticSink) -> None:
    const = consts.get(label) if consts is not None else None
    if const is None or _too_large(const.value.value, const.span, sink):
        return
    if _outside(const.value.value, var):
        sink.warning("range", f"constant '{const.name}' ({const.value.value:g}), a value of "
                     f"output '{var.name}', lies outside its universe {_universe(var)}",
                     const.span,
                     f"widen the universe of '{var.name}' or change the constant")


def _tables(model: Model, ctrl: Controller, output: str, var: Variable,
            sink: DiagnosticSink) -> None:
    for use in ctrl.tables:
        table = model.tables.get(use.table)
        if use.output != output or table is None:
            continue
        consts = model.const_sets.get(table.value_set) if table.value_set else None
        for cell in table.cells:
            if cell.value is not None:
                _value(cell.value, cell.span, var, sink)
            elif cell.label is not None:
                _const(consts, cell.label, var, sink)


def _rules(model: Model, block: RuleBlock, output: str, var: Variable,
           sink: DiagnosticSink) -> None:
    named = model.const_sets.get(block.value_set) if block.value_set else None
    for rule in block.rules:
        for c in rule.consequents:
            if c.output != output:
                continue  # (a first-order consequent's value depends on the inputs)
            if isinstance(c, ValueConsequent):
                _value(c.value, c.value.span, var, sink)
            elif isinstance(c, LabelConsequent):
                consts = named
                if consts is None and block.value_set is None:
                    owners = [s for s in model.const_sets.values() if s.get(c.label)]
                    consts = owners[0] if len(owners) == 1 else None
                _const(consts, c.label, var, sink)
