"""The public Python API: thin wrappers that chain the stages.

    model = fuzzydsl.load("models/target_flc.fz")       # text -> tree -> IR -> checked IR
    compiled = fuzzydsl.compile(model)                  # checked IR -> plans
    out = compiled.evaluate(d=[120.0], phi=[0.3])       # {"VR": array, "VL": array}

Every stage is also public on its own (`parser`, `lower`, `loader`, `checks`, `compiler`,
`evaluate`); the CLI is a layer over these same functions.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import ir
from .batch import check_input_names
from .checks import check_model
from .compiler import compile_controller
from .diagnostics import Diagnostic, DiagnosticSink, FuzzyDslError, SourceCache
from .evaluate import evaluate_plan
from .loader import load_files
from .plan import ControllerPlan
from .slots import SlotTable, collect_slots

if TYPE_CHECKING:
    from .graph_compiler import GraphPlan

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class LoadedModel:
    """A checked model with its tunable slots and the warnings found while checking it."""

    ir: ir.Model
    slots: SlotTable
    warnings: list[Diagnostic] = field(default_factory=list)
    sources: SourceCache = field(default_factory=SourceCache)

    @property
    def path(self) -> str:
        return self.ir.root


def load(path: str | os.PathLike[str], *, text: str | None = None) -> LoadedModel:
    """Parse, lower and check a model file and its imports; raise FuzzyDslError on errors."""
    sink = DiagnosticSink()
    result = load_files(path, sink, text=text)
    if result.model is not None:
        check_model(result.model, sink)
    if sink.errors or result.model is None:
        raise FuzzyDslError(sink.sorted() or [])
    return LoadedModel(result.model, collect_slots(result.model), sink.warnings,
                       result.sources)


# Python and NumPy numbers (bool is an int): a single sample skips broadcasting's cost.
_SCALARS = (float, int, np.floating, np.integer)


def _as_batch(values: Mapping[str, ArrayLike], names: tuple[str, ...], what: str) -> F64:
    """The named inputs as one (N, len(names)) float array, broadcast together."""
    check_input_names(names, values, what)
    row = [values[n] for n in names]
    if row and all(isinstance(v, _SCALARS) for v in row):
        return np.array([row], dtype=np.float64)
    cols = np.broadcast_arrays(*(np.atleast_1d(np.asarray(values[n], dtype=np.float64))
                                 for n in names))
    return np.stack(cols, axis=-1).reshape(-1, len(names))


@dataclass(frozen=True)
class CompiledController:
    """A compiled controller: `evaluate(**inputs)` gives {output: (N,) array}."""

    plan: ControllerPlan
    slots: SlotTable

    @property
    def inputs(self) -> tuple[str, ...]:
        return self.plan.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        return self.plan.outputs

    def evaluate_array(self, x: ArrayLike, slots: ArrayLike | None = None,
                       backend: str = "numpy") -> F64:
        """Outputs (N, O) for inputs (N, n_in); `slots` (S,) or (N, S) override tunables.

        `backend`: "numpy", "numba" (needs the [fast] extra) or "auto".
        """
        s = finite_slots(slots, self.slots)
        if backend != "numpy":
            from .backend import controller_evaluator_for

            return controller_evaluator_for(self.plan, backend)(x, s)
        return evaluate_plan(self.plan, np.asarray(x, dtype=np.float64), s)

    def evaluate(self, slots: ArrayLike | None = None, backend: str = "numpy",
                 **inputs: ArrayLike) -> dict[str, F64]:
        """{output: (N,)} for named input arrays (broadcast together)."""
        x = _as_batch(inputs, self.plan.inputs, f"controller '{self.plan.name}'")
        y = self.evaluate_array(x, slots, backend)
        return {name: y[:, o] for o, name in enumerate(self.plan.outputs)}


@dataclass(frozen=True)
class CompiledModel:
    """Every controller and system of a model, compiled."""

    model: LoadedModel
    controllers: dict[str, CompiledController]
    systems: dict[str, GraphPlan]
    main: str | None

    @property
    def slots(self) -> SlotTable:
        return self.model.slots

    def controller(self, name: str | None = None) -> CompiledController:
        name = name or self.main
        if name not in self.controllers:
            raise KeyError(f"no controller '{name}'")
        return self.controllers[name]

    def main_evaluator(self) -> CompiledController | GraphPlan:
        """The main system (or controller) of the root file."""
        if self.main in self.systems:
            return self.systems[self.main]
        return self.controller()

    def evaluate(self, slots: ArrayLike | None = None, backend: str = "numpy",
                 **inputs: ArrayLike) -> dict[str, F64]:
        """Evaluate the main system or controller on named input arrays."""
        main = self.main_evaluator()
        if isinstance(main, CompiledController):
            return main.evaluate(slots, backend, **inputs)
        from .backend import system_evaluator_for

        return system_evaluator_for(main, backend)(finite_slots(slots, self.slots), **inputs)


def finite_slots(slots: ArrayLike | None, table: SlotTable) -> F64 | None:
    """`slots` as floats; a NaN or infinite value is refused, naming its slot.

    Non-finite slot values would not fail loudly later: they turn outputs into NaN.
    """
    if slots is None:
        return None
    s = np.asarray(slots, dtype=np.float64)
    bad = np.argwhere(~np.isfinite(s))
    if len(bad):
        where = tuple(int(i) for i in bad[0])
        column = where[-1] if where else 0
        name = table.slots[column].name if column < len(table.slots) else f"#{column}"
        row = f" (sample {where[0]})" if len(where) > 1 else ""
        raise ValueError(f"slot '{name}'{row} is {float(s[where])!r}; slot values must be "
                         "finite numbers")
    return s


def compile(model: LoadedModel) -> CompiledModel:  # shadows the builtin: the API verb
    """Compile every controller (and system) of a checked model into plans."""
    from .graph_compiler import compile_system

    sink = DiagnosticSink()
    controllers: dict[str, CompiledController] = {}
    for name in model.ir.controllers:
        plan = compile_controller(model.ir, name, model.slots, sink)
        if plan is not None:
            controllers[name] = CompiledController(plan, model.slots)
    systems: dict[str, GraphPlan] = {}
    if not sink.errors:
        for name in model.ir.systems:
            g = compile_system(model.ir, name, {k: c.plan for k, c in controllers.items()},
                               model.slots, sink)
            if g is not None:
                systems[name] = g
    sink.raise_if_errors()
    return CompiledModel(model, controllers, systems, model.ir.main)
