"""The coverage warning names each uncovered stretch of a universe, not their hull."""

from __future__ import annotations

from pathlib import Path

import fuzzydsl

MODEL = """input x [0, 1] {{
  {terms}
}}
output y [0, 1]
controller c(x) -> (y) {{
  default 0
  rules {{
    if x is A then y = 1
  }}
}}
"""


def _warnings(tmp_path: Path, terms: str) -> list[str]:
    path = tmp_path / "m.fz"
    path.write_text(MODEL.format(terms=terms))
    return [d.message for d in fuzzydsl.load(path).warnings if d.code == "coverage"]


def test_a_triangle_over_the_universe_leaves_only_its_two_ends(tmp_path: Path) -> None:
    # tri(0, 0.5, 1) is below 1e-3 within 5e-4 of either end: two stretches, not [0, 1].
    (message,) = _warnings(tmp_path, "A = tri(0, 0.5, 1)")
    assert message.startswith("input 'x' is uncovered on 0 and [0.9995, 1]: ")


def test_a_gap_between_terms_is_one_stretch(tmp_path: Path) -> None:
    (message,) = _warnings(tmp_path, "A = trap(-1, 0, 0.2, 0.3)\n  B = trap(0.7, 0.8, 1, 2)")
    assert message.startswith("input 'x' is uncovered on [0.3, 0.7]: ")


def test_covered_universes_give_no_warning(tmp_path: Path) -> None:
    assert _warnings(tmp_path, "A = trap(-1, 0, 0.6, 0.7)\n  B = trap(0.4, 0.5, 1, 2)") == []
