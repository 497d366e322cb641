"""Controller graphs: resolve a system's names, order its nodes, find loops.

`resolve_system` is shared by the checker (which reports what it finds) and the graph
compiler (which needs the topological order); it never raises.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from .diagnostics import DiagnosticSink, Span, did_you_mean
from .ir import (
    EXPRS,
    AttrExpr,
    BinaryExpr,
    CallExpr,
    Expr,
    IndexExpr,
    Instance,
    Model,
    NegExpr,
    NumExpr,
    RefExpr,
    SumExpr,
    SysPort,
    System,
    Variable,
)
from .lower import BUILTIN_FUNCTIONS
from .visitor import NodeVisitor

FUNCTION_ARITY = {"min": (2, 99), "max": (2, 99), "clip": (3, 3), "abs": (1, 1)}


@dataclass(frozen=True)
class SignalInfo:
    """What is known statically of a signal: its unit and range, when it has a variable."""

    unit: str | None
    lo: float | None
    hi: float | None
    var: str | None


@dataclass
class ResolvedSystem:
    """A system whose names all resolve, with its nodes in evaluation order."""

    system: System
    order: list[str] = field(default_factory=list)  # "inst:NAME" / "sig:NAME"
    inputs: dict[str, SysPort] = field(default_factory=dict)
    consts: set[str] = field(default_factory=set)
    instances: dict[str, Instance] = field(default_factory=dict)
    assigns: dict[str, Expr] = field(default_factory=dict)


def _var_info(var: Variable | None) -> SignalInfo | None:
    if var is None:
        return None
    return SignalInfo(var.unit, var.lo.value, var.hi.value, var.name)


class _Resolver(NodeVisitor[set[str]]):
    """Resolves a system's names; as a visitor, gives the nodes an expression reads."""

    visits = EXPRS

    def __init__(self, model: Model, system: System, sink: DiagnosticSink) -> None:
        self.model = model
        self.sys = system
        self.sink = sink
        self.inputs = {p.name: p for p in system.inputs}
        self.outputs = {p.name: p for p in system.outputs}
        self.consts = {c.name for c in system.consts}
        self.instances: dict[str, Instance] = {}
        self.assigns: dict[str, Expr] = {}
        self.used_inputs: set[str] = set()
        self.ok = True

    def error(self, code: str, msg: str, span: Span | None, hint: str | None = None) -> None:
        self.ok = False
        self.sink.error(code, msg, span, hint)

    def names(self) -> list[str]:
        return [*self.inputs, *self.consts, *self.instances, *self.assigns]

    # ---- declarations ---------------------------------------------------------------
    def collect(self) -> None:
        taken: dict[str, Span | None] = {p.name: p.span for p in self.sys.inputs}
        for c in self.sys.consts:
            self._claim(c.name, c.span, taken)
        for inst in self.sys.instances:
            if self._claim(inst.name, inst.span, taken):
                self.instances[inst.name] = inst
        for a in self.sys.assigns:
            if a.name in self.inputs:
                self.error("duplicate", f"'{a.name}' is a system input and cannot be assigned",
                           a.span)
                continue
            if a.name in self.assigns:
                prev = taken.get(a.name)
                self.error("duplicate", f"'{a.name}' is defined twice"
                           + (f" (first at line {prev.line})" if prev else ""), a.span)
                continue
            if self._claim(a.name, a.span, taken):
                self.assigns[a.name] = a.expr
        for p in [*self.sys.inputs, *self.sys.outputs]:
            if p.var not in self.model.variables:
                self.error("undefined", f"undefined variable '{p.var}'", p.span,
                           did_you_mean(p.var, self.model.variables))
        for name, port in self.outputs.items():
            if name not in self.assigns:
                self.error("undefined", f"system output '{name}' is never defined", port.span,
                           f"add `{name} = ...` to system '{self.sys.name}'")

    def _claim(self, name: str, span: Span | None, taken: dict[str, Span | None]) -> bool:
        if name in taken:
            prev = taken[name]
            self.error("duplicate", f"'{name}' is defined twice"
                       + (f" (first at line {prev.line})" if prev else ""), span)
            return False
        taken[name] = span
        return True

    # ---- expressions ------------------------------------------------------------------
    def deps(self, e: Expr, loop: dict[str, tuple[int, int]]) -> set[str]:
        """Nodes `e` reads; reports every unresolved name."""
        return self.visit(e, loop)

    def _args_deps(self, args: Sequence[Expr], loop: dict[str, tuple[int, int]]) -> set[str]:
        out: set[str] = set()
        for a in args:
            out |= self.deps(a, loop)
        return out

    def visit_NumExpr(self, e: NumExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        return set()

    def visit_RefExpr(self, e: RefExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        name = e.name
        if name in loop:
            self.error("index", f"the loop variable '{name}' is an index, not a value",
                       e.span)
            return set()
        if name in self.inputs:
            self.used_inputs.add(name)
            if self.inputs[name].count is not None:
                self.error("index", f"system input '{name}' is indexed: write {name}[i]",
                           e.span)
            return set()
        if name in self.consts:
            return set()
        if name in self.assigns:
            return {f"sig:{name}"}
        if name in self.instances:
            ctrl = self.model.controllers.get(self.instances[name].controller)
            outs = ", ".join(f"{name}.{p.name}" for p in ctrl.outputs) if ctrl else ""
            self.error("undefined", f"'{name}' is a controller instance; read one of its "
                       "outputs", e.span, f"for example {outs}" if outs else None)
            return set()
        self.error("undefined", f"signal '{name}' is used but never defined", e.span,
                   did_you_mean(name, self.names()))
        return set()

    def visit_IndexExpr(self, e: IndexExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        base, idx = e.args
        self._index_value(idx, loop)
        if not isinstance(base, RefExpr) or base.name not in self.inputs:
            self.error("index", "only an indexed system input (like d_o[i]) or an "
                       "instance array (like sensor[i].I0) takes an index", e.span)
            return set()
        port = self.inputs[base.name]
        self.used_inputs.add(port.name)
        if port.count is None:
            self.error("index", f"system input '{port.name}' is not indexed", e.span)
        else:
            self._check_range(idx, port.count, loop, port.name)
        return set()

    def visit_SumExpr(self, e: SumExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        if e.lo > e.hi:
            self.error("index", f"sum over the empty range {e.lo}..{e.hi}", e.span)
        return self.deps(e.args[0], {**loop, e.name: (e.lo, e.hi)})

    def visit_CallExpr(self, e: CallExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        if e.name not in FUNCTION_ARITY:
            self.error("call", f"unknown function '{e.name}'", e.span,
                       did_you_mean(e.name, [*FUNCTION_ARITY, "sum"]))
        else:
            lo, hi = FUNCTION_ARITY[e.name]
            if not lo <= len(e.args) <= hi:
                want = str(lo) if lo == hi else f"at least {lo}"
                self.error("arity", f"{e.name}() takes {want} arguments, got "
                           f"{len(e.args)}", e.span)
        return self._args_deps(e.args, loop)

    def visit_NegExpr(self, e: NegExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        return self._args_deps(e.args, loop)

    def visit_BinaryExpr(self, e: BinaryExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        return self._args_deps(e.args, loop)

    def visit_AttrExpr(self, e: AttrExpr, loop: dict[str, tuple[int, int]]) -> set[str]:
        base = e.args[0]
        inst_name: str | None = None
        indexed = False
        if isinstance(base, RefExpr):
            inst_name = base.name
        elif isinstance(base, IndexExpr) and isinstance(base.args[0], RefExpr):
            inst_name = base.args[0].name
            indexed = True
        if inst_name is None or inst_name not in self.instances:
            self.error("undefined", f"'{inst_name or '?'}' is not a controller instance",
                       base.span, did_you_mean(inst_name or "", self.instances))
            return set()
        inst = self.instances[inst_name]
        is_array = inst.index_var is not None
        if is_array and not indexed:
            self.error("index", f"'{inst_name}' is an instance array: write "
                       f"{inst_name}[i].{e.name}", base.span)
        if indexed and not is_array:
            self.error("index", f"'{inst_name}' is a single instance and takes no index",
                       base.span)
        if indexed and is_array:
            assert isinstance(base, IndexExpr) and inst.lo is not None and inst.hi is not None
            self._index_value(base.args[1], loop)
            self._check_range(base.args[1], (inst.lo, inst.hi), loop, inst_name)
        ctrl = self.model.controllers.get(inst.controller)
        if ctrl is not None and ctrl.output_port(e.name) is None:
            self.error("undefined", f"controller '{ctrl.name}' has no output '{e.name}'",
                       e.span, did_you_mean(e.name, [p.name for p in ctrl.outputs]))
        return {f"inst:{inst_name}"}

    def _index_value(self, idx: Expr, loop: dict[str, tuple[int, int]]) -> None:
        if isinstance(idx, NumExpr) and (
            _whole(idx.num.value) or not math.isfinite(idx.num.value)
        ):
            return  # a non-finite number is reported where it is lowered
        if isinstance(idx, RefExpr) and idx.name in loop:
            return
        self.error("index", "an index is a whole number or a loop variable", idx.span)

    def _check_range(self, idx: Expr, rng: tuple[int, int], loop: dict[str, tuple[int, int]],
                     what: str) -> None:
        lo, hi = rng
        if isinstance(idx, NumExpr):
            if not _whole(idx.num.value):
                return  # `_index_value` reports it: 0.5 is no index, not "index 0"
            i = int(idx.num.value)
            if not lo <= i <= hi:
                self.error("index", f"index {i} is out of range for '{what}' ({lo}..{hi})",
                           idx.span)
        elif isinstance(idx, RefExpr) and idx.name in loop:
            a, b = loop[idx.name]
            if a < lo or b > hi:
                self.error("index", f"'{idx.name}' runs over {a}..{b}, outside the range of "
                           f"'{what}' ({lo}..{hi})", idx.span)

    # ---- nodes ----------------------------------------------------------------------------
    def node_deps(self) -> dict[str, set[str]]:
        deps: dict[str, set[str]] = {}
        for name, inst in self.instances.items():
            ctrl = self.model.controllers.get(inst.controller)
            if ctrl is None:
                self.error("undefined", f"undefined controller '{inst.controller}'", inst.span,
                           did_you_mean(inst.controller, self.model.controllers))
            elif len(inst.args) != len(ctrl.inputs):
                self.error("arity", f"controller '{ctrl.name}' takes {len(ctrl.inputs)} "
                           f"inputs ({', '.join(p.name for p in ctrl.inputs)}), "
                           f"{len(inst.args)} given", inst.span)
            loop: dict[str, tuple[int, int]] = {}
            if inst.index_var is not None and inst.lo is not None and inst.hi is not None:
                loop[inst.index_var] = (inst.lo, inst.hi)
            d: set[str] = set()
            for a in inst.args:
                d |= self.deps(a, loop)
            if ctrl is not None and len(inst.args) == len(ctrl.inputs):
                for a, port in zip(inst.args, ctrl.inputs, strict=True):
                    self._check_connection(a, port.var, inst)
            deps[f"inst:{name}"] = d
        for name, expr in self.assigns.items():
            deps[f"sig:{name}"] = self.deps(expr, {})
        for name, sys_port in self.inputs.items():
            if name not in self.used_inputs:
                self.sink.warning("unused", f"system input '{name}' is not connected to "
                                  "anything", sys_port.span)
        return deps

    def signal_info(self, e: Expr) -> SignalInfo | None:
        if isinstance(e, IndexExpr):
            e = e.args[0]
        if isinstance(e, RefExpr) and e.name in self.inputs:
            return _var_info(self.model.variables.get(self.inputs[e.name].var))
        if isinstance(e, AttrExpr):
            inst = self.instances.get(_instance_name(e))
            ctrl = self.model.controllers.get(inst.controller) if inst else None
            port = ctrl.output_port(e.name) if ctrl else None
            if port is not None:
                return _var_info(self.model.variables.get(port.var))
        return None

    def _check_connection(self, arg: Expr, target_var: str, inst: Instance) -> None:
        src = self.signal_info(arg)
        dst = _var_info(self.model.variables.get(target_var))
        if src is None or dst is None:
            return
        if src.unit != dst.unit:
            self.error("unit", f"connecting '{src.var}' ({src.unit or 'no unit'}) to an input "
                       f"of '{inst.controller}' typed '{dst.var}' ({dst.unit or 'no unit'})",
                       arg.span)
        elif (src.lo is not None and dst.lo is not None and src.hi is not None
              and dst.hi is not None and (src.lo < dst.lo or src.hi > dst.hi)):
            self.sink.warning("range", f"'{src.var}' ranges over [{src.lo:g}, {src.hi:g}], "
                              f"outside the universe [{dst.lo:g}, {dst.hi:g}] of "
                              f"'{dst.var}' (values are clamped)", arg.span)


def _instance_name(e: AttrExpr) -> str:
    """The instance an output is read from: `a` of `a.y` and of `a[i].y` ("" otherwise)."""
    base = e.args[0]
    if isinstance(base, IndexExpr):
        base = base.args[0]
    return base.name if isinstance(base, RefExpr) else ""


def _whole(value: float) -> bool:
    """A whole number (False for inf and NaN, which `int()` cannot take)."""
    return math.isfinite(value) and float(value).is_integer()


def _topo_order(deps: dict[str, set[str]], spans: dict[str, Span | None],
                sink: DiagnosticSink) -> list[str] | None:
    """Depth-first order; on a loop, report it by name."""
    state: dict[str, int] = {}
    order: list[str] = []
    found_loop = False

    def visit(node: str, stack: list[str]) -> None:
        nonlocal found_loop
        if state.get(node) == 2:
            return
        if state.get(node) == 1:
            loop = [*stack[stack.index(node):], node]
            pretty = " -> ".join(n.split(":", 1)[1] for n in loop)
            sink.error("cycle", f"the graph has a loop: {pretty}", spans.get(node))
            found_loop = True
            return
        state[node] = 1
        for d in sorted(deps.get(node, ())):
            if d in deps:
                visit(d, [*stack, node])
        state[node] = 2
        order.append(node)

    for node in deps:
        visit(node, [])
    return None if found_loop else order


def resolve_system(model: Model, system: System, sink: DiagnosticSink) -> ResolvedSystem | None:
    """Resolve every name of `system`; None (with diagnostics) when something is wrong."""
    r = _Resolver(model, system, sink)
    r.collect()
    deps = r.node_deps()
    spans: dict[str, Span | None] = {f"inst:{k}": v.span for k, v in r.instances.items()}
    spans.update({f"sig:{a.name}": a.span for a in system.assigns})
    order = _topo_order(deps, spans, sink)
    if order is None or not r.ok:
        return None
    return ResolvedSystem(system=system, order=order, inputs=r.inputs, consts=r.consts,
                          instances=r.instances, assigns=r.assigns)


__all__ = ["BUILTIN_FUNCTIONS", "ResolvedSystem", "SignalInfo", "resolve_system"]
