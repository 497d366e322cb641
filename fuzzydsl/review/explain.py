"""Why a controller gave its output at one input point: memberships, fired rules, outputs.

For a system, every controller instance is explained with the inputs it actually received
(computed from the system's expressions), and the system's signals are listed from
`GraphPlan.evaluate(probes=True)`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..backends import nan_policy
from ..backends.activation import conclusion_degrees
from ..backends.evaluate import clamp_inputs, evaluate_plan, firing, memberships
from ..backends.mamdani import aggregate, term_degrees
from ..backends.systems import Env, GraphPlan, InstanceStage
from ..compiler.plan import ControllerPlan
from ..lang import ir
from ..lang.formula import evaluate_formula
from ..lang.wording import plural
from .fz_print import SHORT

F64 = NDArray[np.float64]
DEFAULT_MIN_STRENGTH = 1e-3


@dataclass(frozen=True)
class InputReport:
    """One input: the value given, the value used (clamped to the universe), degrees."""

    name: str
    value: float
    used: float
    degrees: dict[str, float]


@dataclass(frozen=True)
class RuleReport:
    """A rule that fired: its source (table cell or rule number), where, how strongly, and
    for a rule of a `rules` block its text."""

    index: int
    source: str
    at: str | None
    strength: float
    then: dict[str, float | str]
    text: str | None = None


@dataclass(frozen=True)
class OutputSetReport:
    """A Mamdani output's aggregated fuzzy set at this input point, on the output's grid."""

    output: str
    grid: list[float]
    degrees: list[float]
    support: tuple[float, float] | None  # first and last grid point above 0
    peak: float  # the highest degree
    peak_at: tuple[float, float] | None  # first and last grid point at the peak
    area: float  # sum of degrees x grid step: the integral the centroid divides by
    value: float  # the defuzzified output

    def samples(self, count: int = 11) -> list[tuple[float, float]]:
        """`count` evenly spaced (x, degree) points of the set, ends included."""
        picks = np.unique(np.linspace(0, len(self.grid) - 1, count).round().astype(int))
        return [(self.grid[k], self.degrees[k]) for k in picks]


@dataclass(frozen=True)
class ControllerReport:
    """One controller (or system node) at one input point."""

    node: str
    controller: str
    inputs: list[InputReport]
    rules: list[RuleReport]
    outputs: dict[str, float]
    rules_total: int
    rules_hidden: int
    output_sets: list[OutputSetReport] = field(default_factory=list)


@dataclass(frozen=True)
class Explanation:
    """Every explained node, and a system's signals and outputs."""

    target: str
    nodes: list[ControllerReport]
    signals: dict[str, float | list[float]] = field(default_factory=dict)
    outputs: dict[str, float] = field(default_factory=dict)


class ExplainError(ValueError):
    """Bad inputs or node names given to explain."""


# ---- one controller ---------------------------------------------------------------------------


def _consequents(plan: ControllerPlan, r: int, x: F64,
                 out_terms: Mapping[str, Sequence[str]],
                 env: Mapping[str, F64] | None = None) -> dict[str, float | str]:
    then: dict[str, float | str] = {}
    formulas = {o: f for rr, o, f in plan.cons_formula if rr == r}
    for o, name in enumerate(plan.outputs):
        if o in formulas and env is not None:
            then[name] = float(evaluate_formula(formulas[o], env)[0])
            continue
        if plan.kind_of(o) in ("mamdani", "tsukamoto"):
            t = int(plan.cons_term[r, o])
            if t >= 0:
                terms = out_terms.get(name, ())
                then[name] = terms[t] if t < len(terms) else f"term {t}"
        elif plan.cons_mask[r, o]:
            value = float(plan.cons[r, o])
            if plan.cons_linear is not None:
                value += float(plan.cons_linear[r, o] @ x)
            then[name] = value
    return then


def _term_label(term: str) -> str:
    """`VS` from the plan's qualified `d.VS` (qualified by the input's variable)."""
    return term.rsplit(".", 1)[-1]


def output_sets(plan: ControllerPlan, fire: F64, outputs: F64) -> list[OutputSetReport]:
    """Each Mamdani output's aggregated set for one sample's firing strengths fire (R,)."""
    if plan.kind not in ("mamdani", "hybrid"):
        return []
    fire = np.where(np.isnan(fire), 0.0, fire)[None, :]
    reports = []
    for o, name in enumerate(plan.outputs):
        if plan.kind_of(o) != "mamdani":  # a Sugeno output of a hybrid controller
            continue
        rules = np.flatnonzero(plan.cons_term[:, o] >= 0)
        grid = np.asarray(plan.out_grid[o])
        degrees, sets = term_degrees(plan.aggregation_code,
                                     conclusion_degrees(plan, fire, o, rules),
                                     plan.cons_term[rules, o])
        agg = aggregate(plan.implication_code, plan.aggregation_code, degrees,
                        np.asarray(plan.out_term_mu[o])[sets])[0]
        above = np.flatnonzero(agg > 0)
        peak = float(agg.max(initial=0.0))
        top = np.flatnonzero(agg == peak) if peak > 0 else above
        step = float(grid[1] - grid[0]) if grid.size > 1 else 0.0
        reports.append(OutputSetReport(
            name, [float(v) for v in grid], [float(v) for v in agg],
            (float(grid[above[0]]), float(grid[above[-1]])) if above.size else None,
            peak, (float(grid[top[0]]), float(grid[top[-1]])) if top.size else None,
            float(agg.sum()) * step, float(outputs[o])))
    return reports


def rule_texts(model: ir.Model, source: Callable[[str], str | None] | None = None
               ) -> dict[str, dict[str, str]]:
    """Per controller, the text of each rule-block rule by its plan name (`tipper.rule3`):
    as written in the file (`source(file)` gives a file's text), else as `fmt` writes it."""
    def written(r: ir.Rule) -> str:
        text = source(r.span.file) if source is not None and r.span is not None else None
        if text is None or r.span is None:
            return SHORT.rule(r)
        return " ".join(text[r.span.start:r.span.end].split())  # one line, single spaces

    out: dict[str, dict[str, str]] = {}
    for c in model.controllers.values():
        rules = [r for block in c.rule_blocks for r in block.rules]
        out[c.name] = {f"{c.name}.rule{k}": written(r) for k, r in enumerate(rules, start=1)}
    return out


def explain_controller(plan: ControllerPlan, values: Sequence[float], node: str | None = None,
                       min_strength: float = DEFAULT_MIN_STRENGTH,
                       out_terms: Mapping[str, Sequence[str]] | None = None,
                       texts: Mapping[str, str] | None = None) -> ControllerReport:
    """Memberships, rules fired at `min_strength` or more (strongest first), outputs, and
    a Mamdani controller's aggregated output sets; `texts` gives rule-block rules' text."""
    x = np.asarray(values, dtype=np.float64).reshape(1, -1)
    if x.shape[1] != len(plan.inputs):
        raise ExplainError(f"controller '{plan.name}' takes {plural(len(plan.inputs), 'input')} "
                           f"({', '.join(plan.inputs)}), got {x.shape[1]}")
    nan = nan_policy.check(plan, x)  # raises under the `error` policy
    used = clamp_inputs(plan, x)
    mu = memberships(plan, used, plan.term_params)[0]
    fire = firing(plan, mu[None, :], plan.rule_weight)[0]
    if nan is not None:  # the rules the policy drops show as not fired
        fire = np.where(nan_policy.dropped(plan, nan)[0], 0.0, fire)
    inputs = []
    starts = plan.input_term_start
    for j, name in enumerate(plan.inputs):
        terms = range(int(starts[j]), int(starts[j + 1]))
        inputs.append(InputReport(name, float(x[0, j]), float(used[0, j]),
                                  {_term_label(plan.term_names[t]): float(mu[t])
                                   for t in terms}))
    order = sorted(range(plan.n_rules), key=lambda r: (-fire[r], r))
    shown = [r for r in order if fire[r] >= min_strength and fire[r] > 0]
    rules = []
    y = evaluate_plan(plan, x)[0]
    # a formula consequent's value here: it reads the inputs and the outputs before its own
    env = {**{n: used[0, j:j + 1] for j, n in enumerate(plan.inputs)},
           **{n: y[o:o + 1] for o, n in enumerate(plan.outputs)}}
    for r in shown:
        span = plan.rule_spans[r] if r < len(plan.rule_spans) else None
        source = plan.rule_text[r] if r < len(plan.rule_text) else f"rule {r + 1}"
        rules.append(RuleReport(r, source, f"{span.file}:{span.line}" if span else None,
                                float(fire[r]), _consequents(plan, r, used[0], out_terms or {},
                                                             env),
                                (texts or {}).get(source)))
    return ControllerReport(node or plan.name, plan.name, inputs, rules,
                            {name: float(y[o]) for o, name in enumerate(plan.outputs)},
                            plan.n_rules, plan.n_rules - len(rules), output_sets(plan, fire, y))


# ---- systems ------------------------------------------------------------------------------------


def _stage_inputs(stage: InstanceStage, env: Env) -> F64:
    """The (count, n_in) inputs each member of an instance array receives (batch of one)."""
    loop = env.loop
    if stage.index_var is not None:
        loop[stage.index_var] = np.arange(stage.lo, stage.lo + stage.count)
    cols = []
    for fn in stage.arg_fns:
        v = np.asarray(fn(env), dtype=np.float64).reshape(-1)
        cols.append(np.broadcast_to(v, (stage.count,)) if v.size == 1 else v[:stage.count])
    if stage.index_var is not None:
        del loop[stage.index_var]
    return np.stack(cols, axis=-1).reshape(stage.count, len(cols))


def explain_system(graph: GraphPlan, inputs: Mapping[str, ArrayLike], node: str | None = None,
                   min_strength: float = DEFAULT_MIN_STRENGTH,
                   out_terms: Mapping[str, Mapping[str, Sequence[str]]] | None = None,
                   texts: Mapping[str, Mapping[str, str]] | None = None) -> Explanation:
    """Every instance of a system (or the one named `node`, like `sensor[3]`) explained."""
    want_name, want_index = _node_name(node)
    names = [s.name for s in graph.stages if isinstance(s, InstanceStage)]
    if want_name is not None and want_name not in names:
        raise ExplainError(f"system '{graph.name}' has no node '{want_name}' "
                           f"(its nodes: {', '.join(names)})")
    # The instance inputs are not among the probes: rebuild them stage by stage.
    env = graph._env(dict(inputs), None)  # private: no public hook yet
    reports: list[ControllerReport] = []
    for stage in graph.stages:
        if not isinstance(stage, InstanceStage):
            env.signals[stage.name] = np.asarray(stage.fn(env), dtype=np.float64).reshape(-1)
            continue
        x = _stage_inputs(stage, env)
        env.instances[stage.name] = evaluate_plan(stage.plan, x).reshape(1, stage.count, -1)
        if want_name not in (None, stage.name):
            continue
        terms = (out_terms or {}).get(stage.plan.name, {})
        for k in range(stage.count):
            index = stage.lo + k
            if stage.index_var is not None and want_index not in (None, index):
                continue
            label = f"{stage.name}[{index}]" if stage.index_var is not None else stage.name
            reports.append(explain_controller(stage.plan, x[k], label, min_strength, terms,
                                              (texts or {}).get(stage.plan.name)))
    if want_index is not None and not reports:
        raise ExplainError(f"node '{want_name}' has no member [{want_index}]")
    probes = graph.evaluate(probes=True, **dict(inputs))
    signals: dict[str, float | list[float]] = {}
    for key, value in probes.items():
        if key in graph.outputs:
            continue
        a = np.asarray(value, dtype=np.float64)
        signals[key] = float(a.reshape(-1)[0]) if a.size == 1 else [float(v) for v in a[0]]
    outputs = {k: float(np.asarray(probes[k]).reshape(-1)[0]) for k in graph.outputs}
    return Explanation(graph.name, reports, signals, outputs)


def _node_name(node: str | None) -> tuple[str | None, int | None]:
    if node is None:
        return None, None
    m = re.fullmatch(r"([A-Za-z_][A-Za-z_0-9]*)(?:\[(\d+)\])?", node.strip())
    if m is None:
        raise ExplainError(f"'{node}' is not a node name (like 'left' or 'sensor[3]')")
    return m.group(1), int(m.group(2)) if m.group(2) else None


# ---- inputs from the command line -----------------------------------------------------------

INPUT_RE = re.compile(r"([A-Za-z_][A-Za-z_0-9]*)(?:\[(\d+)\])?=(.*)")


def parse_inputs(items: Sequence[str]) -> dict[str, dict[int | None, list[float]]]:
    """`d=120`, `d_o=10,20,30`, `d_o[3]=40` as {name: {index or None: values}}."""
    out: dict[str, dict[int | None, list[float]]] = {}
    for item in items:
        m = INPUT_RE.fullmatch(item.strip())
        if m is None:
            raise ExplainError(f"--input '{item}': expected NAME=VALUE, NAME=V1,V2,... "
                               "or NAME[i]=VALUE")
        name, index, raw = m.group(1), m.group(2), m.group(3)
        try:
            values = [float(v) for v in raw.split(",")]
        except ValueError as exc:
            raise ExplainError(f"--input '{item}': '{raw}' is not a number") from exc
        if index is not None and len(values) != 1:
            raise ExplainError(f"--input '{item}': an indexed input takes one value")
        slots = out.setdefault(name, {})
        key = None if index is None else int(index)
        if key in slots:  # the last one used to win in silence
            shown = name if key is None else f"{name}[{key}]"
            raise ExplainError(f"--input '{item}': {shown} is given twice")
        slots[key] = values
    return out


def controller_inputs(plan: ControllerPlan, given: Mapping[str, Mapping[int | None, list[float]]]
                      ) -> list[float]:
    """The controller's input vector from parsed --input values (all must be given)."""
    extra = [n for n in given if n not in plan.inputs]
    missing = [n for n in plan.inputs if n not in given]
    if extra or missing:
        raise ExplainError(f"controller '{plan.name}' takes inputs {', '.join(plan.inputs)}"
                           + (f"; missing {', '.join(missing)}" if missing else "")
                           + (f"; unknown {', '.join(extra)}" if extra else ""))
    values = []
    for n in plan.inputs:
        v = given[n]
        if set(v) != {None} or len(v[None]) != 1:
            raise ExplainError(f"input '{n}' takes one number")
        values.append(v[None][0])
    return values


def system_inputs(graph: GraphPlan, system: ir.System, model: ir.Model,
                  given: Mapping[str, Mapping[int | None, list[float]]]) -> dict[str, F64]:
    """The system's input arrays; indexed inputs not given sit at their universe's top.

    The far end of the universe is the "nothing there" reading of a distance sensor, so an
    unspecified sensor of a system neither attracts nor repels.
    """
    ports = {p.name: p for p in system.inputs}
    extra = [n for n in given if n not in ports]
    if extra:
        raise ExplainError(f"system '{system.name}' has no input {', '.join(extra)} "
                           f"(its inputs: {', '.join(ports)})")
    out: dict[str, F64] = {}
    for spec in graph.inputs:
        values = given.get(spec.name)
        if spec.lo is None or spec.hi is None:
            if values is None or set(values) != {None} or len(values[None]) != 1:
                raise ExplainError(f"input '{spec.name}' of system '{system.name}' needs one "
                                   f"number: --input {spec.name}=VALUE")
            out[spec.name] = np.array([values[None][0]])
            continue
        var = model.variables.get(ports[spec.name].var)
        far = var.hi.value if var is not None else 0.0
        row = np.full(spec.width, far)
        for index, vals in (values or {}).items():
            if index is None:
                if len(vals) != spec.width:
                    raise ExplainError(f"input '{spec.name}' takes {plural(spec.width, 'value')} "
                                       f"({spec.lo}..{spec.hi}); got {len(vals)}")
                row[:] = vals
            elif not spec.lo <= index <= spec.hi:
                raise ExplainError(f"input '{spec.name}[{index}]' is outside "
                                   f"{spec.lo}..{spec.hi}")
        for index, vals in (values or {}).items():
            if index is not None:
                row[index - spec.lo] = vals[0]
        out[spec.name] = row[None, :]
    return out


def output_terms(model: ir.Model) -> dict[str, dict[str, list[str]]]:
    """Per controller, each output port's term names (to name Mamdani consequents)."""
    out: dict[str, dict[str, list[str]]] = {}
    for c in model.controllers.values():
        out[c.name] = {p.name: model.variables[p.var].term_names()
                       for p in c.outputs if p.var in model.variables}
    return out


# ---- rendering ----------------------------------------------------------------------------------


def _g(v: float) -> str:
    return f"{v:.6g}"


def render_controller(r: ControllerReport) -> list[str]:
    """Text lines for one controller report."""
    head = f"{r.node}" + (f" ({r.controller})" if r.node != r.controller else "")
    lines = [f"{head}:"]
    for i in r.inputs:
        clamped = f" (clamped to {_g(i.used)})" if i.used != i.value and i.used == i.used else ""
        degrees = "  ".join(f"{t} {d:.4f}" for t, d in i.degrees.items())
        lines.append(f"  {i.name} = {_g(i.value)}{clamped}: {degrees}")
    lines.append(f"  rules fired ({len(r.rules)} of {r.rules_total} shown, strongest first):")
    width = max((len(x.source) for x in r.rules), default=0)
    for x in r.rules:
        then = ", ".join(f"{k} = {_g(v) if isinstance(v, float) else v}"
                         for k, v in x.then.items())
        where = f"  ({x.at})" if x.at else ""
        if x.text is not None:
            # A rule of a `rules` block: its text says more than its number.
            lines.append(f"    {x.strength:.4f}  {x.source.ljust(width)}  {x.text}{where}")
            if any(isinstance(v, float) and not _plain_number(v, x.text) for v in
                   x.then.values()):
                lines.append(f"    {'':6}  {'':{width}}  -> {then}")
            continue
        lines.append(f"    {x.strength:.4f}  {x.source.ljust(width)}  -> {then}{where}")
    if r.rules_hidden:
        lines.append(f"    ... {plural(r.rules_hidden, 'weaker rule')} not shown")
    for o in r.output_sets:
        lines.extend(render_output_set(o))
    outs = ", ".join(f"{k} = {_g(v)}" for k, v in r.outputs.items())
    lines.append(f"  outputs: {outs}")
    return lines


def _plain_number(value: float, text: str) -> bool:
    """Whether the rule's text already shows the consequent's value (a constant)."""
    return f"= {_g(value)}" in text


def render_output_set(o: OutputSetReport) -> list[str]:
    """A Mamdani output's aggregated set: its support, peak, area and 11 samples."""
    if o.support is None or o.peak_at is None:
        return [f"  aggregated set {o.output}: empty (no rule fired; the default is used)"]
    lo, hi = o.support
    a, b = o.peak_at
    at = f"{a:.4g}" if a == b else f"[{a:.4g}, {b:.4g}]"
    picks = o.samples()
    width = max(len(o.output), 2)
    return [f"  aggregated set {o.output} ({len(o.grid)} points): support [{lo:.4g}, {hi:.4g}], "
            f"peak {o.peak:.4f} at {at}, area {o.area:.4g}",
            f"    {o.output:>{width}} " + " ".join(f"{x:>6.4g}" for x, _ in picks),
            f"    {'mu':>{width}} " + " ".join(f"{mu:>6.3f}" for _, mu in picks)]


def render_text(e: Explanation) -> str:
    """The explanation for a terminal."""
    lines: list[str] = []
    for r in e.nodes:
        lines.extend(render_controller(r))
        lines.append("")
    if e.signals:
        lines.append(f"system {e.target} signals:")
        for k, v in e.signals.items():
            shown = _g(v) if isinstance(v, float) else "[" + ", ".join(_g(x) for x in v) + "]"
            lines.append(f"  {k} = {shown}")
    if e.outputs:
        lines.append(f"system {e.target} outputs: "
                     + ", ".join(f"{k} = {_g(v)}" for k, v in e.outputs.items()))
    return "\n".join(lines).rstrip("\n") + "\n"


def render_json(e: Explanation) -> str:
    """The explanation as JSON."""
    return json.dumps(asdict(e), indent=2) + "\n"
