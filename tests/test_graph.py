"""Controller graphs: the paper's hierarchy against a one-robot-at-a-time reference, rule
counts, shared and copied tables, and every graph error with its message and position."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import fuzzydsl
from fuzzydsl.cli.main import main
from fuzzydsl.lang.diagnostics import FuzzyDslError

sys.path.insert(0, str(Path(__file__).parent))
import reference_hierarchy as ref

ROOT = Path(__file__).resolve().parents[1]
HIERARCHY = ROOT / "models" / "khepera_hierarchy.fz"


@pytest.fixture(scope="module")
def hierarchy() -> fuzzydsl.CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(HIERARCHY))


def _reference_params(model: fuzzydsl.CompiledModel) -> dict[str, object]:
    # The reference is written from the paper; only the values the paper leaves open
    # (Fig. 6 speeds, the obstacle-distance universe) are read from the model.
    speeds = {c.name: c.value.value for c in model.model.ir.const_sets["speed"].consts}
    d_obs = model.model.ir.variables["d_obs"].hi.value
    return ref.paper_params(d_obs=d_obs, speeds=speeds)


def test_hierarchy_matches_reference(hierarchy: fuzzydsl.CompiledModel) -> None:
    rng = np.random.default_rng(11)
    n = 1500
    p = _reference_params(hierarchy)
    d_far = hierarchy.model.ir.variables["d_obs"].hi.value
    inputs = {
        "d_t": rng.uniform(-10, 800, n), "phi_t": rng.uniform(-np.pi, np.pi, n),
        "d_o": rng.uniform(0, d_far * 1.1, (n, 8)), "phi_o": rng.uniform(-2.0, 2.0, (n, 8)),
    }
    # A third of the sensors see nothing (the far end), as in the simulator.
    inputs["d_o"][rng.random((n, 8)) < 0.3] = d_far
    got = hierarchy.systems["khepera"].evaluate(probes=True, **inputs)
    for k in range(n):
        want = ref.hierarchy(inputs["d_t"][k], inputs["phi_t"][k], list(inputs["d_o"][k]),
                             list(inputs["phi_o"][k]), p)
        for ours, theirs in (("VR", "VR"), ("VL", "VL"), ("target.VR", "V_tR"),
                             ("left.I", "I_left"), ("free.ItL", "I_tL"), ("free.ItR", "I_tR")):
            assert abs(got[ours][k] - want[theirs]) <= 1e-12 * max(1.0, abs(want[theirs]))
        assert np.allclose(got["sensor.I0"][k], want["I0"], rtol=1e-12, atol=1e-12)
        assert np.allclose(got["sensor.VL"][k], want["V_Li"], rtol=1e-12, atol=1e-12)


def test_batch_of_one_equals_batch(hierarchy: fuzzydsl.CompiledModel) -> None:
    g = hierarchy.systems["khepera"]
    rng = np.random.default_rng(3)
    inputs = {"d_t": rng.uniform(0, 700, 5), "phi_t": rng.uniform(-1, 1, 5),
              "d_o": rng.uniform(0, 150, (5, 8)), "phi_o": rng.uniform(-1, 1, (5, 8))}
    batch = g.evaluate(**inputs)
    for k in range(5):
        one = g.evaluate(d_t=inputs["d_t"][k], phi_t=inputs["phi_t"][k],
                         d_o=inputs["d_o"][k], phi_o=inputs["phi_o"][k])
        assert one["VR"][0] == pytest.approx(batch["VR"][k], rel=1e-13)


def test_rule_counts_read_off_compile_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compile", str(HIERARCHY), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    (system,) = summary["systems"]
    by_name = {i["name"]: i for i in system["instances"]}
    assert by_name["target"]["rules"] == 35
    assert by_name["sensor"]["count"] == 8 and by_name["sensor"]["rules_each"] == 35
    hierarchy_rules = sum(i["rules"] for n, i in by_name.items() if n != "target")
    assert hierarchy_rules == 8 * 35 + 27 + 27 + 9 + 27 == 370
    assert sum(i["count"] for n, i in by_name.items() if n != "target") == 12


SHARE = """
consts speed { Z = 0  S = 20 }
input d [0, 10] { A B = gauss_partition() }
output v [0, 100]
table T(d) : speed tunable [0, 100] {
  d \\ v | A  B
  v     | Z  S
}
controller one(d) -> (v) { default 0  v = table T }
controller two(d) -> (v) { default 0  v = table T }
controller three(d) -> (v) { default 0  v = copy table T }
"""


def test_shared_slot_changes_both_users_and_a_copy_has_its_own(tmp_path: Path) -> None:
    path = tmp_path / "share.fz"
    path.write_text(SHARE)
    model = fuzzydsl.load(path)
    names = model.slots.names
    assert names == ["T[A]", "T[B]", "three.T[A]", "three.T[B]"]
    c = fuzzydsl.compile(model)
    slots = model.slots.values.copy()
    slots[names.index("T[B]")] = 90.0  # tune the shared cell
    at_b = {"d": [10.0]}
    assert c.controllers["one"].evaluate(slots, **at_b)["v"][0] > 80
    assert c.controllers["two"].evaluate(slots, **at_b)["v"][0] > 80
    assert c.controllers["three"].evaluate(slots, **at_b)["v"][0] < 25  # its own copy


GRAPH_BASE = """
input x [0, 10] mm { lo hi = gauss_partition() }
input y [0, 10] { lo hi = gauss_partition() }
output out [0, 1] mm
output plain [0, 1]
controller c(x) -> (o: out) { default 0  rules { if x is lo then o = 0  if x is hi then o = 1 } }
controller c2(x, y) -> (o: out) { default 0  rules { if x is lo and y is hi then o = 1 } }
"""


def _errors(tmp_path: Path, system: str) -> list[tuple[str, int, int, str]]:
    path = tmp_path / "g.fz"
    path.write_text(GRAPH_BASE + system)
    with pytest.raises(FuzzyDslError) as exc:
        fuzzydsl.load(path)
    return [(d.code, d.span.line if d.span else 0, d.span.column if d.span else 0, d.message)
            for d in exc.value.diagnostics]


BASE_LINES = GRAPH_BASE.count("\n")


@pytest.mark.parametrize(("system", "code", "line", "col", "text"), [
    ("system s(a: x) -> (r: out) {\n  p = c(q.o)\n  q = c(p.o)\n  r = p.o\n}\n",
     "cycle", 2, 3, "the graph has a loop: p -> q -> p"),
    ("system s(a: x) -> (r: out) {\n  p = c2(a)\n  r = p.o\n}\n",
     "arity", 2, 3, "controller 'c2' takes 2 inputs (x, y), 1 given"),
    ("system s(a: x) -> (r: out) {\n  p = c(a)\n  r = p.o + zz\n}\n",
     "undefined", 3, 13, "signal 'zz' is used but never defined"),
    ("system s(a: x) -> (r: out) {\n  p = c(a)\n  r = p.o\n  r = 2 * p.o\n}\n",
     "duplicate", 4, 3, "'r' is defined twice (first at line"),
    ("system s(a[1..3]: x) -> (r: out) {\n  p[i] = c(a[i]) for i in 1..4\n  r = p[1].o\n}\n",
     "index", 2, 14, "'i' runs over 1..4, outside the range of 'a' (1..3)"),
    ("system s(a[1..3]: x) -> (r: out) {\n  p[i] = c(a[i]) for i in 1..3\n  r = p[5].o\n}\n",
     "index", 3, 9, "index 5 is out of range for 'p' (1..3)"),
    ("system s(a: y) -> (r: out) {\n  p = c(a)\n  r = p.o\n}\n",
     "unit", 2, 9, "connecting 'y' (no unit) to an input of 'c' typed 'x' (mm)"),
    ("system s(a: x) -> (r: out) {\n  r = 1\n  p = c(a)\n  u = p.nope\n}\n",
     "undefined", 4, 7, "controller 'c' has no output 'nope'"),
    ("system s(a: x) -> (r: out) {\n  p = c(a)\n}\n",
     "undefined", 1, 20, "system output 'r' is never defined"),
])
def test_graph_errors(tmp_path: Path, system: str, code: str, line: int, col: int,
                      text: str) -> None:
    errors = _errors(tmp_path, system)
    hits = [e for e in errors if e[0] == code and text in e[3]]
    assert hits, errors
    assert (hits[0][1] - BASE_LINES, hits[0][2]) == (line, col)


def test_range_warning_does_not_stop_the_model(tmp_path: Path) -> None:
    wide = GRAPH_BASE.replace("input x [0, 10] mm", "input x [0, 10] mm").replace(
        "output out [0, 1] mm", "output out [0, 50] mm")
    path = tmp_path / "w.fz"
    path.write_text(wide + "system s(a: x) -> (r: out) {\n  p = c(a)\n  q = c(p.o)\n"
                    "  r = q.o\n}\n")
    model = fuzzydsl.load(path)
    assert any(w.code == "range" and "outside the universe" in w.message
               for w in model.warnings)


def test_all_graph_errors_reported_in_one_run(tmp_path: Path) -> None:
    errors = _errors(tmp_path, "system s(a: x) -> (r: out) {\n  p = c2(a)\n  r = zz\n"
                     "  q = c(a)\n  q = c(a)\n}\n")
    codes = {e[0] for e in errors}
    assert {"arity", "undefined", "duplicate"} <= codes
