"""The compiled objects: a checked model with its slots, and its compiled controllers and
systems. Below the API: the simulators and the numba backend name these, and the
API (`fuzzydsl.load`, `fuzzydsl.compile`) builds them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .backends.evaluate import evaluate_plan
from .backends.selection import controller_evaluator_for, system_evaluator_for
from .backends.systems import GraphPlan
from .compiler.batch import check_input_names
from .compiler.plan import ControllerPlan
from .lang import ir
from .lang.diagnostics import Diagnostic, SourceCache
from .lang.graph import ResolvedSystem
from .lang.slots import SlotTable

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class LoadedModel:
    """A checked model with its tunable slots and the warnings found while checking it."""

    ir: ir.Model
    slots: SlotTable
    warnings: list[Diagnostic] = field(default_factory=list)
    sources: SourceCache = field(default_factory=SourceCache)
    # Each system resolved once, by the checks; the graph compiler reads it.
    resolved: dict[str, ResolvedSystem] = field(default_factory=dict)

    @property
    def path(self) -> str:
        return self.ir.root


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
