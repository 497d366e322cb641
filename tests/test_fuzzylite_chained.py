"""Rules that read an output variable (fuzzylite's chained outputs, issue 19).

fuzzylite reads `P is LOW` as the degree to which the rules before it, in this row, have
activated P's term LOW (its output's aggregation over them): the import writes the
disjunction of those rules' conditions instead (formats/chained.py). Checked here: the
rewritten conditions, written out by hand; the import against pyfuzzylite evaluating the
original FLL on a dense grid; and each case the rewrite cannot express, refused with its
position. The suite's `simple_dimmer_chained` and `simple_dimmer_inverse` are in
tests/test_fuzzylite_examples.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from peer_support import requires_peer, run_peer

import fuzzydsl
from fuzzydsl.formats import FormatError, import_model

ENGINE = """Engine: chained
InputVariable: a
  range: 0.000 1.000
  term: DARK Triangle 0.000 0.250 0.500
  term: MEDIUM Triangle 0.250 0.500 0.750
  term: BRIGHT Triangle 0.500 0.750 1.000
InputVariable: b
  range: 0.000 1.000
  term: LO Ramp 0.600 0.000
  term: HI Ramp 0.400 1.000
OutputVariable: P
  range: 0.000 1.000
  aggregation: Maximum
  defuzzifier: Centroid 200
  default: nan
  term: LOW Triangle 0.000 0.250 0.500
  term: HIGH Triangle 0.500 0.750 1.000
OutputVariable: Q
  range: 0.000 1.000
  aggregation: Maximum
  defuzzifier: Centroid 200
  default: nan
  term: LOW Triangle 0.000 0.250 0.500
  term: MEDIUM Triangle 0.250 0.500 0.750
  term: HIGH Triangle 0.500 0.750 1.000
RuleBlock:
  conjunction: Minimum
  disjunction: Maximum
  implication: Minimum
  activation: General
  rule: if a is DARK then P is HIGH
  rule: if a is BRIGHT or b is HI then P is LOW
  rule: if b is LO then P is LOW
  rule: if P is LOW then Q is HIGH
  rule: if P is very HIGH and b is LO then Q is LOW
  rule: if P is not HIGH then Q is MEDIUM
"""
# What fuzzylite computes for rules 4 to 6, written over the inputs.
REWRITTEN = [
    "if a is BRIGHT or b is HI or b is LO then Q is HIGH",
    "if a is very DARK and b is LO then Q is LOW",
    "if a is not DARK then Q is MEDIUM",
]


def test_the_rules_are_rewritten_over_the_inputs(tmp_path: Path) -> None:
    fz = import_model(tmp_path / "c.fll", "fll", text=ENGINE, out_path=tmp_path / "c.fz")
    for rule in REWRITTEN:
        assert rule in fz
    assert "Rules reading output P are written" in fz


@requires_peer
def test_as_pyfuzzylite(tmp_path: Path) -> None:
    path = tmp_path / "c.fll"
    path.write_text(ENGINE, encoding="utf-8")
    fz = import_model(path, "fll", out_path=tmp_path / "c.fz")
    ctrl = fuzzydsl.compile(fuzzydsl.load(tmp_path / "c.fz", text=fz)).controller()
    a, b = (g.ravel() for g in np.meshgrid(np.linspace(0, 1, 33), np.linspace(0, 1, 33)))
    peer = run_peer(path, {"a": a, "b": b})
    ours = ctrl.evaluate(a=a, b=b)
    for out in ("P", "Q"):
        np.testing.assert_array_equal(np.isnan(ours[out]), np.isnan(peer[out]), err_msg=out)
        fired = ~np.isnan(peer[out])
        np.testing.assert_allclose(ours[out][fired], peer[out][fired], rtol=0, atol=1e-9,
                                   err_msg=out)


@pytest.mark.parametrize(("old", "new", "message"), [
    ("if b is LO then P is LOW", "if b is LO then P is LOW with 0.5",
     "'P is LOW' is concluded by a weighted rule"),
    ("if a is DARK then P is HIGH", "if P is HIGH then Q is LOW",
     "'P is HIGH' is read before any rule concludes it"),
    ("if P is LOW then Q is HIGH", "if P is very LOW then Q is HIGH",
     "a hedge on 'P is LOW', which stands for a compound condition"),
    ("disjunction: Maximum", "disjunction: AlgebraicSum",
     "'P is LOW' is concluded by several rules and the output's aggregation is not"),
])
def test_what_cannot_be_rewritten_is_refused_at_its_place(old: str, new: str, message: str,
                                                          tmp_path: Path) -> None:
    text = ENGINE.replace(old, new)
    assert text != ENGINE
    with pytest.raises(FormatError) as err:
        import_model(tmp_path / "c.fll", "fll", text=text, out_path=tmp_path / "c.fz")
    assert message in str(err.value)
    assert err.value.span is not None and err.value.span.line >= 31  # a rule line
