"""`fuzzydsl check`: each analysis on fixtures made to have, and not have, its defect."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.analysis import analyse
from fuzzydsl.analysis.bounds import SystemBounds, controller_bounds, sample_system
from fuzzydsl.analysis.completeness import completeness
from fuzzydsl.analysis.monotonicity import axis_report
from fuzzydsl.cli.main import main
from fuzzydsl.lang.membership import evaluate

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "tests" / "fixtures" / "check"
BUNDLED = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "models").rglob("*.fz"))


def findings(name: str, *codes: str) -> list[str]:
    """`file:line: code: message` of each finding with one of `codes`, in source order."""
    report = analyse(fuzzydsl.compile(fuzzydsl.load(FIX / name)))
    return [f"{Path(d.span.file).name}:{d.span.line}: {d.code}: {d.message}"
            for d in sorted(report.diagnostics, key=lambda d: d.span.line if d.span else 0)
            if d.code in codes and d.span is not None]


def test_redundant_and_contradictory_rules_name_the_earlier_line() -> None:
    assert findings("conflicts.fz", "redundant-rule", "contradictory-rules") == [
        "conflicts.fz:13: redundant-rule: rule repeats the rule at line 11 of controller "
        "'c': same antecedent, same consequent",
        "conflicts.fz:14: contradictory-rules: rule contradicts the rule at line 12 of "
        "controller 'c': same antecedent, but 'u' is 1 there and 0.5 here",
    ]


def test_unused_terms_constants_tables_but_not_headers_or_partitions() -> None:
    assert findings("unused.fz", "unused-term", "unused-constant", "unused-table") == [
        "unused.fz:12: unused-term: term 'C' of 'z' is used by no rule or table",
        "unused.fz:17: unused-constant: constant 'HALF' of 'level' is used by no rule or "
        "table",
        "unused.fz:27: unused-table: table 'SPARE' is used by no controller",
    ]


def test_imported_declarations_warn_only_with_all_files(tmp_path: Path) -> None:
    (tmp_path / "unused.fz").write_text((FIX / "unused.fz").read_text())
    root = tmp_path / "root.fz"
    root.write_text('import "unused.fz"\n')
    compiled = fuzzydsl.compile(fuzzydsl.load(root))
    codes = {"unused-term", "unused-constant", "unused-table"}
    assert not [d for d in analyse(compiled).diagnostics if d.code in codes]
    assert len([d for d in analyse(compiled, all_files=True).diagnostics
                if d.code in codes]) == 3


def test_a_library_without_controllers_reports_nothing_unused() -> None:
    report = analyse(fuzzydsl.compile(fuzzydsl.load(ROOT / "models/rules/velocity.fz")))
    assert [d.code for d in report.diagnostics] == ["non-monotone-axis"] * 2


def test_a_clean_model_has_no_finding(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "--strict", str(FIX / "clean.fz")]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    assert out.out.splitlines()[-1] == "no findings"


def test_strict_makes_findings_errors_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(FIX / "bounds.fz")]) == 0
    assert ": warning: system 's': output 'raw'" in capsys.readouterr().err
    assert main(["check", "--strict", str(FIX / "bounds.fz")]) == 2
    out = capsys.readouterr()
    assert ": error: system 's': output 'raw'" in out.err
    assert out.out.splitlines()[-1] == "1 error"


def test_json_lists_diagnostics_and_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "--json", str(FIX / "bounds.fz")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [(d["code"], d["line"], d["column"]) for d in data["diagnostics"]] == [
        ("output-bound", 18, 3)]
    assert data["diagnostics"][0]["message"] == (
        "system 's': output 'raw' can reach [4, 20] (interval bound), outside its universe "
        "'big' [0, 10]; 2000 sampled inputs reach [4.989, 19]")
    assert {(b["owner"], b["output"], b["lo"], b["hi"]) for b in data["bounds"]} == {
        ("controller 'c'", "y", 1.0, 5.0), ("system 's'", "raw", 4.0, 20.0),
        ("system 's'", "safe", 4.0, 10.0)}


# ---- completeness ----------------------------------------------------------------------


def test_gaps_are_reported_where_no_rule_fires() -> None:
    assert findings("conflicts.fz", "incomplete") == [
        "conflicts.fz:8: incomplete: controller 'c': the rules of 'w' fire with a total "
        "strength of only 0 at a = 1, b = 0, below 0.001 (lowest of 40000 grid samples; it "
        "may be lower between them)"]
    assert findings("clean.fz", "incomplete") == []


def test_exact_minimum_of_a_gaussian_grid_matches_brute_force() -> None:
    model = fuzzydsl.load(FIX / "monotone.fz")
    (result,) = completeness(fuzzydsl.compile(model).controllers["r"].plan)
    assert result.exact
    # Independently: the sum over every cell of the product of memberships, on a fine grid.
    grids = []
    for name in ("d", "e"):
        var = model.ir.variables[name]
        x = np.linspace(var.lo.value, var.hi.value, 2001)[:, None]
        mu = np.hstack([evaluate(t.shape, x, np.array([[p.value for p in t.params]]))
                        for t in var.terms])
        grids.append(mu)
    total = np.einsum("ai,bj->ab", grids[0], grids[1])
    brute = float(total.min())
    assert brute - 1e-6 <= result.minimum <= brute + 1e-12
    # The minimum is taken where it is said to be (two mirror points tie here).
    at = 1.0
    for name in ("d", "e"):
        x = np.array([[result.at[name]]])
        at *= sum(float(evaluate(t.shape, x, np.array([[p.value for p in t.params]]))[0, 0])
                  for t in model.ir.variables[name].terms)
    assert at == pytest.approx(result.minimum, rel=1e-12)


# ---- monotonicity ----------------------------------------------------------------------


def test_table_breaks_are_the_cells_against_the_axis_direction() -> None:
    assert findings("monotone.fz", "non-monotone-table") == [
        "monotone.fz:7: non-monotone-table: table 'R' mostly rises along 'd', but 1 step "
        "goes the other way: (S, P) 2 -> (M, P) 1"]


def test_axes_not_monotone_by_design_are_notes(capsys: pytest.CaptureFixture[str]) -> None:
    assert findings("monotone.fz", "non-monotone-axis") == [
        "monotone.fz:7: non-monotone-axis: table 'R' is not monotone along 'e': 2 of 3 lines "
        "both rise and fall"]
    assert main(["check", "--strict", str(ROOT / "models/target_flc.fz")]) == 0
    out = capsys.readouterr()
    assert "velocity.fz:15:7: note: table 'VR' is not monotone along 'phi': 4 of 4 lines " \
        "both rise and fall" in out.err
    assert out.out.splitlines()[-1] == "2 notes"


def test_output_monotonicity_follows_the_table() -> None:
    found = findings("monotone.fz", "non-monotone-output")
    assert len(found) == 1 and found[0].startswith(
        "monotone.fz:21: non-monotone-output: controller 'r': 'u' mostly rises along 'd'")


def test_axis_report_majority_rule() -> None:
    v = np.array([[0.0, 1.0, 2.0], [0.0, 2.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 3.0]])
    rep = axis_report(v, 1)
    assert rep.direction == "rises" and rep.lines == 3
    assert [(b.where, b.i, b.before, b.after) for b in rep.breaks] == [((1,), 1, 2.0, 1.0)]
    assert axis_report(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 1.0]]), 1).direction is None


def test_the_paper_table_iv_misprint_is_found() -> None:
    report = analyse(fuzzydsl.compile(fuzzydsl.load(ROOT / "models/khepera_hierarchy.fz")))
    tables = [d.message for d in report.diagnostics if d.code == "non-monotone-table"]
    assert tables == ["table 'I_left' mostly rises along 'I2', but 1 step goes the other "
                      "way: (M, M, Z) 1 -> (M, L, Z) 0"]
    fixed = analyse(fuzzydsl.compile(fuzzydsl.load(ROOT / "models/variants/table4_fixed.fz")))
    assert not [d for d in fixed.diagnostics if d.code == "non-monotone-table"]


# ---- output bounds ---------------------------------------------------------------------


def test_the_hierarchy_can_command_more_than_its_wheel_range() -> None:
    report = analyse(fuzzydsl.compile(fuzzydsl.load(ROOT / "models/khepera_hierarchy.fz")))
    assert [d.message for d in report.diagnostics if d.code == "output-bound"] == [
        f"system 'khepera': output '{o}' can reach [0, 1440] (interval bound), outside its "
        f"universe 'V_wheel' [-400, 400]; 2000 sampled inputs reach {seen}"
        for o, seen in (("VR", "[45.23, 734.7]"), ("VL", "[65.97, 602.5]"))]


def test_system_bounds_contain_sampled_outputs() -> None:
    for path in ("models/khepera_hierarchy.fz", "tests/fixtures/check/bounds.fz"):
        compiled = fuzzydsl.compile(fuzzydsl.load(ROOT / path))
        ir = compiled.model.ir
        for name, graph in compiled.systems.items():
            sb = SystemBounds(graph, ir.systems[name], ir, {})
            out = sample_system(graph, ir.systems[name], ir, 500)
            for port, y in out.items():
                lo, hi = sb.signals[port]
                assert lo - 1e-9 <= y.min() and y.max() <= hi + 1e-9


@st.composite
def small_controller(draw: st.DrawFn) -> str:
    n_in = draw(st.integers(1, 2))
    names = ["x", "z"][:n_in]
    lines = []
    for v in names:
        lo = draw(st.integers(-3, 0))
        hi = lo + draw(st.integers(1, 4))
        shape = draw(st.sampled_from(["gauss_partition", "tri_partition"]))
        lines.append(f"input {v} [{lo}, {hi}] {{ A B C = {shape}() }}")
    lines.append("output y [-100, 100]")
    defuzz = draw(st.sampled_from(["weighted_average", "weighted_sum"]))
    and_op = draw(st.sampled_from(["product", "min"]))
    num = st.integers(-20, 20)
    default = draw(num)
    rules = []
    for key in itertools.product("ABC", repeat=n_in):
        if draw(st.booleans()):
            cond = " and ".join(f"{v} is {t}" for v, t in zip(names, key, strict=True))
            rhs = str(draw(num))
            if draw(st.booleans()):
                rhs = " + ".join(f"{draw(num)} * {v}" for v in names) + f" + {rhs}"
            weight = f" weight {draw(st.sampled_from(['0.5', '1']))}"
            rules.append(f"    if {cond} then y = {rhs}{weight}")
    if not rules:
        rules.append(f"    if {names[0]} is A then y = 1")
    lines += [f"controller c({', '.join(names)}) -> (y) {{", f"  and {and_op}",
              f"  defuzzify {defuzz}", f"  default {default}", "  rules {", *rules, "  }",
              "}"]
    return "\n".join(lines) + "\n"


@settings(max_examples=40, deadline=None)
@given(small_controller())
def test_controller_bounds_contain_dense_samples(text: str) -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load("random.fz", text=text))
    cc = compiled.controllers["c"]
    (lo, hi), = controller_bounds(cc.plan, {})
    axes = [np.linspace(cc.plan.input_lo[j], cc.plan.input_hi[j], 101)
            for j in range(len(cc.inputs))]
    x = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=-1)
    y = cc.evaluate_array(x)[:, 0]
    assert lo - 1e-9 <= y.min() and y.max() <= hi + 1e-9


@pytest.mark.parametrize("path", BUNDLED)
def test_check_runs_on_every_bundled_model(path: str,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(ROOT / path)]) == 0
    assert "Traceback" not in capsys.readouterr().err


def _expr(draw: st.DrawFn, depth: int) -> str:
    leaves = ["a.y", "b.y", "x1", str(draw(st.integers(-3, 3)))]
    if depth == 0 or draw(st.booleans()):
        return draw(st.sampled_from(leaves))
    left, right = _expr(draw, depth - 1), _expr(draw, depth - 1)
    form = draw(st.sampled_from(["({l} + {r})", "({l} - {r})", "({l} * {r})", "({l} / {r})",
                                 "min({l}, {r})", "max({l}, {r})", "abs({l})", "-{l}",
                                 "clip({l}, -1, 2)", "({l}) ^ 2"]))
    return form.format(l=left, r=right)


@st.composite
def expressions(draw: st.DrawFn) -> str:
    return _expr(draw, 3)


@settings(max_examples=40, deadline=None)
@given(expressions())
def test_system_bounds_contain_samples_of_random_expressions(expr: str) -> None:
    text = f"""input x [-1, 2] {{ LO HI = gauss_partition() }}
output y [-5, 5]
output big [-1000, 1000]
controller c(x) -> (y) {{
  default 0
  rules {{
    if x is LO then y = -2
    if x is HI then y = 3
  }}
}}
system s(x1: x, x2: x) -> (out: big) {{
  a = c(x1)
  b = c(x2)
  out = {expr}
}}
"""
    compiled = fuzzydsl.compile(fuzzydsl.load("random.fz", text=text))
    ir = compiled.model.ir
    graph = compiled.systems["s"]
    lo, hi = SystemBounds(graph, ir.systems["s"], ir, {}).signals["out"]
    axis = np.linspace(-1.0, 2.0, 61)
    x1, x2 = (m.ravel() for m in np.meshgrid(axis, axis, indexing="ij"))
    with np.errstate(all="ignore"):
        y = graph.evaluate(None, x1=x1, x2=x2)["out"]
    y = y[np.isfinite(y)]
    assert np.all(y >= lo - 1e-9 * (1 + abs(lo))) and np.all(y <= hi + 1e-9 * (1 + abs(hi)))


def test_bad_model_or_option_is_one_message_and_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(tmp_path / "missing.fz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err and "missing.fz" in err
    assert main(["check", "--threshold", "2", str(FIX / "clean.fz")]) == 2
    assert capsys.readouterr().err == (
        "fuzzydsl check: error: argument --threshold: expected a number in [0, 1], got '2' "
        "(see 'fuzzydsl check --help')\n")


def test_threshold_option_moves_the_warning() -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load(ROOT / "tests/fixtures/valid/shapes_rules.fz"))
    assert not [d for d in analyse(compiled).diagnostics if d.code == "incomplete"]
    found = [d.message for d in analyse(compiled, threshold=0.5).diagnostics
             if d.code == "incomplete"]
    assert len(found) == 2 and found[0].startswith(
        "controller 'pid': the rules of 'u' fire with a total strength of only 0.00868")


def test_a_nan_policy_brings_the_default_into_the_bound(tmp_path: Path) -> None:
    text = (FIX / "bounds.fz").read_text()
    path = tmp_path / "nan.fz"
    path.write_text(text.replace("  default 0\n", "  default 0\n  nan default\n", 1))
    compiled = fuzzydsl.compile(fuzzydsl.load(path))
    assert controller_bounds(compiled.controllers["c"].plan, {"y": False}) == [(0.0, 5.0)]
    plain = fuzzydsl.compile(fuzzydsl.load(FIX / "bounds.fz"))
    assert controller_bounds(plain.controllers["c"].plan, {"y": False}) == [(1.0, 5.0)]
