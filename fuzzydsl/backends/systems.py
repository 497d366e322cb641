"""Systems to one batched evaluator: controllers in topological order, expressions as NumPy.

All instances of a template run in one call of its plan (8 sensors x N robots are one
batch of 8N samples). Expressions are compiled once into closures over NumPy operations;
a sum over instances is one vectorised reduction, not a Python loop.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..compiler.batch import check_input_names
from ..compiler.plan import ControllerPlan
from ..lang import ir
from ..lang.diagnostics import DiagnosticSink, Span
from ..lang.graph import ResolvedSystem, resolve_system
from ..lang.slots import SlotTable
from ..lang.visitor import NodeVisitor
from ..lang.wording import plural
from .evaluate import evaluate_plan
from .nan_policy import NanInputError, node_error

F64 = NDArray[np.float64]


@dataclass
class Env:
    """Values during one evaluation: arrays with a leading batch axis N."""

    n: int
    inputs: dict[str, F64]  # scalar: (N,), indexed: (N, k)
    consts: dict[str, F64 | float]
    instances: dict[str, F64] = field(default_factory=dict)  # (N, n_inst, O)
    signals: dict[str, F64] = field(default_factory=dict)
    loop: dict[str, NDArray[np.int64]] = field(default_factory=dict)


Compiled = Callable[[Env], Any]


@dataclass(frozen=True)
class InstanceStage:
    """Evaluate one template for all of an instance array's members at once."""

    name: str
    plan: ControllerPlan
    index_var: str | None
    lo: int
    count: int
    args: tuple[ir.Expr, ...]
    arg_fns: tuple[Compiled, ...] = field(repr=False, compare=False)
    span: Span | None = None


@dataclass(frozen=True)
class AssignStage:
    name: str
    expr: ir.Expr
    fn: Compiled = field(repr=False, compare=False)
    span: Span | None = None


Stage = InstanceStage | AssignStage


@dataclass(frozen=True)
class InputSpec:
    name: str
    lo: int | None  # None: a scalar input; else indices lo..hi
    hi: int | None

    @property
    def width(self) -> int:
        return 1 if self.lo is None or self.hi is None else self.hi - self.lo + 1


@dataclass(frozen=True)
class GraphPlan:
    """A compiled system; `evaluate(**inputs)` gives its outputs (and probes)."""

    name: str
    inputs: tuple[InputSpec, ...]
    outputs: tuple[str, ...]
    stages: tuple[Stage, ...]
    consts: dict[str, float]
    const_slots: dict[str, int]
    slots: SlotTable
    instance_lo: dict[str, int]
    controllers: dict[str, ControllerPlan]

    @property
    def n_rules(self) -> int:
        return sum(s.plan.n_rules * s.count for s in self.stages if isinstance(s, InstanceStage))

    def _env(self, values: dict[str, ArrayLike], slots: F64 | None) -> Env:
        check_input_names([i.name for i in self.inputs], values, f"system '{self.name}'")
        arrays: dict[str, F64] = {}
        n = 1
        for spec in self.inputs:
            a = np.asarray(values[spec.name], dtype=np.float64)
            if spec.lo is None:
                a = a.reshape(-1)
            else:
                a = a if a.ndim >= 2 else a.reshape(1, -1)  # np.atleast_2d, without its cost
                if a.shape[-1] != spec.width:
                    raise ValueError(f"input '{spec.name}' has {plural(spec.width, 'column')} "
                                     f"({spec.lo}..{spec.hi}); got {a.shape[-1]}")
            arrays[spec.name] = a
            n = max(n, a.shape[0])
        for k, a in arrays.items():
            if a.shape[0] not in (1, n):
                raise ValueError(f"input '{k}' has {a.shape[0]} rows; expected {n}")
            if a.shape[0] == 1 and n > 1:
                arrays[k] = np.repeat(a, n, axis=0)
        consts: dict[str, F64 | float] = dict(self.consts)
        if slots is not None:
            s = np.asarray(slots, dtype=np.float64)
            for cname, idx in self.const_slots.items():
                consts[cname] = s[..., idx] if s.ndim == 1 else s[:, idx]
        return Env(n, arrays, consts)

    def evaluate(self, slots: ArrayLike | None = None, *, probes: bool = False,
                 **inputs: ArrayLike) -> dict[str, F64]:
        """System outputs {name: (N,)}; with probes, every instance output and signal too."""
        s = None if slots is None else np.asarray(slots, dtype=np.float64)
        if s is not None and s.ndim == 2 and s.shape[0] == 1:
            s = s[0]
        env = self._env(dict(inputs), s)
        for stage in self.stages:
            if isinstance(stage, InstanceStage):
                env.instances[stage.name] = self._run_instances(stage, env, s)
            else:
                env.signals[stage.name] = _as_batch(stage.fn(env), env.n)
        out = {name: env.signals[name] for name in self.outputs}
        if probes:
            for stage in self.stages:
                if isinstance(stage, InstanceStage):
                    vals = env.instances[stage.name]
                    for o, oname in enumerate(stage.plan.outputs):
                        key = f"{stage.name}.{oname}"
                        out[key] = vals[:, :, o] if stage.index_var else vals[:, 0, o]
                elif stage.name not in out:
                    out[stage.name] = env.signals[stage.name]
        return out

    def _run_instances(self, stage: InstanceStage, env: Env, slots: F64 | None) -> F64:
        k = stage.count
        if stage.index_var is not None:
            env.loop[stage.index_var] = _loop_range(stage.lo, k)
        n, n_args = env.n, len(stage.arg_fns)
        vals = [np.asarray(fn(env), dtype=np.float64) for fn in stage.arg_fns]
        if stage.index_var is not None:
            del env.loop[stage.index_var]
        member = (n,) if k == 1 else (n, k)
        if all(v.shape == member for v in vals):
            # The common case, one copy: rows are arguments, columns (robot, member) pairs.
            x = np.array(vals).reshape(n_args, n * k).T
        else:
            block = np.empty((n, k, n_args))
            for a, v in enumerate(vals):
                # Assignment broadcasts (N, 1) or (1, 1) over the members like broadcast_to.
                block[:, :, a] = v.reshape(n, -1) if v.ndim > 1 else v.reshape(-1, 1)
            x = block.reshape(n * k, n_args)
        # One slot row per robot serves its k members: no (N k, S) copy of the slots.
        try:
            y = evaluate_plan(stage.plan, x, slots, slot_group=k)
        except NanInputError as exc:  # say which node and system sample
            lo = stage.lo if stage.index_var is not None else None
            raise node_error(exc, self.name, stage.name, lo, k) from None
        return y.reshape(env.n, k, len(stage.plan.outputs))


def _as_batch(v: Any, n: int) -> F64:
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        return np.full(n, float(a))
    return np.broadcast_to(a.reshape(-1), (n,)).copy() if a.shape[0] != n else a


# ---- expressions ---------------------------------------------------------------------------


def _divide(a: Any, b: Any) -> Any:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.divide(a, b)


# The NumPy function of each arithmetic operator.
BINARY_FNS: dict[str, Callable[[Any, Any], Any]] = {
    "+": np.add, "-": np.subtract, "*": np.multiply, "/": _divide, "^": np.power,
}


class _ExprCompiler(NodeVisitor[Compiled]):
    """Each expression to a closure over an `Env` (compiled once, run on every batch)."""

    visits = ir.EXPRS

    def __init__(self, plan_outputs: dict[str, tuple[str, ...]], inputs: dict[str, InputSpec],
                 instance_lo: dict[str, int], sink: DiagnosticSink) -> None:
        self.plan_outputs = plan_outputs  # instance -> its controller's outputs
        self.inputs = inputs
        self.instance_lo = instance_lo
        self.sink = sink
        self.loop_depth = 0

    def compile(self, e: ir.Expr) -> Compiled:
        return self.visit(e)

    def visit_NumExpr(self, e: ir.NumExpr) -> Compiled:
        value = e.num.value
        return lambda env: value

    def visit_RefExpr(self, e: ir.RefExpr) -> Compiled:
        ref_name = e.name

        def ref(env: Env) -> Any:
            if ref_name in env.signals:
                return env.signals[ref_name]
            if ref_name in env.consts:
                return env.consts[ref_name]
            return env.inputs[ref_name]

        return ref

    def visit_IndexExpr(self, e: ir.IndexExpr) -> Compiled:
        base, idx = e.args
        assert isinstance(base, ir.RefExpr)  # resolve_system refused any other base
        bname = base.name
        lo = self.inputs[bname].lo or 0
        col = _offset_index(self._index(idx), lo)
        return lambda env: (a := env.inputs[bname])[:, col(env, a.shape[1])]

    def visit_AttrExpr(self, e: ir.AttrExpr) -> Compiled:
        base = e.args[0]
        if isinstance(base, ir.RefExpr):
            inst = base.name
            o = self.plan_outputs[inst].index(e.name)
            return lambda env: env.instances[inst][:, 0, o]
        # resolve_system allows no other base than `inst` and `group[index]`
        assert isinstance(base, ir.IndexExpr) and isinstance(base.args[0], ir.RefExpr)
        group = base.args[0].name
        o = self.plan_outputs[group].index(e.name)
        lo = self.instance_lo[group]
        member = _offset_index(self._index(base.args[1]), lo)
        return lambda env: (a := env.instances[group])[:, member(env, a.shape[1]), o]

    def visit_NegExpr(self, e: ir.NegExpr) -> Compiled:
        f = self.compile(e.args[0])
        return lambda env: -f(env)

    def visit_BinaryExpr(self, e: ir.BinaryExpr) -> Compiled:
        a, b = (self.compile(x) for x in e.args)
        fn = BINARY_FNS[e.op]
        return lambda env: fn(a(env), b(env))

    def visit_SumExpr(self, e: ir.SumExpr) -> Compiled:
        if self.loop_depth:
            self.sink.error("compile", "nested sums are not supported", e.span)
        self.loop_depth += 1
        body = self.compile(e.args[0])
        self.loop_depth -= 1
        var, indices = e.name, np.arange(e.lo, e.hi + 1)
        count = indices.size

        def total(env: Env) -> Any:
            env.loop[var] = indices
            v = np.asarray(body(env))
            del env.loop[var]
            # A body that does not use the index adds the same value `count` times.
            return np.add.reduce(v, axis=-1) if v.ndim == 2 else v * count

        return total

    def visit_CallExpr(self, e: ir.CallExpr) -> Compiled:
        args = [self.compile(a) for a in e.args]
        name = e.name
        if name == "min":
            return lambda env: np.minimum.reduce(_broadcast(args, env))
        if name == "max":
            return lambda env: np.maximum.reduce(_broadcast(args, env))
        if name == "clip":
            x, x_lo, x_hi = args
            return lambda env: np.clip(x(env), x_lo(env), x_hi(env))
        if name == "abs":
            return lambda env: np.abs(args[0](env))
        self.sink.error("compile", f"cannot compile expression '{e.op}'", e.span)
        return lambda env: float("nan")

    def _index(self, idx: ir.Expr) -> Callable[[Env], Any]:
        if isinstance(idx, ir.NumExpr):
            i = int(idx.num.value)
            return lambda env: i
        assert isinstance(idx, ir.RefExpr)  # resolve_system allows a number or a loop variable
        var = idx.name
        return lambda env: env.loop[var]


@functools.lru_cache(maxsize=256)
def _loop_range(lo: int, count: int) -> NDArray[np.int64]:
    """The indices lo .. lo + count - 1, one read-only array per range (see _offset_index)."""
    idx = np.arange(lo, lo + count)
    idx.setflags(write=False)
    return idx


def _offset_index(idx_fn: Callable[[Env], Any], lo: int) -> Callable[[Env, int], Any]:
    """idx_fn(env) - lo as an index into an axis of the given length. A loop's consecutive
    indices become a slice (a view instead of a gather), remembered while the loop array is
    the same object; anything else indexes as before, errors included."""
    last: list[Any] = [None, None, None]  # loop array, its offset indices, as a slice

    def offset(env: Env, length: int) -> Any:
        i = idx_fn(env)
        if not isinstance(i, np.ndarray):
            return i - lo
        if i is not last[0]:
            j = i - lo
            step = (j.ndim == 1 and j.size > 0 and int(j[0]) >= 0
                    and np.array_equal(j, np.arange(int(j[0]), int(j[0]) + j.size)))
            last[:] = [i, j, slice(int(j[0]), int(j[-1]) + 1) if step else None]
        s = last[2]
        return s if s is not None and s.stop <= length else last[1]

    return offset


def _broadcast(args: list[Compiled], env: Env) -> list[Any]:
    """Arguments of min/max broadcast together (a number beside a signal is allowed)."""
    return list(np.broadcast_arrays(*[np.asarray(f(env)) for f in args]))


def compile_system(model: ir.Model, name: str, plans: dict[str, ControllerPlan],
                   slots: SlotTable, sink: DiagnosticSink,
                   resolved: ResolvedSystem | None = None) -> GraphPlan | None:
    """The batched evaluator of system `name`; None (with diagnostics) on failure.

    `resolved` is the checks' resolution of the system (resolved here when not given)."""
    system = model.systems[name]
    if resolved is None:
        resolved = resolve_system(model, system, sink)
    if resolved is None:
        return None
    inputs = {p.name: InputSpec(p.name, p.count[0] if p.count else None,
                                p.count[1] if p.count else None) for p in system.inputs}
    instance_lo = {i.name: (i.lo if i.lo is not None else 0) for i in system.instances}
    plan_outputs = {i.name: plans[i.controller].outputs for i in system.instances
                    if i.controller in plans}
    ec = _ExprCompiler(plan_outputs, inputs, instance_lo, sink)
    stages: list[Stage] = []
    for node in resolved.order:
        kind, nname = node.split(":", 1)
        if kind == "inst":
            inst = resolved.instances[nname]
            plan = plans[inst.controller]
            count = 1 if inst.lo is None or inst.hi is None else inst.hi - inst.lo + 1
            stages.append(InstanceStage(
                nname, plan, inst.index_var, inst.lo or 0, count, tuple(inst.args),
                tuple(ec.compile(a) for a in inst.args), inst.span))
        else:
            expr = resolved.assigns[nname]
            stages.append(AssignStage(nname, expr, ec.compile(expr), expr.span))
    consts = {c.name: c.value.value for c in system.consts}
    const_slots = {c.name: idx for c in system.consts
                   if (idx := slots.of(c.value)) is not None}
    if sink.errors:
        return None
    return GraphPlan(
        name=name, inputs=tuple(inputs.values()), outputs=tuple(p.name for p in system.outputs),
        stages=tuple(stages), consts=consts, const_slots=const_slots, slots=slots,
        instance_lo=instance_lo,
        controllers={i.controller: plans[i.controller] for i in system.instances},
    )
