"""Evaluate a model's `expect` statements: each one passes, fails with a counterexample, or
cannot be evaluated (an error).

Properties are checked on a sample of the target's input space (`input_space.sample`: a
grid plus seeded random points); monotonicity along evenly spaced lines through a smaller
sample of the other inputs; runs by simulating the model's main declaration in closed loop.
A failure is a diagnostic positioned at the clause that failed, naming the input where it
fails (the worst one found).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..api import compile as compile_model
from ..compiled import CompiledModel, LoadedModel
from ..lang import expect_ir as x
from ..lang.checks import check_model
from ..lang.checks.expectations import run_file
from ..lang.diagnostics import Diagnostic, DiagnosticSink, FuzzyDslError, Severity, Span
from ..lang.input_space import Axis, Space, count, point_text, sample, space_of
from ..lang.loader import display_path, load_files
from ..lang.lowering.expect import constant
from ..lang.slots import collect_slots
from ..lang.wording import plural
from ..sim.runner import run_scenarios
from ..sim.scenarios import ScenarioSet, load_scenarios
from ..sim.shortest_path import shortest_lengths

F64 = NDArray[np.float64]
Values = dict[str, F64]
# Points of one line of a monotonicity check, and lines (the other inputs' sample).
LINE_POINTS = 101
LINE_GRID = 200
LINE_RANDOM = 100


@dataclass(frozen=True)
class Settings:
    """How much of the input space a property is checked on (see input_space)."""

    grid: int = 2_000
    random: int = 1_000
    seed: int = 0


@dataclass
class Result:
    """One expectation's outcome; `failures` and `errors` empty: it passed."""

    expectation: x.Expectation
    text: str
    checked: str = ""
    failures: list[Diagnostic] = field(default_factory=list)
    errors: list[Diagnostic] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def status(self) -> Literal["passed", "failed", "error"]:
        if self.errors:
            return "error"
        return "failed" if self.failures else "passed"


class ExpectationError(Exception):
    """An expectation that cannot be evaluated (its target raised, a file is unreadable)."""


def _g(v: float) -> str:
    return f"{v:.6g}"


# ---- a target as a function of named inputs -------------------------------------------------


def evaluator(compiled: CompiledModel, space: Space) -> Callable[[Values], Values]:
    """`f(inputs) -> outputs` for the controller or system, each (N,) or (N, width)."""
    if space.kind == "controller":
        c = compiled.controllers[space.name]

        def run_controller(inputs: Values) -> Values:
            xs = np.stack([np.asarray(inputs[n], dtype=np.float64) for n in c.inputs], axis=-1)
            y = c.evaluate_array(xs)
            return {o: y[:, i] for i, o in enumerate(c.outputs)}

        return run_controller
    graph = compiled.systems[space.name]

    def run_system(inputs: Values) -> Values:
        return graph.evaluate(None, **inputs)  # type: ignore[arg-type]

    return run_system


def _fit(value: F64 | float, axis: Axis, n: int) -> F64:
    """A value for port `axis` at `n` points: a number or a column broadcast out."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if axis.width > 1 and a.ndim == 1:
        a = np.repeat(a[:, None], axis.width, axis=1)
    return a


class Terms:
    """Values of expectation expressions at the points of a sample (outputs computed once)."""

    def __init__(self, space: Space, run: Callable[[Values], Values], points: Values) -> None:
        self.space = space
        self.run = run
        self.points = points
        self.n = count(points)
        self._calls: dict[str, Values] = {}

    def outputs(self, inputs: Values) -> Values:
        key = "|".join(f"{k}:{hash(v.tobytes())}" for k, v in sorted(inputs.items()))
        if key not in self._calls:
            try:
                self._calls[key] = self.run(inputs)
            except (ValueError, FloatingPointError) as exc:
                raise ExpectationError(f"{self.space.kind} '{self.space.name}' could not be "
                                       f"evaluated: {exc}") from exc
        return self._calls[key]

    def value(self, e: x.ExpectExpr) -> F64:
        with np.errstate(all="ignore"):
            return self._value(e)

    def _value(self, e: x.ExpectExpr) -> F64:
        if e.op == "num":
            return np.full(self.n, e.value if e.value is not None else math.nan)
        if e.op == "ref":
            name = e.name or ""
            if self.space.input(name) is not None:
                return self.points[name]
            return self.outputs(self.points)[name]
        args = [self._value(a) for a in e.args]
        if e.op == "call":
            if e.name == "abs":
                return np.abs(args[0])
            if e.name in ("min", "max"):
                fold = np.minimum if e.name == "min" else np.maximum
                out = args[0]
                for a in args[1:]:
                    out = fold(out, a)
                return out
            inputs = {axis.name: _fit(a, axis, self.n)
                      for axis, a in zip(self.space.inputs, args, strict=True)}
            return self.outputs(inputs)[e.name or ""]
        if e.op == "neg":
            return -args[0]
        a, b = args
        ops: dict[str, Callable[[F64, F64], F64]] = {
            "+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "^": np.power}
        return ops[e.op](a, b)


# ---- comparisons -----------------------------------------------------------------------------


def _tolerance(within: x.ExpectExpr | None) -> float:
    value = constant(within) if within is not None else None
    return x.DEFAULT_TOLERANCE if value is None else value


def _misses(op: x.CompareOp, a: F64, b: F64, tol: float) -> F64:
    """How far each point misses `a op b` (> 0: it fails; inf where a value is NaN).

    `=`, `<=` and `>=` hold within the tolerance; `<` and `>` are strict."""
    with np.errstate(invalid="ignore"):
        if op == "=":
            miss = np.abs(a - b) - tol
        elif op == "<=":
            miss = a - b - tol
        elif op == ">=":
            miss = b - a - tol
        elif op == "<":
            miss = np.where(a < b, -1.0, a - b + 1e-300)
        else:
            miss = np.where(a > b, -1.0, b - a + 1e-300)
    return np.where(np.isnan(a) | np.isnan(b), np.inf, miss)


def _shown(e: x.ExpectExpr, v: float) -> str:
    """`VR(d, -phi) = 40.05`, or just the number for a constant term."""
    return _g(v) if constant(e) is not None else f"{e.source()} = {_g(v)}"


def _why(op: x.CompareOp, left: x.ExpectExpr, right: x.ExpectExpr, a: float, b: float,
         tol: float) -> str:
    if math.isnan(a) or math.isnan(b):
        return f"{_shown(left, a)}, {_shown(right, b)}: a value is NaN"
    if op == "=":
        return (f"{_shown(left, a)} but {_shown(right, b)} (they differ by {abs(a - b):.3g}; "
                f"allowed {tol:g})")
    return f"{_shown(left, a)} is not {op} {_shown(right, b)}"


def compare_failure(comp: x.Comparison, terms: list[F64], where: Callable[[int], str]
                    ) -> tuple[str, int] | None:
    """The worst point where the chain fails, as (message, index); None when it holds."""
    tol = _tolerance(comp.within)
    worst: tuple[float, int, int] | None = None
    for k, op in enumerate(comp.ops):
        miss = _misses(op, terms[k], terms[k + 1], tol)
        miss = miss.reshape(len(miss), -1).max(axis=1) if miss.ndim > 1 else miss
        i = int(np.argmax(miss)) if len(miss) else 0
        if len(miss) and miss[i] > 0 and (worst is None or miss[i] > worst[0]):
            worst = (float(miss[i]), i, k)
    if worst is None:
        return None
    _, i, k = worst
    a, b = float(np.ravel(terms[k][i])[0]), float(np.ravel(terms[k + 1][i])[0])
    why = _why(comp.ops[k], comp.terms[k], comp.terms[k + 1], a, b, tol)
    at = where(i)
    return (f"{at}: {why}" if at else why), i


def _failure(message: str, span: Span | None) -> Diagnostic:
    return Diagnostic(Severity.ERROR, "expect-failed", message, span)


# ---- the forms ------------------------------------------------------------------------------


def _point(e: x.PointExpectation, space: Space, run: Callable[[Values], Values],
           result: Result) -> None:
    inputs = {a.name: _fit(constant(arg.value) or 0.0, a, 1)
              for a in space.inputs for arg in e.args if arg.port == a.name}
    terms = Terms(space, run, inputs)
    out = terms.outputs(inputs)
    at = point_text(inputs, 0, [a.name for a in space.inputs])
    for v in e.values:
        got = float(np.ravel(out[v.output])[0])
        want = constant(v.value)
        tol = _tolerance(v.within)
        if want is None or not (abs(got - want) <= tol):  # NaN fails too
            result.failures.append(_failure(
                f"{v.output} = {_g(got)} at {at}; expected {v.value.source()} within {tol:g}",
                v.span))
    result.checked = "1 point"


def _property(e: x.PropertyExpectation, space: Space, run: Callable[[Values], Values],
              settings: Settings, result: Result) -> None:
    points = sample(space.inputs, grid=settings.grid, random=settings.random, seed=settings.seed)
    terms = Terms(space, run, points)
    values = [terms.value(t) for t in e.comparison.terms]
    names = [a.name for a in space.inputs]
    failed = compare_failure(e.comparison, values, lambda i: f"at {point_text(points, i, names)}")
    if failed is not None:
        result.failures.append(_failure(f"fails {failed[0]}", e.comparison.span))
    result.checked = plural(terms.n, "point")


def _monotone(e: x.MonotoneExpectation, space: Space, run: Callable[[Values], Values],
              settings: Settings, result: Result) -> None:
    axis = space.input(e.input)
    assert axis is not None
    others = tuple(a for a in space.inputs if a.name != e.input)
    base = sample(others, grid=LINE_GRID, random=LINE_RANDOM, seed=settings.seed)
    lines = max(1, count(base)) if others else 1
    t = np.linspace(axis.lo, axis.hi, LINE_POINTS)
    inputs: Values = {a.name: np.repeat(base[a.name], LINE_POINTS, axis=0) for a in others}
    inputs[axis.name] = np.tile(t, lines)
    y = Terms(space, run, inputs).outputs(inputs)[e.output].reshape(lines, LINE_POINTS)
    with np.errstate(invalid="ignore"):
        step = np.diff(y, axis=1) * (1 if e.direction == "increasing" else -1)
    step = np.where(np.isnan(step), -np.inf, step)
    line, i = np.unravel_index(int(np.argmin(step)), step.shape)
    if step[line, i] < -x.DEFAULT_TOLERANCE:
        moves = "falls" if e.direction == "increasing" else "rises"
        rest = f" ({point_text(base, int(line), [a.name for a in others])})" if others else ""
        result.failures.append(_failure(
            f"{e.output} {moves} from {_g(y[line, i])} at {e.input} = {_g(t[i])} to "
            f"{_g(y[line, i + 1])} at {e.input} = {_g(t[i + 1])}{rest}",
            e.output_span.to(e.input_span) if e.output_span and e.input_span else e.span))
    result.checked = f"{plural(lines, 'line')} of {LINE_POINTS} points"


# ---- runs -----------------------------------------------------------------------------------

# What the scenarios that break `reached all`, `collided none`, ... did.
OUTCOME_FAILS = {("reached", "all"): "did not reach their target",
                 ("reached", "none"): "reached their target",
                 ("collided", "all"): "did not collide", ("collided", "none"): "collided"}


def _figures(compiled: CompiledModel, scenarios: ScenarioSet) -> list[dict[str, float | None]]:
    """Each scenario's figures (the names a run clause compares), simulated once."""
    res = run_scenarios(compiled, scenarios, record=False)
    shortest = shortest_lengths(scenarios.scenarios)
    rows: list[dict[str, float | None]] = []
    for k, sc in enumerate(scenarios.scenarios):
        clearance = float(res.min_clearance[0, k])
        rows.append({
            "reached": float(res.reached[0, k]), "collided": float(res.collided[0, k]),
            "J": float(res.J[0, k]), "shortest": shortest[k],
            "clearance": clearance if math.isfinite(clearance) else None,
            "time": float(res.time[0, k]),
            "paper_before": sc.paper.J_before if sc.paper else None,
            "paper_after": sc.paper.J_after if sc.paper else None,
        })
    return rows


def _on_scenario(names: list[str]) -> Callable[[int], str]:
    """Where a run comparison fails: `on NAME` of the scenarios compared."""
    return lambda i: f"on {names[i]}"


def _run(e: x.RunExpectation, compiled: CompiledModel, result: Result,
         cache: dict[Path, tuple[ScenarioSet, list[dict[str, float | None]]]]) -> None:
    assert e.span is not None
    found = run_file(e.path, e.span.file)
    if found is None:  # the checks report this; the file may have gone since
        raise ExpectationError(f"scenario file not found: '{e.path}'")
    if found not in cache:
        scenarios = load_scenarios(display_path(found))
        cache[found] = (scenarios, _figures(compiled, scenarios))
    scenarios, rows = cache[found]
    names = [sc.name for sc in scenarios.scenarios]
    for clause in e.clauses:
        if isinstance(clause, x.RunOutcome):
            hit = [n for n, r in zip(names, rows, strict=True) if r[clause.what]]
            wrong = [n for n in names if n not in hit] if clause.quantifier == "all" else hit
            if wrong:
                result.failures.append(_failure(
                    f"{plural(len(wrong), 'scenario')} of {len(names)} "
                    f"{OUTCOME_FAILS[clause.what, clause.quantifier]}: {', '.join(wrong)}",
                    clause.span))
            continue
        used = {r.name or "" for t in clause.terms for r in t.refs() if r.op == "ref"}
        keep = [k for k, r in enumerate(rows) if all(r[u] is not None for u in used)]
        if not keep:
            result.failures.append(_failure(f"no scenario of {display_path(found)} has "
                                            f"{', '.join(sorted(used))} to compare",
                                            clause.span))
            continue
        values = {u: np.array([float(rows[k][u] or 0.0) for k in keep]) for u in used}
        space = Space("run", e.path, tuple(Axis(u, u, 0.0, 0.0) for u in sorted(used)), ())
        terms = Terms(space, lambda _v: {}, values)
        failed = compare_failure(clause, [terms.value(t) for t in clause.terms],
                                 _on_scenario([names[k] for k in keep]))
        if failed is not None:
            result.failures.append(_failure(f"fails {failed[0]}", clause.span))
    result.checked = plural(len(names), "scenario")


# ---- all of them ----------------------------------------------------------------------------


def statement_text(e: x.Expectation, compiled: CompiledModel) -> str:
    """The statement as written, on one line (its name in reports)."""
    span = e.span
    text = compiled.model.sources.text(span.file) if span else None
    if span is None or text is None:
        return f"expect ({e.kind})"
    return " ".join(text[span.start:span.end].split())


def checked_here(e: x.Expectation, compiled: CompiledModel) -> bool:
    """Whether `fuzzydsl test` of this model checks `e`: a run drives the root file's main
    declaration, so an imported file's run expectations are its own model's business."""
    return not isinstance(e, x.RunExpectation) or (e.span is not None
                                                   and e.span.file == compiled.model.path)


def evaluate_expectations(compiled: CompiledModel, settings: Settings | None = None
                          ) -> list[Result]:
    """Every expectation the model checks (see `checked_here`), in source order."""
    settings = settings or Settings()
    runs: dict[Path, tuple[ScenarioSet, list[dict[str, float | None]]]] = {}
    results = []
    for e in compiled.model.ir.expectations:
        if not checked_here(e, compiled):
            continue
        result = Result(e, statement_text(e, compiled))
        started = time.monotonic()
        try:
            if isinstance(e, x.RunExpectation):
                _run(e, compiled, result, runs)
            else:
                space = space_of(compiled.model.ir, e.target)
                assert space is not None  # the checks resolved every target
                run = evaluator(compiled, space)
                if isinstance(e, x.PointExpectation):
                    _point(e, space, run, result)
                elif isinstance(e, x.PropertyExpectation):
                    _property(e, space, run, settings, result)
                else:
                    _monotone(e, space, run, settings, result)
        except ExpectationError as exc:
            result.errors.append(Diagnostic(Severity.ERROR, "expect-error", str(exc), e.span))
        except FuzzyDslError as exc:
            result.errors.extend(exc.diagnostics or [
                Diagnostic(Severity.ERROR, "expect-error", str(exc), e.span)])
        result.seconds = time.monotonic() - started
        results.append(result)
    return results


def broken_by(model: LoadedModel, texts: dict[str, str],
              settings: Settings | None = None) -> list[Diagnostic]:
    """What goes wrong with the model's expectations when its files read `texts` (by file as
    spans name them: a tuned model before it is written). Empty: every expectation holds."""
    sink = DiagnosticSink()
    overrides = {Path(f).resolve(): t for f, t in texts.items()}
    loaded = load_files(model.path, sink, texts=overrides)
    resolved = check_model(loaded.model, sink) if loaded.model is not None else {}
    if sink.errors or loaded.model is None:
        return sink.sorted()
    tuned = LoadedModel(loaded.model, collect_slots(loaded.model), [], loaded.sources, resolved)
    try:
        compiled = compile_model(tuned)
    except FuzzyDslError as exc:
        return exc.diagnostics
    return [d for r in evaluate_expectations(compiled, settings) for d in r.errors + r.failures]
