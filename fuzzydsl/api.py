"""The public Python API: thin wrappers that chain the stages.

    model = fuzzydsl.load("models/target_flc.fz")       # text -> tree -> IR -> checked IR
    compiled = fuzzydsl.compile(model)                  # checked IR -> plans
    out = compiled.evaluate(d=[120.0], phi=[0.3])       # {"VR": array, "VL": array}

Every stage is also public on its own (`parser`, `lower`, `loader`, `checks`, `compiler`,
`evaluate`); the CLI is a layer over these same functions.
"""

from __future__ import annotations

import os

from .backends.systems import GraphPlan, compile_system
from .compiled import CompiledController, CompiledModel, LoadedModel
from .compiler.controllers import compile_controller
from .lang.checks import check_model
from .lang.diagnostics import DiagnosticSink, FuzzyDslError
from .lang.loader import load_files
from .lang.slots import collect_slots


def load(path: str | os.PathLike[str], *, text: str | None = None) -> LoadedModel:
    """Parse, lower and check a model file and its imports; raise FuzzyDslError on errors."""
    sink = DiagnosticSink()
    result = load_files(path, sink, text=text)
    resolved = check_model(result.model, sink) if result.model is not None else {}
    if sink.errors or result.model is None:
        raise FuzzyDslError(sink.sorted() or [])
    return LoadedModel(result.model, collect_slots(result.model), sink.warnings,
                       result.sources, resolved)


def compile(model: LoadedModel) -> CompiledModel:  # shadows the builtin: the API verb
    """Compile every controller (and system) of a checked model into plans."""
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
                               model.slots, sink, model.resolved.get(name))
            if g is not None:
                systems[name] = g
    sink.raise_if_errors()
    return CompiledModel(model, controllers, systems, model.ir.main)


__all__ = ["CompiledController", "CompiledModel", "LoadedModel", "compile", "load"]
