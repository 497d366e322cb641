"""A compiled model in closed loop with a `Plant`: the batch behind `run` and `tune --plant`.

Variants are rows of slot values (a population), as in `runner.run_scenarios`; the model's
main system (or controller) reads the plant's `inputs` by name and drives its `outputs`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..backends.systems import GraphPlan
from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from .plant import Controller, Plant, PlantError, PlantRun, PlantScenarios, run_plant

if TYPE_CHECKING:  # for annotations only
    from ..compiled import CompiledModel

F64 = NDArray[np.float64]


def _fail(message: str) -> FuzzyDslError:
    return FuzzyDslError([Diagnostic(Severity.ERROR, "plant", message, None)])


def ports(compiled: CompiledModel) -> tuple[list[str], list[str]]:
    """The main evaluator's input and output names."""
    main = compiled.main_evaluator()
    names = [i.name for i in main.inputs] if isinstance(main, GraphPlan) else list(main.inputs)
    return names, list(main.outputs)


def check_ports(compiled: CompiledModel, plant: Plant) -> None:
    """Raise a one-line error when the plant cannot drive the model's main system."""
    inputs, outputs = ports(compiled)
    what = f"'{compiled.main}'"
    unfed = [n for n in inputs if n not in plant.inputs]
    if unfed:
        raise _fail(f"plant '{plant.name}' observes {', '.join(plant.inputs) or 'nothing'}; "
                    f"{what} also needs input {', '.join(unfed)}")
    unknown = [n for n in plant.inputs if n not in inputs]
    if unknown:
        raise _fail(f"plant '{plant.name}' observes {', '.join(unknown)}, which {what} has "
                    f"no input for (its inputs: {', '.join(inputs)})")
    missing = [n for n in plant.outputs if n not in outputs]
    if missing:
        raise _fail(f"plant '{plant.name}' takes {', '.join(missing)}, which {what} does "
                    f"not output (its outputs: {', '.join(outputs)})")


def model_controller(compiled: CompiledModel, slots: F64 | None, n_scenarios: int
                     ) -> Controller:
    """The batch's controller; `slots` (V, S) gives variant v's tunables to its episodes."""
    main = compiled.main_evaluator()
    rows = None
    if slots is not None:
        s = np.asarray(slots, dtype=np.float64)
        rows = s if s.ndim == 1 else np.repeat(s, n_scenarios, axis=0)

    def controller(observed: Mapping[str, F64]) -> Mapping[str, F64]:
        values: dict[str, Any] = dict(observed)
        return main.evaluate(rows, **values)

    return controller


def run_on_plant(
    compiled: CompiledModel,
    plant: Plant,
    scenarios: PlantScenarios,
    *,
    slots: F64 | None = None,
    dt: float | None = None,
    t_max: float | None = None,
    record: bool = True,
) -> PlantRun:
    """Every row of `slots` (or the model as written) on every scenario, with the plant.

    Raises FuzzyDslError (one line) when the plant breaks during the run.
    """
    n_variants = 1
    if slots is not None and np.asarray(slots).ndim == 2:
        n_variants = np.asarray(slots).shape[0]
    controller = model_controller(compiled, slots, len(scenarios.rows))
    try:
        return run_plant(plant, controller, scenarios, n_variants=n_variants, dt=dt,
                         t_max=t_max, record=record)
    except PlantError as exc:
        raise _fail(str(exc)) from None
