"""Inputs without terms (read by first-order consequents only) and one-point Sugeno output
universes: MATLAB's slcp1 and juggler, as fuzzylite keeps them (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzydsl
from fuzzydsl.lang.diagnostics import FuzzyDslError

SUGENO = """input g [0, 1] {
  LO = tri(0, 0, 1)
  HI = tri(0, 1, 1)
}
input v [-2, 2]
output y [0, 0]

controller c(g, v) -> (y) {
  default 0
  rules {
    if g is LO then y = 3*v + 1
    if g is HI then y = -v
  }
}
"""


def test_a_termless_input_is_read_by_the_linear_consequents() -> None:
    ctrl = fuzzydsl.compile(fuzzydsl.load("s.fz", text=SUGENO)).controller()
    g = np.linspace(0.0, 1.0, 11)
    v = np.linspace(-3.0, 3.0, 11)  # clamped into [-2, 2] like every input
    got = ctrl.evaluate_array(np.column_stack([g, v]))[:, 0]
    vc = np.clip(v, -2.0, 2.0)
    np.testing.assert_allclose(got, (1 - g) * (3 * vc + 1) + g * (-vc), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(("old", "new", "message", "line", "column"), [
    ("if g is HI then y = -v", "if v is HI then y = -v",
     "input 'v' has no terms, so no condition can read it", 12, 8),
    ("  default 0", "  kind mamdani\n  default 0",
     "input variable 'v' has no terms: a Mamdani controller reads its inputs only through "
     "terms", 8, 17),
    ("output y [0, 0]", "output y [0, 0] {\n  A = tri(0, 0, 0)\n}",
     "the universe needs lo < hi (got [0, 0])", 6, 10),
    ("input v [-2, 2]", "input v [2, 2]", "the universe needs lo < hi (got [2, 2])", 5, 9),
])
def test_what_they_cannot_do_is_a_positioned_error(old: str, new: str, message: str,
                                                    line: int, column: int) -> None:
    text = SUGENO.replace(old, new)
    assert text != SUGENO
    with pytest.raises(FuzzyDslError) as info:
        fuzzydsl.load("bad.fz", text=text)
    first = info.value.diagnostics[0]
    assert first.span is not None
    assert (first.message, first.span.line, first.span.column) == (message, line, column)


def test_no_table_can_read_a_termless_input() -> None:
    text = SUGENO.replace("  rules {", "  y = table T(g, v)\n  rules {").replace(
        "controller c", "table T(g, v) {\n  g \\ v | A\n  LO    | 1\n  HI    | 2\n}\n\n"
        "controller c")
    with pytest.raises(FuzzyDslError) as info:
        fuzzydsl.load("table.fz", text=text)
    messages = [d.message for d in info.value.diagnostics]
    assert "table axis 'v' is input 'v', which has no terms" in messages
