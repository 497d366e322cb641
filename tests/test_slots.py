"""Tunable slots: stable names, spans on the source text, and per-member overrides."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, VALID

import fuzzydsl

TARGET = ROOT / "models" / "target_flc.fz"
MODELS = [TARGET, *sorted(VALID.glob("*.fz"))]
NUMBER = re.compile(r"[+-]?\d+(\.\d+)?([eE][+-]?\d+)?")
LABEL = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")


def test_slot_names_follow_the_documented_scheme() -> None:
    names = {m.stem: fuzzydsl.load(m).slots.names for m in MODELS}
    assert names["gauss_table"] == ["speed.SLOW", "V[MID,Z]"]
    assert names["shapes_rules"] == ["e.POS.a", "de.DZ.sd", "de.DP.b", "pid.rule2.u",
                                     "pid.rule4.weight", "pid.default.w"]
    assert names["tables_1d_3d"] == ["T1[Z]", "T1[M]", "T1[L]", "own.T1[Z]", "own.T1[M]",
                                     "own.T1[L]", "T3[Z,L,L]"]
    assert names["system"] == ["guard.gain"]
    assert names["mamdani"] == []
    assert names["target_flc"][:2] == ["VR[VS,NL]", "VR[VS,NM]"]
    assert names["target_flc"][35] == "VL[VS,NL]"
    assert len(set(names["target_flc"])) == 70


@pytest.mark.parametrize("model", MODELS, ids=[m.stem for m in MODELS])
def test_every_span_points_at_the_slot_text(model: Path) -> None:
    loaded = fuzzydsl.load(model)
    for slot in loaded.slots.slots:
        assert slot.span is not None
        text = Path(slot.span.file).read_text(encoding="utf-8")
        written = text[slot.span.start:slot.span.end]
        line = text.splitlines()[slot.span.line - 1]
        col = slot.span.column - 1
        assert line[col:col + len(written)] == written  # line/column agree with offsets
        if slot.kind == "cell":
            # The cell as printed: a label or a number, with its own `~` marker if any.
            core = written.removesuffix("~")
            pattern = LABEL if slot.replaces_label else NUMBER
            assert pattern.fullmatch(core), (slot.name, written)
        else:
            assert NUMBER.fullmatch(written), (slot.name, written)
            assert float(written) == slot.value


def test_cell_slots_carry_their_label_values() -> None:
    loaded = fuzzydsl.load(TARGET)
    speeds = {"Z": 0.0, "S": 20.0, "M": 40.0, "L": 60.0, "VL": 80.0}
    for slot in loaded.slots.slots:
        text = Path(slot.span.file).read_text(encoding="utf-8")  # type: ignore[union-attr]
        label = text[slot.span.start:slot.span.end]  # type: ignore[union-attr]
        assert slot.value == speeds[label]
        assert (slot.lo, slot.hi) == (0.0, 120.0)


def test_select_by_glob() -> None:
    slots = fuzzydsl.load(TARGET).slots
    assert len(slots.select(["VR[*"])) == 35
    assert slots.select(["VL[VS,NL]"]) == [35]
    assert slots.select(["VR[VS,*]"]) == list(range(7))
    assert slots.select(["V?[VL,PL]"]) == [34, 69]
    assert len(slots.select(None)) == 70


def _one_at_a_time(ctrl: fuzzydsl.CompiledController, x: np.ndarray, per: np.ndarray
                   ) -> np.ndarray:
    return np.vstack([ctrl.evaluate_array(x[i:i + 1], per[i]) for i in range(len(x))])


@pytest.mark.parametrize("name", ["target_flc", "gauss_table", "shapes_rules", "tables_1d_3d"])
def test_per_member_slots_equal_one_at_a_time(name: str) -> None:
    path = TARGET if name == "target_flc" else VALID / f"{name}.fz"
    compiled = fuzzydsl.compile(fuzzydsl.load(path))
    slots = compiled.slots
    rng = np.random.default_rng(11)
    n = 12
    per = rng.uniform(slots.lower, slots.upper, size=(n, len(slots)))
    for ctrl in compiled.controllers.values():
        lo, hi = ctrl.plan.input_lo, ctrl.plan.input_hi
        x = rng.uniform(lo, hi, size=(n, len(lo)))
        together = ctrl.evaluate_array(x, per)
        np.testing.assert_allclose(together, _one_at_a_time(ctrl, x, per), rtol=1e-12,
                                   atol=1e-12)
        # A (S,) vector is the same as that vector on every row.
        shared = ctrl.evaluate_array(x, per[0])
        np.testing.assert_allclose(shared, ctrl.evaluate_array(x, np.tile(per[0], (n, 1))),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ctrl.evaluate_array(x, slots.values),
                                   ctrl.evaluate_array(x), rtol=1e-12, atol=1e-12)


def test_slots_move_the_outputs_they_name() -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load(VALID / "tables_1d_3d.fz"))
    slots = compiled.slots
    x = np.array([[0.0], [0.5], [1.0]])  # exactly on the Z, M and L peaks
    vector = slots.values.copy()
    vector[slots.index("own.T1[M]")] = 1.7
    # The copy has its own slots: only `own` sees the change; `one` and `shared` share T1's.
    assert compiled.controllers["own"].evaluate_array(x, vector)[:, 0] == pytest.approx(
        [0.0, 1.7, 2.0])
    assert compiled.controllers["one"].evaluate_array(x, vector)[:, 0] == pytest.approx(
        [0.0, 1.0, 2.0])
    vector[slots.index("T1[L]")] = 0.25
    for name in ("one", "shared"):
        assert compiled.controllers[name].evaluate_array(x, vector)[:, 0] == pytest.approx(
            [0.0, 1.0, 0.25])


def test_system_slots_per_member() -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load(VALID / "system.fz"))
    g = compiled.systems["guard"]
    rng = np.random.default_rng(5)
    d = rng.uniform(0, 10, size=(6, 4))
    bias = rng.uniform(0, 10, size=6)
    gains = rng.uniform(0, 1, size=(6, 1))
    together = g.evaluate(gains, d=d, bias=bias)["total"]
    alone = [g.evaluate(gains[i], d=d[i:i + 1], bias=bias[i:i + 1])["total"][0]
             for i in range(6)]
    np.testing.assert_allclose(together, alone, rtol=1e-12)
    probes = g.evaluate(gains, d=d, bias=bias, probes=True)
    want = np.clip(np.abs(probes["sum_all"] * gains[:, 0] - probes["near.danger"]) + 1, 0, 4)
    np.testing.assert_allclose(together, want, rtol=1e-12)


SHARED_DEFAULT = """input x [0, 1] {
  LOW = tri(0, 0, 0.5)
}
output y [0, 10]
output z [0, 10]
controller k(x) -> (y, z) {
  default 5 tunable [0, 10]
  rules {
    if x is LOW then y = 1, z = 2
  }
}
"""


def test_one_default_for_every_output_is_one_slot_feeding_all() -> None:
    # `default 5 tunable [0, 10]` is one number in the text: one slot, read by y and z alike
    # (before, z kept 5 because the compiler looked up a slot named after z).
    model = fuzzydsl.load("shared.fz", text=SHARED_DEFAULT)
    assert model.slots.names == ["k.default.y"]
    ctrl = fuzzydsl.compile(model).controller()
    x = np.array([[0.25], [0.75], [1.0]])  # LOW is 0.5 at 0.25, and 0 from 0.5 on
    # Worked out by hand: where LOW fires, its consequents alone; elsewhere the default.
    expected = np.array([[1.0, 2.0], [9.0, 9.0], [9.0, 9.0]])
    for backend in ("numpy", "auto"):
        got = ctrl.evaluate_array(x, np.array([9.0]), backend=backend)
        np.testing.assert_array_equal(got, expected)
    per_sample = ctrl.evaluate_array(x, np.array([[9.0], [3.0], [7.0]]))
    np.testing.assert_array_equal(per_sample, [[1.0, 2.0], [3.0, 3.0], [7.0, 7.0]])
    np.testing.assert_array_equal(ctrl.evaluate_array(x), [[1.0, 2.0], [5.0, 5.0],
                                                           [5.0, 5.0]])


def test_slots_are_found_by_node_not_by_name() -> None:
    model = fuzzydsl.load(VALID / "shapes_rules.fz")
    ctrl = model.ir.controllers["pid"]
    rule2 = ctrl.rule_blocks[0].rules[1]
    assert model.slots.of(rule2.consequents[0].value) == model.slots.index("pid.rule2.u")
    assert model.slots.of(ctrl.defaults["w"]) == model.slots.index("pid.default.w")
    assert model.slots.of(ctrl.defaults["u"]) is None  # not tunable
