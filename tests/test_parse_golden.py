"""Golden parse tests: each valid fixture's IR against its checked-in JSON dump."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from conftest import ROOT, VALID, fixture_pairs

import fuzzydsl
from fuzzydsl.lang import ir
from fuzzydsl.review.fmt import format_checked

PAIRS = fixture_pairs(VALID, ".json")


def _dump(model: ir.Model) -> str:
    """A stable JSON text of a model's meaning (spans and number spellings left out)."""
    return json.dumps(model.model_dump(mode="json"), indent=1, sort_keys=True) + "\n"


@pytest.mark.parametrize(("model", "expected"), PAIRS, ids=[m.stem for m, _ in PAIRS])
def test_ir_matches_golden_dump(model: Path, expected: Path) -> None:
    loaded = fuzzydsl.load(model)
    assert _dump(loaded.ir) == expected.read_text(encoding="utf-8")
    assert loaded.warnings == []


def _load(name: str) -> ir.Model:
    return fuzzydsl.load(VALID / name).ir


def test_gauss_partition_facts() -> None:
    m = _load("gauss_table.fz")
    d = m.variables["d"]
    assert d.term_names() == ["NEAR", "MID", "FAR"]
    # Neighbours 350 mm apart cross at 0.5: exp(-(175/sigma)^2) = 0.5.
    sigma = 175.0 / math.sqrt(math.log(2.0))
    flat = [p.value for t in d.terms for p in t.params]
    assert flat == pytest.approx([0.0, sigma, 350.0, sigma, 700.0, sigma])
    phi = m.variables["phi"]
    assert phi.lo.value == pytest.approx(-math.pi / 2)
    assert [t.params[1].value for t in phi.terms] == pytest.approx([-math.pi / 2, 0, math.pi / 2])


def test_table_cells_are_keyed_in_signature_order() -> None:
    m = _load("gauss_table.fz")
    table = m.tables["V"]
    assert table.labels == {"d": ["NEAR", "MID", "FAR"], "phi": ["L", "Z", "R"]}
    cells = {c.key: c for c in table.cells}
    assert cells[("MID", "Z")].label == "FAST"
    assert cells[("MID", "Z")].tunable
    assert sum(c.tunable for c in table.cells) == 1
    assert cells[("NEAR", "R")].label == "STOP"


def test_three_input_grid_and_empty_cells() -> None:
    m = _load("tables_1d_3d.fz")
    t3 = m.tables["T3"]
    assert t3.layout == ("a", "b", "c")
    assert len(t3.cells) == 27
    cells = {c.key: c for c in t3.cells}
    # Row Z, group M (b), sub-column L (c) is printed `.`.
    assert cells[("Z", "M", "L")].empty
    assert cells[("M", "M", "M")].empty
    assert sum(c.empty for c in t3.cells) == 2
    assert cells[("Z", "L", "L")].tunable
    assert cells[("L", "Z", "M")].value is not None
    assert cells[("L", "Z", "M")].value.value == 2.0
    t1 = m.tables["T1"]
    assert t1.all_tunable and t1.bounds == ir.Bounds(lo=0, hi=2)
    assert [c.value.value for c in t1.cells if c.value] == [0.0, 1.0, 2.0]
    own = m.controllers["own"].tables[0]
    assert own.copy_ and own.bindings == ["x"]
    assert not m.controllers["shared"].tables[0].copy_


def test_rule_blocks_lower_to_condition_trees() -> None:
    pid = _load("shapes_rules.fz").controllers["pid"]
    assert (pid.and_op, pid.or_op) == ("min", "max")
    rules = pid.rule_blocks[0].rules
    assert len(rules) == 5
    assert rules[1].condition.op == "or"
    assert rules[1].weight is not None and rules[1].weight.value == 0.8
    third = rules[2]
    assert third.condition.op == "and"
    assert third.condition.args[1].op == "not"
    linear = third.consequents[0].linear
    assert linear is not None
    assert {k: v.value for k, v in linear.items()} == {"e": 0.5, "de": -0.25}
    assert third.consequents[0].value is not None
    assert third.consequents[0].value.value == pytest.approx(0.1)
    fourth = rules[3]
    assert fourth.condition.op == "not" and fourth.condition.args[0].op == "or"
    assert [c.output for c in fourth.consequents] == ["u", "w"]
    assert rules[4].condition.op == "not"  # `e is not ZERO`
    assert pid.defaults["w"].tunable == ir.Bounds(lo=0, hi=1)


def test_mamdani_settings() -> None:
    m = _load("mamdani.fz")
    c = m.controllers["cooler"]
    assert (c.kind, c.implication, c.aggregation, c.defuzzifier) == (
        "mamdani", "min", "max", "centroid")
    assert m.variables["fan"].resolution == 101
    assert m.tables["F"].value_set == "fan"


def test_system_instances_and_expressions() -> None:
    m = _load("system.fz")
    s = m.systems["guard"]
    assert m.main == "guard"
    family = s.instances[0]
    assert (family.name, family.controller, family.index_var, family.lo, family.hi) == (
        "s", "sensor", "i", 1, 4)
    assert s.inputs[0].count == (1, 4)
    assert [a.name for a in s.assigns] == ["sum_all", "total", "worst"]
    assert s.assigns[0].expr.op == "sum"
    assert s.assigns[1].expr.op == "call" and s.assigns[1].expr.name == "clip"
    assert s.assigns[2].expr.name == "max" and len(s.assigns[2].expr.args) == 4
    assert s.consts[0].value.tunable == ir.Bounds(lo=0, hi=1)


def test_layout_does_not_change_the_ir() -> None:
    """Spans and spacing stay out of equality: a re-aligned grid means the same."""
    path = VALID / "gauss_table.fz"
    text = path.read_text(encoding="utf-8")
    squeezed = text.replace("  NEAR    | STOP  SLOW  STOP", "NEAR|STOP SLOW STOP")
    squeezed = squeezed.replace("# A zero-order", "# comment moved\n\n# A zero-order")
    assert squeezed != text
    assert fuzzydsl.load(path, text=squeezed).ir == fuzzydsl.load(path).ir


def test_shipped_models_load() -> None:
    loaded = fuzzydsl.load(ROOT / "models" / "target_flc.fz")
    assert loaded.ir.main == "target"
    assert len(loaded.slots) == 70


# ---- the examples of docs/language.md ---------------------------------------------------

FENCE = re.compile(r"^```fz\n(.*?)^```", re.MULTILINE | re.DOTALL)


def _doc_examples() -> list[str]:
    text = (ROOT / "docs" / "language.md").read_text(encoding="utf-8")
    return FENCE.findall(text)


def test_language_doc_has_examples() -> None:
    blocks = _doc_examples()
    assert len(blocks) >= 15
    fragments = [b for b in blocks if b.startswith("# fragment")]
    assert len(fragments) < len(blocks) // 3


@pytest.mark.parametrize("block", _doc_examples())
def test_language_examples_load(block: str) -> None:
    if block.startswith("# fragment"):
        pytest.skip("a fragment, not a complete model")
    # As a file of models/, so that `import "rules/velocity.fz"` resolves.
    loaded = fuzzydsl.load(ROOT / "models" / "_doc_example.fz", text=block)
    assert loaded.ir.variables or loaded.ir.tables or loaded.ir.const_sets
    assert loaded.warnings == []
    fuzzydsl.compile(loaded)


# ---- the examples of docs/api.md ----------------------------------------------------------

PYTHON_FENCE = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)


def test_api_examples_run(monkeypatch: pytest.MonkeyPatch,
                          capsys: pytest.CaptureFixture[str]) -> None:
    """Each block runs after the ones before it, in one namespace, from the repository root."""
    blocks = PYTHON_FENCE.findall((ROOT / "docs" / "api.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 5
    monkeypatch.chdir(ROOT)
    namespace: dict[str, object] = {"__name__": "api_doc"}
    for block in blocks:
        exec(compile(block, "docs/api.md", "exec"), namespace)  # our own docs, not user text
    shown = capsys.readouterr().out
    assert "70 tunable slots" in shown
    assert "models/broken.fz:1:9: error: the universe needs lo < hi" in shown


@pytest.mark.parametrize("brk", ["\r", "\r\n"], ids=["CR", "CRLF"])
@pytest.mark.parametrize(("model", "expected"), PAIRS, ids=[m.stem for m, _ in PAIRS])
def test_line_endings_do_not_change_the_model(model: Path, expected: Path, brk: str) -> None:
    # A file saved with CR (old Mac) or CR LF (Windows) line ends is the same model.
    text = model.read_text(encoding="utf-8").replace("\n", brk)
    loaded = fuzzydsl.load(model, text=text)
    assert _dump(loaded.ir) == expected.read_text(encoding="utf-8")


@pytest.mark.parametrize("brk", ["\r", "\r\n"], ids=["CR", "CRLF"])
@pytest.mark.parametrize(("model", "expected"), PAIRS[:6], ids=[m.stem for m, _ in PAIRS[:6]])
def test_line_endings_do_not_change_the_formatted_text(model: Path, expected: Path,
                                                      brk: str) -> None:
    # The formatter keeps comments by line number: it must split lines as the parser does.
    text = model.read_text(encoding="utf-8")
    assert format_checked(text.replace("\n", brk), str(model)) == format_checked(text, str(model))


def test_every_terminal_is_named_in_the_grammar() -> None:
    """No code may depend on a name lark makes up (`__ANON_0`): every literal has its own."""
    from fuzzydsl.lang.parser import TOKEN_LABELS, _parser

    names = {t.name for t in _parser().terminals}
    assert not {n for n in names if n.startswith("__")}
    assert {"ARROW", "DOTDOT"} <= names and set(TOKEN_LABELS) - {"$END"} <= names


def test_every_declaration_kind_has_its_lowering() -> None:
    """Each alternative of the grammar's `item` rule is lowered by a transformer of its own."""
    from fuzzydsl.lang.lower import DECLARATIONS
    from fuzzydsl.lang.parser import _parser

    kinds = {str(r.expansion[0].name) for r in _parser().rules if r.origin.name == "item"}
    assert kinds == set(DECLARATIONS)


@pytest.mark.parametrize(("body", "expected"), [
    # The value of a constant defined twice is not evaluated: one error, not two.
    ("consts c {\n  A = 1\n  A = 1e999\n}\n", ["3:3 constant 'A' is defined twice in this set"]),
    # Nor the parameters of an unknown shape.
    ("input x [0, 1] {\n  A = trx(1e999, q)\n}\n", ["2:7 unknown membership shape 'trx'"]),
    # A misplaced generator: a controller's argument list, or any other call's.
    ("output y [0, 1]\nsystem s(a: y) -> (y: y) {\n  k1 = k(1 for i in 1..2)\n  y = 0\n}\n",
     ["3:10 a controller takes a list of arguments, not a generator"]),
    ("output y [0, 1]\nsystem s(a: y) -> (y: y) {\n  y = max(1 for i in 1..2)\n}\n",
     ["3:7 only sum(... for i in a..b) takes a generator, not max"]),
])
def test_lowering_evaluates_only_what_its_declaration_asks(body: str,
                                                           expected: list[str]) -> None:
    from fuzzydsl.lang.diagnostics import FuzzyDslError, Severity

    with pytest.raises(FuzzyDslError) as exc:
        fuzzydsl.load(VALID / "t.fz", text=body)
    found = [f"{d.span.line}:{d.span.column} {d.message}" for d in exc.value.diagnostics
             if d.span is not None and d.severity is Severity.ERROR]
    # The first two: exactly these errors; the others: these among the checks' errors.
    assert found == expected if "system" not in body else set(expected) <= set(found)
