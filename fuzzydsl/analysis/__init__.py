"""Static analysis of a model (`fuzzydsl check`): rule conflicts, unused declarations,
completeness, monotonicity and output bounds, as positioned warnings plus the figures.

Works on the loaded IR and the compiled plans; evaluates through the compiled objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..compiled import CompiledModel
from ..lang import ir
from ..lang.diagnostics import Diagnostic, Severity, Span
from ..lang.wording import plural
from .bounds import SystemBounds, controller_bounds, sample_system
from .completeness import Completeness, completeness, sample_budget, sample_grid
from .monotonicity import axis_report, output_monotonicity, table_values
from .rulebase import rule_conflicts, unused

THRESHOLD = 1e-3
MAX_BREAKS_SHOWN = 3
# Inputs sampled (seeded) beside each interval bound: is its excess reached?
SAMPLES = 2000


@dataclass
class Report:
    """What `check` found: the warnings, and the figures behind them."""

    diagnostics: list[Diagnostic] = field(default_factory=list)
    completeness: list[dict[str, Any]] = field(default_factory=list)
    bounds: list[dict[str, Any]] = field(default_factory=list)
    monotonicity: list[dict[str, Any]] = field(default_factory=list)

    def warn(self, code: str, message: str, span: Span | None, hint: str | None = None) -> None:
        self.diagnostics.append(Diagnostic(Severity.WARNING, code, message, span, hint))


def _g(v: float) -> str:
    return f"{v:.4g}"


def _at(at: dict[str, float]) -> str:
    return ", ".join(f"{k} = {_g(v)}" for k, v in at.items()) or "everywhere"


def _completeness(report: Report, model: ir.Model, compiled: CompiledModel,
                  threshold: float) -> dict[str, dict[str, bool]]:
    idle: dict[str, dict[str, bool]] = {}
    for name, cc in compiled.controllers.items():
        ctrl = model.controllers[name]
        results: list[Completeness] = completeness(cc.plan)
        idle[name] = {}
        for c in results:
            for o in c.outputs:
                idle[name][o] = c.minimum <= 0.0
            report.completeness.append({
                "controller": name, "outputs": list(c.outputs), "minimum": c.minimum,
                "at": c.at, "exact": c.exact, "samples": c.samples})
            if c.minimum < threshold:
                outs = ", ".join(f"'{o}'" for o in c.outputs)
                how = "" if c.exact else f" (lowest of {c.samples} grid samples; it may be " \
                    "lower between them)"
                report.warn("incomplete",
                            f"controller '{name}': the rules of {outs} fire with a total "
                            f"strength of only {c.minimum:.3g} at {_at(c.at)}, below "
                            f"{threshold:g}{how}", ctrl.span,
                            "add rules or widen terms there; the default answers where none "
                            "fires")
    return idle


def _break_text(names: list[list[str]], axis: int, b: Any) -> str:
    def cell(i: int) -> str:
        key = [names[k][w] for k, w in enumerate((*b.where[:axis], i, *b.where[axis:]))]
        return "(" + ", ".join(key) + ")"
    return f"{cell(b.i)} {_g(b.before)} -> {cell(b.i + 1)} {_g(b.after)}"


def _tables(report: Report, model: ir.Model) -> None:
    for table in model.tables.values():
        values = table_values(model, table)
        if values is None:
            continue
        names = [table.labels[a] for a in table.axes]
        for k, axis in enumerate(table.axes):
            rep = axis_report(values, k)
            report.monotonicity.append({
                "table": table.name, "axis": axis, "direction": rep.direction,
                "breaks": len(rep.breaks), "turning_lines": rep.turning,
                "lines": rep.lines})
            if rep.direction is None and rep.turning:
                report.diagnostics.append(Diagnostic(
                    Severity.NOTE, "non-monotone-axis",
                    f"table '{table.name}' is not monotone along '{axis}': "
                    f"{rep.turning} of {plural(rep.lines, 'line')} both rise and fall",
                    table.span))
            if not rep.breaks:
                continue
            shown = "; ".join(_break_text(names, k, b) for b in rep.breaks[:MAX_BREAKS_SHOWN])
            more = len(rep.breaks) - MAX_BREAKS_SHOWN
            tail = f" and {more} more" if more > 0 else ""
            report.warn("non-monotone-table",
                        f"table '{table.name}' mostly {rep.direction} along '{axis}', but "
                        f"{plural(len(rep.breaks), 'step')} "
                        f"{'go' if len(rep.breaks) > 1 else 'goes'} the other way: "
                        f"{shown}{tail}", table.span)


def _outputs(report: Report, model: ir.Model, compiled: CompiledModel) -> None:
    for name, cc in compiled.controllers.items():
        ctrl = model.controllers[name]
        for r in output_monotonicity(cc.evaluate_array, cc.plan):
            rep = r.report
            report.monotonicity.append({
                "controller": name, "output": r.output, "input": r.input,
                "direction": rep.direction, "breaks": len(rep.breaks)})
            if not rep.breaks:
                continue
            j = cc.plan.inputs.index(r.input)
            b = rep.breaks[0]
            point = [*list(b.where[:j]), b.i, *list(b.where[j:])]
            at = ", ".join(f"{n} = {_g(float(r.axes[k][point[k]]))}"
                           for k, n in enumerate(cc.plan.inputs) if k != j)
            x0, x1 = float(r.axes[j][b.i]), float(r.axes[j][b.i + 1])
            report.warn("non-monotone-output",
                        f"controller '{name}': '{r.output}' mostly {rep.direction} along "
                        f"'{r.input}', but not on {plural(len(rep.breaks), 'sampled step')}"
                        f": e.g. {_g(b.before)} at "
                        f"{r.input} = {_g(x0)} -> {_g(b.after)} at {r.input} = {_g(x1)}"
                        + (f" ({at})" if at else ""), ctrl.span)


def _universe(model: ir.Model, var: str) -> tuple[float, float]:
    v = model.variables[var]
    return (v.lo.value, v.hi.value)


def _bounds(report: Report, model: ir.Model, compiled: CompiledModel,
            idle: dict[str, dict[str, bool]]) -> None:
    for name, cc in compiled.controllers.items():
        ctrl = model.controllers[name]
        y = cc.evaluate_array(sample_grid(cc.plan, sample_budget(cc.plan, SAMPLES)))
        for o, (port, iv) in enumerate(zip(ctrl.outputs,
                                           controller_bounds(cc.plan, idle.get(name, {})),
                                           strict=True)):
            seen = _extremes(y[:, o])
            _compare(report, f"controller '{name}'", port.name, port.var, iv, seen,
                     _universe(model, port.var), port.span or ctrl.span)
    for name, graph in compiled.systems.items():
        system = model.systems[name]
        sb = SystemBounds(graph, system, model, idle)
        spans = {a.name: a.span for a in system.assigns}
        sampled = sample_system(graph, system, model, SAMPLES)
        for sport in system.outputs:
            iv = sb.signals.get(sport.name, (float("-inf"), float("inf")))
            y = sampled[sport.name]
            _compare(report, f"system '{name}'", sport.name, sport.var, iv,
                     _extremes(y), _universe(model, sport.var),
                     spans.get(sport.name) or sport.span)


def _extremes(y: np.ndarray) -> tuple[float, float]:
    """The least and greatest sampled value, NaN left out (`default nan` where no rule
    fires); NaN, NaN when every sample is NaN."""
    real = y[~np.isnan(y)]
    return (float(real.min()), float(real.max())) if real.size else (math.nan, math.nan)


def _compare(report: Report, owner: str, output: str, var: str, iv: tuple[float, float],
             seen: tuple[float, float], universe: tuple[float, float],
             span: Span | None) -> None:
    report.bounds.append({"owner": owner, "output": output, "lo": iv[0], "hi": iv[1],
                          "sampled": list(seen), "universe": list(universe)})
    if iv[0] < universe[0] or iv[1] > universe[1]:
        # The samples say whether the interval's excess is reached, or only not excluded.
        out = seen[0] < universe[0] or seen[1] > universe[1]
        said = "reach" if out else "stay within"
        report.warn("output-bound",
                    f"{owner}: output '{output}' can reach [{_g(iv[0])}, {_g(iv[1])}] "
                    f"(interval bound), outside its universe '{var}' "
                    f"[{_g(universe[0])}, {_g(universe[1])}]; {SAMPLES} sampled inputs "
                    f"{said} [{_g(seen[0])}, {_g(seen[1])}]", span,
                    "widen the universe, or bound the output (e.g. clip())")


def analyse(compiled: CompiledModel, threshold: float = THRESHOLD,
            all_files: bool = False) -> Report:
    """Every analysis of `fuzzydsl check`, in its order."""
    model = compiled.model.ir
    report = Report()
    report.diagnostics += rule_conflicts(model)
    report.diagnostics += unused(model, all_files)
    idle = _completeness(report, model, compiled, threshold)
    _tables(report, model)
    _outputs(report, model, compiled)
    _bounds(report, model, compiled, idle)
    return report


__all__ = ["THRESHOLD", "Report", "analyse"]
