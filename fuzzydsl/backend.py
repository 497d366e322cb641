"""Backend selection: NumPy always; numba when installed (`pip install .[fast]`).

The `*_for` functions give one callable per backend with the NumPy evaluator's signature,
so a caller picks the backend once and never branches again.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .diagnostics import Diagnostic, FuzzyDslError, Severity

if TYPE_CHECKING:
    from .graph_compiler import GraphPlan
    from .plan import ControllerPlan
    from .sim.closed_loop import SimResult

F64 = NDArray[np.float64]
BACKENDS = ("numpy", "numba", "auto")


def numba_available() -> bool:
    """True when numba can be imported."""
    return importlib.util.find_spec("numba") is not None


def require_numba() -> None:
    """Raise a clear error when the numba backend is asked for but not installed."""
    if not numba_available():
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "backend", "the numba backend needs numba: "
            "pip install 'fuzzydsl[fast]' (or use --backend numpy)", None)])


def choose(backend: str) -> str:
    """Resolve 'auto' to 'numba' when installed, else 'numpy'; check explicit choices."""
    if backend not in BACKENDS:
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "backend", f"unknown backend '{backend}': choose one of "
            f"{', '.join(BACKENDS)}", None)])
    if backend == "auto":
        return "numba" if numba_available() else "numpy"
    if backend == "numba":
        require_numba()
    return backend


def controller_evaluator_for(plan: ControllerPlan, backend: str
                             ) -> Callable[[ArrayLike, ArrayLike | None], F64]:
    """`f(x (N, n_in), slots)` -> (N, O) on the chosen backend."""
    if choose(backend) == "numba":
        from .numba_backend import compile_controller_kernel

        return compile_controller_kernel(plan)
    from .evaluate import evaluate_plan

    def numpy_evaluator(x: ArrayLike, slots: ArrayLike | None = None) -> F64:
        s = None if slots is None else np.asarray(slots, dtype=np.float64)
        return evaluate_plan(plan, np.asarray(x, dtype=np.float64), s)

    return numpy_evaluator


def system_evaluator_for(graph: GraphPlan, backend: str) -> Callable[..., dict[str, F64]]:
    """`f(slots=None, *, probes=False, **inputs)` -> {output: (N,)}, as GraphPlan.evaluate."""
    if choose(backend) == "numba":
        from .numba_backend import compile_graph_kernel

        return compile_graph_kernel(graph)
    return graph.evaluate


def closed_loop_for(backend: str) -> Callable[..., SimResult]:
    """`f(compiled, scenarios, *, slots, dt, t_max, record, robot, progress)` -> SimResult."""
    if choose(backend) == "numba":
        from .numba_backend import simulate_compiled

        return simulate_compiled
    from .sim.runner import run_scenarios

    return run_scenarios


__all__ = ["BACKENDS", "choose", "closed_loop_for", "controller_evaluator_for",
           "numba_available", "require_numba", "system_evaluator_for"]
