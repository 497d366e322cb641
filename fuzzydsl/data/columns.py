"""A model's main system, or one of its controllers, as a function of named data columns.

`eval` and `tune --data` see a model as a table: the columns it reads (a system's indexed
input `d_o[1..8]` as the columns `d_o[1]` .. `d_o[8]`), the columns it adds, and one batch
function from an (N, columns) array (and optionally a slot vector) to (N, outputs).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import api
from ..compiler.plan import ControllerPlan
from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity, did_you_mean

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Evaluator:
    """What `eval` evaluates: its input columns, output columns and a batch function."""

    name: str
    columns: tuple[str, ...]  # data columns read, in order
    outputs: tuple[str, ...]
    # (N, len(columns)) and a slot vector (None: the model's values) -> (N, len(outputs))
    run: Callable[[F64, F64 | None], F64]
    plan: ControllerPlan | None = None  # a controller's plan (None for a system)


def evaluator_for(compiled: api.CompiledModel, controller: str | None, backend: str
                  ) -> Evaluator:
    """The named controller, or the model's main system or controller, as an Evaluator."""
    if controller is not None:
        if controller not in compiled.controllers:
            hint = did_you_mean(controller, compiled.controllers)
            raise _error(f"no controller '{controller}' in {compiled.model.path}"
                         + (f"; {hint}" if hint else
                            f"; it has {', '.join(compiled.controllers) or 'none'}"))
        return _controller(compiled.controllers[controller], backend)
    if compiled.main is None or (compiled.main not in compiled.systems
                                 and compiled.main not in compiled.controllers):
        raise _error(f"{compiled.model.path} has no controller or system to evaluate")
    main = compiled.main_evaluator()
    if isinstance(main, api.CompiledController):
        return _controller(main, backend)
    from ..backends.selection import system_evaluator_for

    graph = main
    f = system_evaluator_for(graph, backend)
    columns: list[str] = []
    widths: list[tuple[str, int | None, int]] = []
    for spec in graph.inputs:
        if spec.lo is None or spec.hi is None:
            columns.append(spec.name)
            widths.append((spec.name, None, 1))
        else:
            columns.extend(f"{spec.name}[{i}]" for i in range(spec.lo, spec.hi + 1))
            widths.append((spec.name, spec.lo, spec.width))

    def run(x: F64, slots: F64 | None = None) -> F64:
        inputs: dict[str, F64] = {}
        at = 0
        for name, lo, width in widths:
            inputs[name] = x[:, at] if lo is None else x[:, at:at + width]
            at += width
        out = f(slots, **inputs)
        return np.stack([np.broadcast_to(np.asarray(out[o], dtype=np.float64), (len(x),))
                         for o in graph.outputs], axis=1)

    return Evaluator(graph.name, tuple(columns), tuple(graph.outputs), run)


def _controller(c: api.CompiledController, backend: str) -> Evaluator:
    def run(x: F64, slots: F64 | None = None) -> F64:
        return c.evaluate_array(x, slots, backend=backend)

    return Evaluator(c.plan.name, c.inputs, c.outputs, run, c.plan)


def _error(message: str) -> FuzzyDslError:
    return FuzzyDslError([Diagnostic(Severity.ERROR, "eval", message, None)])
