"""`default nan`: an output declared NaN where no rule fires (fuzzylite's `default: nan`).

The values below are computed here from the triangle formula (tests/reference_shapes.py),
not taken from the evaluator; every backend is compared with the NumPy evaluator by
tests/test_backend_matrix.py on tests/fixtures/valid/default_nan.fz.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import VALID, run_cli
from reference_shapes import tri

import fuzzydsl
from fuzzydsl.formats import export_model, import_model
from fuzzydsl.review.fmt import format_text

MODEL = VALID / "default_nan.fz"


def _sugeno_by_hand(x: float, v: float) -> tuple[float, float]:
    """Controller `sug`: product of the two memberships, weighted average, NaN defaults."""
    w1 = tri(x, 0, 0, 6) * tri(v, 0, 0, 6)
    w2 = tri(x, 4, 10, 10) * tri(v, 4, 10, 10)
    if w1 + w2 == 0:
        return math.nan, 0.25
    z = (w1 * -0.5 + w2 * (0.05 * x - 0.5)) / (w1 + w2)
    w = (w1 * 1 + w2 * 0) / (w1 + w2)
    return z, w


def test_no_rule_fired_gives_nan_only_where_declared() -> None:
    ctrl = fuzzydsl.compile(fuzzydsl.load(MODEL)).controller("sug")
    points = [(1.0, 1.0), (1.0, 9.0), (5.0, 5.0), (9.0, 8.0), (math.nan, 3.0)]
    got = ctrl.evaluate_array(np.array(points))
    want = np.array([_sugeno_by_hand(x, v) if x == x else (math.nan, 0.25)
                     for x, v in points])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    assert np.isnan(got[1, 0]) and got[1, 1] == 0.25  # no rule: z declared nan, w 0.25


def test_an_output_may_be_named_nan(tmp_path: Path) -> None:
    text = ("input x [0, 1] { LO = tri(0, 0, 0.5) }\noutput nan [0, 1]\n"
            "controller c(x) -> (nan) {\n  default nan = 0.5\n"
            "  rules { if x is LO then nan = 1 }\n}\n")
    path = tmp_path / "named.fz"
    path.write_text(text, encoding="utf-8")
    ctrl = fuzzydsl.compile(fuzzydsl.load(path)).controller()
    np.testing.assert_array_equal(ctrl.evaluate_array(np.array([[0.0], [0.9]])), [[1.0], [0.5]])


@pytest.mark.parametrize(("written", "message"), [
    ("-nan", "'nan' is not a number here"),
    ("nan * 2", "unexpected '*'"),
    ("nan tunable [0, 1]", "unexpected '['"),
])
def test_nan_is_a_word_not_a_number(written: str, message: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.fz"
    path.write_text(MODEL.read_text(encoding="utf-8").replace("  default nan\n",
                                                              f"  default {written}\n"),
                    encoding="utf-8")
    run = run_cli(["compile", str(path)])
    assert run.status == 2 and message in run.stderr and "Traceback" not in run.stderr
    assert "bad.fz:24:" in run.stderr.splitlines()[0]  # positioned: file, line, column


def test_fmt_keeps_default_nan() -> None:
    text = MODEL.read_text(encoding="utf-8")
    assert format_text(text, str(MODEL)) == text
    assert "  default nan\n" in text and "default z = nan, w = 0.25" in text


FLL = """Engine: e
InputVariable: x
  enabled: true
  range: 0 1
  lock-range: false
  term: LO Triangle 0 0 0.5
OutputVariable: y
  enabled: true
  range: 0 1
  lock-range: false
  aggregation: Maximum
  defuzzifier: Centroid 100
  default: nan
  lock-previous: false
  term: S Triangle 0 0.25 0.5
RuleBlock: rb
  enabled: true
  conjunction: Minimum
  disjunction: Maximum
  implication: Minimum
  activation: General
  rule: if x is LO then y is S
"""


def test_fll_default_nan_imports_and_exports_as_itself(tmp_path: Path) -> None:
    fz = import_model(tmp_path / "e.fll", "fll", text=FLL, out_path=tmp_path / "e.fz")
    assert "  default y = nan\n" in fz
    loaded = fuzzydsl.load(str(tmp_path / "e.fz"), text=fz)
    out = fuzzydsl.compile(loaded).controller().evaluate_array(np.array([[0.1], [0.8]]))
    assert out[0, 0] == pytest.approx(0.25) and np.isnan(out[1, 0])  # symmetric triangle
    assert "  default: nan\n" in export_model(loaded, "fll")
    assert "    DEFAULT := nan;" in export_model(loaded, "fcl")
