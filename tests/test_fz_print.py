"""fz_print: .fz text printed from IR reads back as the same meaning.

Whole bundled models go through the printer and back; hypothesis builds random IR
fragments (numbers, terms, tables, rules with every kind of consequent, system
expressions), prints them with `EXACT` and checks lowering gives the same nodes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT, VALID
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.lang import ir
from fuzzydsl.review.fz_print import EXACT, SHORT, exact_number, short_number

MODELS = [*sorted((ROOT / "models").rglob("*.fz")), *sorted(VALID.glob("*.fz"))]
EXAMPLES = settings(max_examples=80, deadline=None)


def _load(text: str, where: Path = VALID / "printed.fz") -> ir.Model:
    return fuzzydsl.load(where, text=text).ir


@pytest.mark.parametrize("path", MODELS, ids=[str(p.relative_to(ROOT)) for p in MODELS])
def test_whole_models_read_back(path: Path) -> None:
    model = fuzzydsl.load(path).ir
    text = EXACT.model(model)
    back = _load(text, path.with_name(f"printed_{path.name}"))
    assert back == model  # partitions too: written as their shorthand
    assert back.main == model.main


# ---- numbers ----------------------------------------------------------------------------

FINITE = st.floats(allow_nan=False, allow_infinity=False)


@given(FINITE)
@EXAMPLES
def test_exact_numbers_read_back_exactly(value: float) -> None:
    text = exact_number(value)
    back = _load(f"consts k {{\n  c = {text}\n}}\n").const_sets["k"].consts[0].value.value
    assert back == value or (back == 0 and value == 0)  # -0 is written as 0


@given(st.lists(FINITE, min_size=3, max_size=3, unique=True))
@EXAMPLES
def test_tunable_numbers_read_back(values: list[float]) -> None:
    lo, v, hi = sorted(values)
    num = ir.Num(value=v, tunable=ir.Bounds(lo=lo, hi=hi))
    back = _load(f"consts k {{\n  c = {EXACT.num(num)}\n}}\n").const_sets["k"].consts[0].value
    assert back == num


@pytest.mark.parametrize(("value", "short"), [
    (3.0, "3"), (-0.5, "-0.5"), (60.05612, "60.0561"), (1e20, "1e+20"), (2 / 3, "0.666667")])
def test_short_numbers_for_reviewers(value: float, short: str) -> None:
    assert short_number(value) == short == SHORT.num(ir.Num(value=value))
    assert SHORT.num(ir.Num(value=value, text="2 * 30")) == "2 * 30"  # as written wins


# ---- variables and tables -------------------------------------------------------------------

# Points on a 1e-6 grid: a subnormal gap between two parameters (tri(0, 5e-324, 1)) makes
# the membership code overflow, a problem of its own (reported), not of printing.
UNIT_POINTS = st.integers(0, 10**6).map(lambda k: k / 10**6)


@st.composite
def variables(draw: st.DrawFn) -> ir.Variable:
    """An input over [0, 1] with tri, trap and gauss terms whose parameters are valid."""
    terms = []
    for k in range(draw(st.integers(1, 4))):
        shape = draw(st.sampled_from(["tri", "trap", "gauss"]))
        if shape == "gauss":
            params = [draw(UNIT_POINTS), draw(st.floats(0.01, 1))]
        else:
            n = 3 + (shape == "trap")
            params = sorted(draw(st.lists(UNIT_POINTS, min_size=n, max_size=n, unique=True)))
        terms.append(ir.Term(name=f"T{k}", shape=shape,
                             params=[ir.Num(value=p) for p in params]))
    return ir.Variable(name="x", role="input", lo=ir.Num(value=0.0), hi=ir.Num(value=1.0),
                       unit=draw(st.sampled_from([None, "mm", "mm/s"])), terms=terms,
                       resolution=draw(st.sampled_from([None, 11])))


@given(variables())
@EXAMPLES
def test_variables_read_back(var: ir.Variable) -> None:
    assert _load("\n".join(EXACT.variable(var)) + "\n").variables["x"] == var


LABELS = ["Z", "M", "L"]
AXES = ["a", "b", "c"]
INPUTS = "".join(f"input {a} [0, 1] {{\n  Z M L = tri_partition()\n}}\n" for a in AXES)


@st.composite
def tables(draw: st.DrawFn) -> ir.Table:
    """A table over 1 to 3 inputs: numbers, `~` marks, empty cells, options."""
    n = draw(st.integers(1, 3))
    axes = AXES[:n]
    layout = tuple(draw(st.permutations(axes))) if n > 1 else tuple(axes)
    labels = {a: draw(st.permutations(LABELS)) for a in axes}
    all_tunable = draw(st.booleans())
    cells = []
    for key in _keys(axes):
        if draw(st.integers(0, 5)) == 0:
            continue  # `.`: no rule in that cell
        value = draw(st.floats(-5, 5, allow_nan=False))
        cells.append(ir.Cell(key=key, value=ir.Num(value=value), tunable=draw(st.booleans())))
    # Tunable cells need bounds; other tables may have them or not.
    needs_bounds = all_tunable or any(c.tunable for c in cells)
    bounds = ir.Bounds(lo=-5.0, hi=5.0) if needs_bounds or draw(st.booleans()) else None
    return ir.Table(name="T", axes=list(axes), layout=layout, labels=labels,
                    bounds=bounds, all_tunable=all_tunable, cells=cells)


def _keys(axes: list[str]) -> list[tuple[str, ...]]:
    keys: list[tuple[str, ...]] = [()]
    for _ in axes:
        keys = [(*k, lab) for k in keys for lab in LABELS]
    return keys


def _cell_meaning(t: ir.Table) -> dict[tuple[str, ...], tuple[float | None, bool]]:
    return {c.key: (c.value.value if c.value else None, c.tunable) for c in t.cells
            if not c.empty}


@given(tables())
@EXAMPLES
def test_tables_read_back(table: ir.Table) -> None:
    back = _load(INPUTS + "\n".join(EXACT.table(table)) + "\n").tables["T"]
    assert (back.axes, back.layout, back.labels) == (table.axes, table.layout, table.labels)
    assert (back.bounds, back.all_tunable) == (table.bounds, table.all_tunable)
    assert _cell_meaning(back) == _cell_meaning(table)


# ---- rules -----------------------------------------------------------------------------------

LEAVES = st.builds(lambda p, t: ir.IsCond(port=p, term=t),
                   st.sampled_from(AXES), st.sampled_from(LABELS))
CONDITIONS = st.recursive(
    LEAVES,
    lambda inner: st.one_of(
        st.builds(lambda a: ir.NotCond(args=(a,)), inner),
        st.builds(lambda cls, args: cls(args=args),
                  st.sampled_from([ir.AndCond, ir.OrCond]),
                  st.lists(inner, min_size=2, max_size=3))),
    max_leaves=6)
SMALL = st.floats(-100, 100, allow_nan=False).map(lambda v: 0.0 if v == 0 else v)


def _flat(c: ir.Condition) -> ir.Condition:
    """What lowering makes of a tree: and-in-and and or-in-or merged."""
    if isinstance(c, ir.IsCond):
        return c
    if isinstance(c, ir.NotCond):
        return ir.NotCond(args=(_flat(c.args[0]),))
    args = [b for a in c.args for b in ([_flat(a)] if type(a) is not type(c)
                                        else _flat(a).args)]
    return type(c)(args=args)


@st.composite
def sugeno_consequents(draw: st.DrawFn) -> ir.Consequent:
    """`y = FAST`, `y = 12.5`, `y = 12.5 tunable [..]` or a first-order `y = 2*a - c + 1`."""
    kind = draw(st.sampled_from(["label", "value", "tunable", "linear"]))
    if kind == "label":
        return ir.LabelConsequent(output="y", label=draw(st.sampled_from(["SLOW", "FAST"])))
    if kind == "value":
        return ir.ValueConsequent(output="y", value=ir.Num(value=draw(SMALL)))
    if kind == "tunable":
        v = draw(st.floats(0, 1))
        return ir.ValueConsequent(output="y",
                                  value=ir.Num(value=v, tunable=ir.Bounds(lo=0, hi=1)))
    names = draw(st.lists(st.sampled_from(AXES), min_size=1, max_size=3, unique=True))
    coeffs = {n: ir.Num(value=draw(SMALL.filter(lambda v: v != 0))) for n in names}
    return ir.LinearConsequent(output="y", value=ir.Num(value=draw(SMALL)), linear=coeffs)


def _conseq_meaning(c: ir.Consequent) -> tuple[Any, ...]:
    data = c.model_dump()
    linear = {k: v["value"] for k, v in (data["linear"] or {}).items() if v["value"] != 0}
    return c.output, data["term"], data["label"], data["value"], linear or None


@given(CONDITIONS, st.lists(sugeno_consequents(), min_size=1, max_size=3),
       st.sampled_from([None, 0.5, 0.25]))
@EXAMPLES
def test_sugeno_rules_read_back(cond: ir.Condition, thens: list[ir.Consequent],
                                weight: float | None) -> None:
    """Conditions keep only the parentheses precedence needs (or < and < not); every
    consequent form and weight reads back."""
    rule = ir.Rule(condition=cond, consequents=thens,
                   weight=None if weight is None else ir.Num(value=weight))
    ctrl = ir.Controller(name="k", inputs=[ir.Port(name=a, var=a) for a in AXES],
                         outputs=[ir.Port(name="y", var="y")],
                         defaults={"y": ir.Num(value=0.0)},
                         rule_blocks=[ir.RuleBlock(value_set="speed", rules=[rule])])
    text = (INPUTS + "output y [0, 1]\nconsts speed {\n  SLOW = 0.2\n  FAST = 0.8\n}\n"
            + "\n".join(EXACT.controller(ctrl)) + "\n")
    back = _load(text).controllers["k"].rule_blocks[0].rules[0]
    assert back.condition == _flat(cond)
    assert [_conseq_meaning(c) for c in back.consequents] == [_conseq_meaning(c) for c in thens]
    assert back.weight == rule.weight


MAMDANI_SETTINGS = st.fixed_dictionaries({
    # `or probor` cannot take an `and` over an `or` (checks/controllers.py): `max` only.
    "and_op": st.sampled_from(["min", "product"]), "or_op": st.just("max"),
    "implication": st.sampled_from(["min", "product"]),
    "aggregation": st.sampled_from(["max", "sum", "probor"]),
    "defuzzify": st.sampled_from([None, "centroid", "bisector", "mom", "som", "lom"])})


@given(MAMDANI_SETTINGS, st.lists(CONDITIONS, min_size=1, max_size=3))
@EXAMPLES
def test_mamdani_controllers_read_back(setting: dict[str, Any],
                                       conds: list[ir.Condition]) -> None:
    rules = [ir.Rule(condition=_flat(c), consequents=[
        ir.TermConsequent(output="y", term=LABELS[k % 3])]) for k, c in enumerate(conds)]
    ctrl = ir.Controller(name="k", inputs=[ir.Port(name=a, var=a) for a in AXES],
                         outputs=[ir.Port(name="y", var="y")], kind="mamdani", **setting,
                         defaults={"y": ir.Num(value=0.5)},
                         rule_blocks=[ir.RuleBlock(rules=rules)])
    text = (INPUTS + "output y [0, 1] resolution 51 {\n  Z M L = tri_partition()\n}\n"
            + "\n".join(EXACT.controller(ctrl)) + "\n")
    assert _load(text).controllers["k"] == ctrl


# ---- system expressions -------------------------------------------------------------------

REFS = st.sampled_from(["u", "w"]).map(lambda n: ir.RefExpr(name=n))
NUMS = st.floats(0, 50, allow_nan=False).map(lambda v: ir.NumExpr(num=ir.Num(value=v)))
EXPRS = st.recursive(
    st.one_of(REFS, NUMS),
    lambda inner: st.one_of(
        st.builds(lambda cls, a, b: cls(args=(a, b)),
                  st.sampled_from([ir.AddExpr, ir.SubExpr, ir.MulExpr, ir.DivExpr, ir.PowExpr]),
                  inner, inner),
        st.builds(lambda a: ir.NegExpr(args=(a,)), inner),
        st.builds(lambda a: ir.CallExpr(name="abs", args=[a]), inner),
        st.builds(lambda a, b: ir.CallExpr(name="max", args=[a, b]), inner, inner)),
    max_leaves=8)


def _expr_meaning(e: ir.Expr) -> tuple[Any, ...]:
    if isinstance(e, ir.NumExpr):
        return e.op, e.num.value
    if isinstance(e, ir.RefExpr):
        return e.op, e.name
    assert isinstance(e, ir.CallExpr | ir.NegExpr | ir.BinaryExpr)
    return e.op, getattr(e, "name", None), tuple(_expr_meaning(a) for a in e.args)


@given(EXPRS)
@EXAMPLES
def test_system_expressions_read_back(expr: ir.Expr) -> None:
    """Parentheses only where precedence needs them: `^` binds right and above `-x`."""
    system = ir.System(name="s", inputs=[ir.SysPort(name="u", var="y"),
                                         ir.SysPort(name="w", var="y")],
                       outputs=[ir.SysPort(name="v", var="y")],
                       assigns=[ir.Assign(name="v", expr=expr)])
    text = "output y [0, 1]\n" + "\n".join(EXACT.system(system)) + "\n"
    back = _load(text).systems["s"].assigns[0].expr
    assert _expr_meaning(back) == _expr_meaning(expr)


def test_shapes_of_interest_print_as_written() -> None:
    """Spot checks of the spellings users read in diffs and imported files."""
    linear = ir.LinearConsequent(output="y", value=ir.Num(value=-1.0), linear={
        "a": ir.Num(value=2.0), "b": ir.Num(value=-1.0), "c": ir.Num(value=0.0)})
    assert SHORT.consequent(linear) == "y = 2*a - b - 1"
    assert EXACT.num(ir.Num(value=math.pi)) == repr(math.pi)
    term = ir.Term(name="N", shape="gauss", params=[ir.Num(value=0), ir.Num(value=60.05612)])
    assert SHORT.term(term) == "gauss(0, 60.0561)"


@pytest.mark.parametrize(("call", "shorthand"), [
    ("gauss_partition()", True), ("gauss_partition(0.25)", True), ("tri_partition()", True),
    ("gauss_partition(0.123456789)", False)])  # kept to 6 digits: the terms are written out
def test_partitions_print_as_their_shorthand_when_exact(call: str, shorthand: bool) -> None:
    text = f"input x [-1, 3] {{\n  A B C = {call}\n}}\n"
    var = _load(text).variables["x"]
    printed = "\n".join(EXACT.variable(var)) + "\n"
    assert (printed == text) is shorthand
    back = _load(printed).variables["x"]
    assert [t.params for t in back.terms] == [t.params for t in var.terms]
