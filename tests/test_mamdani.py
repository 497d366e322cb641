"""Mamdani inference against a plain one-sample-at-a-time reference (issue 7).

The reference reads the model's rules as written (not the compiled plan), evaluates
them with Python floats and a hand-written defuzzifier per method, following the
definitions in docs/formats.md 1.5 (fuzzylite's integral defuzzifiers).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.backends.mamdani import defuzzify
from fuzzydsl.lang import ir

ROOT = Path(__file__).resolve().parents[1]
MAMDANI = ROOT / "tests" / "fixtures" / "formats" / "mamdani.fz"
DEFUZZIFIERS = ["centroid", "bisector", "mom", "som", "lom"]
IMPLICATIONS = ["min", "product"]
AGGREGATIONS = ["max", "sum", "probor"]


def mu(term: ir.Term, x: float) -> float:
    """Membership by hand, one float at a time (independent of fuzzydsl.lang.membership)."""
    p = [q.value for q in term.params]
    if term.shape in ("tri", "trap"):
        a, b, c, d = (p[0], p[1], p[1], p[2]) if term.shape == "tri" else p
        if x < a or x > d:
            return 0.0
        if b <= x <= c:
            return 1.0
        return (x - a) / (b - a) if x < b else (d - x) / (d - c)
    if term.shape == "gauss":
        return math.exp(-(((x - p[0]) / p[1]) ** 2))
    if term.shape == "gauss_sd":
        return math.exp(-0.5 * ((x - p[0]) / p[1]) ** 2)
    if term.shape == "bell":
        return 1.0 / (1.0 + abs((x - p[2]) / p[0]) ** (2 * p[1]))
    assert term.shape == "sigmoid"
    return 1.0 / (1.0 + math.exp(-p[0] * (x - p[1])))


def degree(cond: ir.Condition, values: dict[str, float], model: ir.Model,
           ctrl: ir.Controller) -> float:
    """The condition's truth, straight from the tree (not the clause expansion)."""
    if isinstance(cond, ir.IsCond):
        port = ctrl.input_port(cond.port)
        assert port is not None
        var = model.variables[port.var]
        term = next(t for t in var.terms if t.name == cond.term)
        return mu(term, values[cond.port])
    args = [degree(a, values, model, ctrl) for a in cond.args]
    if isinstance(cond, ir.NotCond):
        return 1.0 - args[0]
    if isinstance(cond, ir.AndCond):
        return min(args) if ctrl.and_op == "min" else math.prod(args)
    out = args[0]
    for a in args[1:]:
        out = max(out, a) if ctrl.or_op == "max" else out + a - out * a
    return out


def ref_defuzz(method: str, xs: list[float], ys: list[float]) -> float | None:
    total = sum(ys)
    if total <= 0:
        return None
    if method == "centroid":
        return sum(x * y for x, y in zip(xs, ys, strict=True)) / total
    if method == "bisector":
        acc, gaps = 0.0, []
        for y in ys:
            acc += y
            gaps.append(acc)
        gaps = [abs(g / acc - 0.5) for g in gaps]
        best = min(gaps)
        chosen = [x for x, g in zip(xs, gaps, strict=True) if g == best]
        return sum(chosen) / len(chosen)
    top = max(ys)
    at = [x for x, y in zip(xs, ys, strict=True) if y == top and y > 0]
    return {"mom": sum(at) / len(at), "som": min(at), "lom": max(at)}[method]


def reference(model: ir.Model, ctrl: ir.Controller, values: dict[str, float]
              ) -> dict[str, float]:
    """Outputs of a Mamdani controller for one sample, rule by rule."""
    values = {p.name: min(max(values[p.name], model.variables[p.var].lo.value),
                          model.variables[p.var].hi.value) for p in ctrl.inputs}
    activated: dict[str, list[tuple[float, ir.Term]]] = {p.name: [] for p in ctrl.outputs}
    for use in ctrl.tables:
        table = model.tables[use.table]
        out_var = model.variables[ctrl.output_port(use.output).var]  # type: ignore[union-attr]
        for cell in table.cells:
            if cell.label is None:
                continue
            w = 1.0
            for axis, label in zip(table.axes, cell.key, strict=True):
                leaf = ir.IsCond(port=axis, term=label)
                d = degree(leaf, values, model, ctrl)
                w = min(w, d) if ctrl.and_op == "min" else w * d
            activated[use.output].append((w, next(t for t in out_var.terms
                                                  if t.name == cell.label)))
    for block in ctrl.rule_blocks:
        for rule in block.rules:
            w = degree(rule.condition, values, model, ctrl)
            w *= rule.weight.value if rule.weight else 1.0
            for c in rule.consequents:
                var = model.variables[ctrl.output_port(c.output).var]  # type: ignore[union-attr]
                assert isinstance(c, ir.TermConsequent)
                activated[c.output].append((w, next(t for t in var.terms if t.name == c.term)))
    out = {}
    for port in ctrl.outputs:
        var = model.variables[port.var]
        res = var.resolution or 0
        step = (var.hi.value - var.lo.value) / res
        xs = [var.lo.value + (i + 0.5) * step for i in range(res)]
        ys = []
        for x in xs:
            agg = 0.0
            for w, term in activated[port.name]:
                m = mu(term, x)
                a = min(w, m) if ctrl.implication == "min" else w * m
                agg = {"max": max(agg, a), "sum": agg + a, "probor": agg + a - agg * a}[
                    ctrl.aggregation]
            ys.append(agg)
        value = ref_defuzz(ctrl.defuzzifier, xs, ys)
        out[port.name] = ctrl.defaults[port.name].value if value is None else value
    return out


def variant(implication: str, aggregation: str, defuzzify_: str, tmp_path: Path
            ) -> fuzzydsl.LoadedModel:
    text = (MAMDANI.read_text().replace("implication min", f"implication {implication}")
            .replace("aggregation max", f"aggregation {aggregation}")
            .replace("defuzzify centroid", f"defuzzify {defuzzify_}"))
    return fuzzydsl.load(tmp_path / "variant.fz", text=text)


@pytest.mark.parametrize("defuzzify_", DEFUZZIFIERS)
@pytest.mark.parametrize("aggregation", AGGREGATIONS)
@pytest.mark.parametrize("implication", IMPLICATIONS)
def test_every_combination_matches_the_reference(implication: str, aggregation: str,
                                                 defuzzify_: str, tmp_path: Path) -> None:
    model = variant(implication, aggregation, defuzzify_, tmp_path)
    compiled = fuzzydsl.compile(model).controller("climate")
    rng = np.random.default_rng(3)
    temp, hum = rng.uniform(-5, 45, 30), rng.uniform(-10, 110, 30)
    got = compiled.evaluate(temp=temp, hum=hum)
    ctrl = model.ir.controllers["climate"]
    for i in range(temp.size):
        ref = reference(model.ir, ctrl, {"temp": temp[i], "hum": hum[i]})
        for name, value in ref.items():
            # maxima and bisector choose grid points: equal up to rounding of the set
            assert got[name][i] == pytest.approx(value, abs=1e-9), (name, i)


def test_batches_are_chunked_without_changing_results(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    import fuzzydsl.backends.mamdani as mamdani

    model = variant("product", "probor", "bisector", tmp_path)
    compiled = fuzzydsl.compile(model).controller("climate")
    rng = np.random.default_rng(5)
    x = np.column_stack([rng.uniform(0, 40, 500), rng.uniform(0, 100, 500)])
    whole = compiled.evaluate_array(x)
    monkeypatch.setattr(mamdani, "MAMDANI_CHUNK_ELEMENTS", 1000)
    assert np.array_equal(compiled.evaluate_array(x), whole)


def test_no_rule_fired_gives_the_declared_default(tmp_path: Path) -> None:
    text = MAMDANI.read_text().replace("fan = table fan_grid", "").replace(
        "then vent is open", "then vent is open\n    if temp is cold then fan is low")
    model = fuzzydsl.load(tmp_path / "d.fz", text=text)
    compiled = fuzzydsl.compile(model).controller()
    out = compiled.evaluate(temp=[30.0, 4.0], hum=[40.0, 40.0])  # cold(30) = 0: none fires
    assert out["fan"][0] == 0.0
    assert out["fan"][1] == pytest.approx(30.0, abs=0.5)  # low = tri(10, 30, 50)


def test_bisector_takes_the_mean_of_equally_close_points() -> None:
    grid = np.array([0.5, 1.5, 2.5, 3.5])
    agg = np.array([[1.0, 0.0, 0.0, 1.0]])  # cumulative 1, 1, 1, 2: three points tie at 0
    value, fired = defuzzify(3, grid, agg)
    assert fired[0] and value[0] == pytest.approx((0.5 + 1.5 + 2.5) / 3)


def test_maxima_use_exact_equality() -> None:
    grid = np.array([0.0, 1.0, 2.0])
    agg = np.array([[0.5, 0.5 - 1e-13, 0.5]])
    assert defuzzify(4, grid, agg)[0][0] == 1.0  # mean of 0 and 2 only
    assert defuzzify(5, grid, agg)[0][0] == 0.0
    assert defuzzify(6, grid, agg)[0][0] == 2.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8))
def test_defuzzified_values_lie_in_the_universe(levels: list[float]) -> None:
    grid = np.linspace(0.05, 0.95, 8)
    agg = np.array([levels])
    for code in range(2, 7):
        value, fired = defuzzify(code, grid, agg)
        if fired[0]:
            assert grid[0] - 1e-12 <= value[0] <= grid[-1] + 1e-12
