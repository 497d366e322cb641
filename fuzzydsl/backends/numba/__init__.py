"""The numba backend: kernels generated from plans, compiled once and cached on disk.

    kernel = compile_controller_kernel(plan)      # kernel(x (N, n_in), slots) -> (N, O)
    gk = compile_graph_kernel(graph_plan)         # gk(slots, **inputs) -> {output: (N,)}
    text = emit_numba_source(plan_or_graph)       # the generated module, for --emit

Only import this package when numba is installed (`fuzzydsl.backends.selection.require_numba`).
"""

from __future__ import annotations

from ...compiler.plan import ControllerPlan
from ..systems import GraphPlan
from .codegen import controller_module, graph_module
from .kernels import (
    ControllerKernel,
    GraphKernel,
    compile_controller_kernel,
    compile_graph_kernel,
    graph_slot_row,
    own_slot_row,
    threads,
)


def emit_numba_source(target: ControllerPlan | GraphPlan) -> str:
    """A standalone module (numba and NumPy only): the kernel, then `evaluate` over it.

    `evaluate(x, slots=None)` for a controller takes x (N, n_in); for a system it takes the
    system's inputs positionally, in declaration order, all with N rows (indexed ones as
    (N, k)). Both give the outputs (N, O); `slots` is (S,) or one row per sample (N, S),
    `SLOT_VALUES` the model's own. Import it as a module (numba's cache needs its name).
    """
    if isinstance(target, GraphPlan):
        own = graph_slot_row(target)
        names = [i.name for i in target.inputs]
        params = ", ".join(names)
        outputs = target.outputs
        call = (f"kernel(lo, hi, {', '.join(f'_col({n})' for n in names)}, member, sl, out, "
                "np.empty((0, 0)))")
        n_expr = f"np.atleast_1d({names[0]}).shape[0]"
        body = graph_module(target)
    else:
        own = own_slot_row(target)
        params = "x"
        outputs = target.outputs
        call = "kernel(lo, hi, x, member, sl, out)"
        n_expr = "x.shape[0]"
        body = controller_module(target)
    values = ", ".join(repr(float(v)) for v in own)
    prep = "    x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))\n" \
        if not isinstance(target, GraphPlan) else ""
    footer = f'''

# ---- entry point ---------------------------------------------------------------------------

OUTPUTS = {tuple(outputs)!r}
SLOT_VALUES = np.array([{values}], dtype=np.float64)


def _col(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


def evaluate({params}, slots=None):
    """Outputs (N, {len(outputs)}) in the order of OUTPUTS; slots (S,) or (N, S)."""
{prep}    n = {n_expr}
    sl = SLOT_VALUES[None, :] if slots is None else np.atleast_2d(_col(slots))
    member = np.zeros(0, dtype=np.int64) if sl.shape[0] == 1 else np.arange(n)
    out = np.empty((n, {len(outputs)}))
    lo, hi = 0, n
    {call}
    return out
'''
    return body + footer


__all__ = [
    "ControllerKernel",
    "GraphKernel",
    "compile_controller_kernel",
    "compile_graph_kernel",
    "emit_numba_source",
    "threads",
]
