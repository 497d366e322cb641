"""fuzzydsl: a declarative language and compiler for fuzzy inference systems."""

from .api import CompiledController, CompiledModel, LoadedModel, compile, load
from .lang.diagnostics import Diagnostic, FuzzyDslError, Span

__all__ = [
    "CompiledController", "CompiledModel", "Diagnostic", "FuzzyDslError", "LoadedModel",
    "Span", "compile", "load",
]
__version__ = "0.1.0"
