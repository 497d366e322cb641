"""explain: memberships, firing strengths and outputs against sums done by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fuzzydsl import api
from fuzzydsl.cli.main import main
from fuzzydsl.review.explain import (
    ExplainError,
    explain_controller,
    explain_system,
    parse_inputs,
    system_inputs,
)

MODEL = """\
input x [0, 10] {
  A = gauss(2, 3)
  B = gauss(8, 3)
}
input y [-1, 1] {
  N = gauss(-1, 0.8)
  P = gauss(1, 0.8)
}
output o [0, 100]

consts k {
  LO = 10
  HI = 90
}

table T(x, y) : k {
  x \\ y | N   P
  A     | LO  HI
  B     | HI  LO
}

controller tab(x, y) -> (o) {
  and product
  default 0
  o = table T
}

controller rul(x, y) -> (o) {
  and min
  default 0
  rules {
    if x is A and y is P then o = 20
    if x is B or y is N then o = 80 weight 0.5
    if not x is A then o = 50
  }
}

system s(a[1..2]: x, b: y) -> (out: o) {
  t[i] = tab(a[i], b) for i in 1..2
  out = t[1].o + t[2].o
}
"""


def line_of(start: str) -> int:
    """The 1-based line of MODEL that starts with `start`."""
    return next(n for n, line in enumerate(MODEL.splitlines(), 1) if line.startswith(start))


def gauss(x: float, c: float, s: float) -> float:
    """Paper eq. (5), by hand."""
    return math.exp(-(((x - c) / s) ** 2))


def mu(x: float, y: float) -> dict[str, float]:
    return {"A": gauss(x, 2, 3), "B": gauss(x, 8, 3), "N": gauss(y, -1, 0.8),
            "P": gauss(y, 1, 0.8)}


def table_output(x: float, y: float) -> float:
    m = mu(x, y)
    w = {("A", "N"): m["A"] * m["N"], ("A", "P"): m["A"] * m["P"],
         ("B", "N"): m["B"] * m["N"], ("B", "P"): m["B"] * m["P"]}
    value = {("A", "N"): 10, ("A", "P"): 90, ("B", "N"): 90, ("B", "P"): 10}
    return sum(w[k] * value[k] for k in w) / sum(w.values())


@pytest.fixture(scope="module")
def compiled(tmp_path_factory: pytest.TempPathFactory) -> api.CompiledModel:
    path = tmp_path_factory.mktemp("explain") / "tiny.fz"
    path.write_text(MODEL)
    return api.compile(api.load(path))


def test_table_controller(compiled: api.CompiledModel) -> None:
    x, y = 4.0, 0.25
    r = explain_controller(compiled.controllers["tab"].plan, [x, y], min_strength=0.0)
    m = mu(x, y)
    assert r.inputs[0].degrees == pytest.approx({"A": m["A"], "B": m["B"]}, rel=1e-12)
    assert r.inputs[1].degrees == pytest.approx({"N": m["N"], "P": m["P"]}, rel=1e-12)
    strengths = {rule.source: rule.strength for rule in r.rules}
    assert strengths == pytest.approx({
        "T[A,N]": m["A"] * m["N"], "T[A,P]": m["A"] * m["P"],
        "T[B,N]": m["B"] * m["N"], "T[B,P]": m["B"] * m["P"]}, rel=1e-12)
    # Strongest first; the table cell's line in the .fz file.
    assert [rule.strength for rule in r.rules] == sorted(strengths.values(), reverse=True)
    at = {rule.source: rule.at for rule in r.rules}
    assert at["T[A,P]"] is not None and at["T[A,P]"].endswith(f"tiny.fz:{line_of('  A     |')}")
    assert at["T[B,N]"] is not None and at["T[B,N]"].endswith(f"tiny.fz:{line_of('  B     |')}")
    assert {rule.source: rule.then["o"] for rule in r.rules}["T[A,P]"] == 90.0
    assert r.outputs["o"] == pytest.approx(table_output(x, y), rel=1e-12)


def test_rule_controller_min_or_not_weight(compiled: api.CompiledModel) -> None:
    x, y = 3.0, -0.4
    r = explain_controller(compiled.controllers["rul"].plan, [x, y], min_strength=0.0)
    m = mu(x, y)
    w1 = min(m["A"], m["P"])
    w2 = 0.5 * max(m["B"], m["N"])
    w3 = 1.0 - m["A"]
    assert {rule.source: rule.strength for rule in r.rules} == pytest.approx(
        {"rul.rule1": w1, "rul.rule2": w2, "rul.rule3": w3}, rel=1e-12)
    lines = {rule.source: rule.at for rule in r.rules}
    rule2 = line_of("    if x is B or y is N")
    assert lines["rul.rule2"] is not None and lines["rul.rule2"].endswith(f"tiny.fz:{rule2}")
    expected = (20 * w1 + 80 * w2 + 50 * w3) / (w1 + w2 + w3)
    assert r.outputs["o"] == pytest.approx(expected, rel=1e-12)


def test_weak_rules_are_hidden(compiled: api.CompiledModel) -> None:
    r = explain_controller(compiled.controllers["tab"].plan, [0.0, -1.0], min_strength=0.05)
    m = mu(0.0, -1.0)
    assert all(rule.strength >= 0.05 for rule in r.rules)
    assert m["B"] * m["P"] < 0.05
    assert "T[B,P]" not in {rule.source for rule in r.rules}
    assert r.rules_hidden == 4 - len(r.rules)


def test_inputs_are_clamped_into_the_universe(compiled: api.CompiledModel) -> None:
    r = explain_controller(compiled.controllers["tab"].plan, [15.0, 0.0])
    assert r.inputs[0].value == 15.0
    assert r.inputs[0].used == 10.0
    assert r.inputs[0].degrees["B"] == pytest.approx(gauss(10, 8, 3), rel=1e-12)


def test_system_nodes_get_their_own_inputs(compiled: api.CompiledModel) -> None:
    graph = compiled.systems["s"]
    model = compiled.model.ir
    inputs = system_inputs(graph, model.systems["s"], model,
                           parse_inputs(["a=4,6", "b=0.25"]))
    e = explain_system(graph, inputs)
    assert [n.node for n in e.nodes] == ["t[1]", "t[2]"]
    assert [i.value for i in e.nodes[1].inputs] == [6.0, 0.25]
    assert e.nodes[1].outputs["o"] == pytest.approx(table_output(6, 0.25), rel=1e-12)
    assert e.outputs["out"] == pytest.approx(table_output(4, 0.25) + table_output(6, 0.25),
                                             rel=1e-12)
    assert e.signals["t.o"] == pytest.approx([table_output(4, 0.25), table_output(6, 0.25)])


def test_unspecified_members_sit_at_the_far_end(compiled: api.CompiledModel) -> None:
    graph = compiled.systems["s"]
    model = compiled.model.ir
    inputs = system_inputs(graph, model.systems["s"], model, parse_inputs(["a[1]=4", "b=0"]))
    assert inputs["a"].tolist() == [[4.0, 10.0]]
    e = explain_system(graph, inputs, node="t[2]")
    assert [n.node for n in e.nodes] == ["t[2]"]
    assert e.nodes[0].inputs[0].value == 10.0


def test_bad_requests(compiled: api.CompiledModel) -> None:
    graph = compiled.systems["s"]
    model = compiled.model.ir
    with pytest.raises(ExplainError, match="no node 'q'"):
        explain_system(graph, {"a": [[1.0, 2.0]], "b": [0.0]}, node="q")
    with pytest.raises(ExplainError, match="needs one number"):
        system_inputs(graph, model.systems["s"], model, parse_inputs(["a=1,2"]))
    with pytest.raises(ExplainError, match="takes 2 values"):
        system_inputs(graph, model.systems["s"], model, parse_inputs(["a=1,2,3", "b=0"]))
    with pytest.raises(ExplainError, match="expected NAME=VALUE"):
        parse_inputs(["a"])


def test_cli_text_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "tiny.fz"
    path.write_text(MODEL)
    argv = ["explain", str(path), "--controller", "tab", "--input", "x=4", "--input", "y=0.25"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    m = mu(4, 0.25)
    assert f"x = 4: A {m['A']:.4f}  B {m['B']:.4f}" in out
    assert f"outputs: o = {table_output(4, 0.25):.6g}" in out
    assert main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["nodes"][0]["outputs"]["o"] == pytest.approx(table_output(4, 0.25), rel=1e-12)
    assert main(["explain", str(path), "--input", "a=1,2", "--input", "b=0",
                 "--node", "t[1]"]) == 0
    assert "t[1] (tab):" in capsys.readouterr().out
    assert main(["explain", str(path), "--controller", "tab", "--input", "x=1"]) == 2
    assert "missing y" in capsys.readouterr().err


def test_rule_block_rules_show_their_text_and_line(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "tiny.fz"
    path.write_text(MODEL)
    assert main(["explain", str(path), "--controller", "rul", "--input", "x=4",
                 "--input", "y=-0.5"]) == 0
    out = capsys.readouterr().out.splitlines()
    a, b, n = gauss(4, 2, 3), gauss(4, 8, 3), gauss(-0.5, -1, 0.8)
    # Strongest first: rule 3 (not A), rule 2 (B or N, weight 0.5), rule 1 (A and P).
    w = {"rul.rule1": min(a, gauss(-0.5, 1, 0.8)), "rul.rule2": max(b, n) * 0.5,
         "rul.rule3": 1 - a}
    texts = {"rul.rule1": "if x is A and y is P then o = 20",
             "rul.rule2": "if x is B or y is N then o = 80 weight 0.5",
             "rul.rule3": "if not x is A then o = 50"}
    lines = {"rul.rule1": line_of("    if x is A"), "rul.rule2": line_of("    if x is B"),
             "rul.rule3": line_of("    if not x")}
    order = sorted(w, key=lambda k: -w[k])
    rules_at = out.index("  rules fired (3 of 3 shown, strongest first):")
    got = out[rules_at + 1:rules_at + 4]
    assert [g.split("  (")[0] for g in got] == [f"    {w[k]:.4f}  {k}  {texts[k]}" for k in order]
    assert all(g.endswith(f"tiny.fz:{lines[k]})") for g, k in zip(got, order, strict=True))


MAMDANI = """\
input temp [0, 40] {
  COLD WARM HOT = tri_partition()
}
output fan [0, 100] % resolution 101 {
  OFF = trap(0, 0, 10, 30)
  LOW = tri(20, 45, 70)
  HIGH = trap(60, 90, 100, 100)
}
controller cooler(temp) -> (fan) {
  kind mamdani
  default 0
  rules {
    if temp is WARM then fan is LOW
    if temp is HOT then fan is HIGH
  }
}
"""


def test_mamdani_aggregated_set_by_hand(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "cooler.fz"
    path.write_text(MAMDANI)
    model = api.load(path)
    assert model.ir.variables["fan"].unit == "%"  # '%' is a unit
    plan = api.compile(model).controllers["cooler"].plan
    (s,) = explain_controller(plan, [33.0]).output_sets
    warm, hot = (40 - 33) / 20, (33 - 20) / 20  # tri_partition over [0, 40]: peaks 0, 20, 40
    grid = [(k + 0.5) * 100 / 101 for k in range(101)]  # midpoints of 101 cells of [0, 100]

    def low(x: float) -> float:
        return max(0.0, min((x - 20) / 25, (70 - x) / 25))

    def high(x: float) -> float:
        return max(0.0, min((x - 60) / 30, 1.0))

    want = [max(min(warm, low(x)), min(hot, high(x))) for x in grid]
    assert s.grid == pytest.approx(grid, abs=1e-12)
    assert s.degrees == pytest.approx(want, abs=1e-12)
    first = next(x for x, m in zip(grid, want, strict=True) if m > 0)
    assert s.support == pytest.approx((first, grid[-1])) and s.peak == pytest.approx(hot)
    assert s.area == pytest.approx(sum(want) * 100 / 101, rel=1e-12)
    centroid = sum(x * m for x, m in zip(grid, want, strict=True)) / sum(want)
    assert s.value == pytest.approx(centroid, rel=1e-12)
    assert main(["explain", str(path), "--input", "temp=33"]) == 0
    out = capsys.readouterr().out.splitlines()
    head = next(k for k, line in enumerate(out) if line.startswith("  aggregated set fan"))
    peak_from = next(x for x, m in zip(grid, want, strict=True) if m == pytest.approx(hot))
    assert out[head] == (f"  aggregated set fan (101 points): support [{first:.4g}, "
                         f"{grid[-1]:.4g}], peak {hot:.4f} at [{peak_from:.4g}, "
                         f"{grid[-1]:.4g}], area {sum(want) * 100 / 101:.4g}")
    xs = [grid[k] for k in range(0, 101, 10)]
    assert out[head + 1] == "    fan " + " ".join(f"{x:>6.4g}" for x in xs)
    assert out[head + 2] == "     mu " + " ".join(
        f"{want[k]:>6.3f}" for k in range(0, 101, 10))
