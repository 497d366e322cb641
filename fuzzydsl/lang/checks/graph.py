"""Checks on controller graphs: names, loops, arity, indices, units and ranges."""

from __future__ import annotations

from ..diagnostics import DiagnosticSink
from ..graph import ResolvedSystem, resolve_system
from ..ir import Model


def check_systems(model: Model, sink: DiagnosticSink) -> dict[str, ResolvedSystem]:
    """Resolve every system (the resolver reports each problem it meets): those that
    resolve, by name, for the graph compiler, so no system is resolved twice."""
    resolved = {}
    for name, system in model.systems.items():
        if (r := resolve_system(model, system, sink)) is not None:
            resolved[name] = r
    return resolved
