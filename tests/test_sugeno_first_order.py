"""First-order Takagi-Sugeno, with or/not/weights, against a per-sample reference (issue 7)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from reference_shapes import trap, tri

import fuzzydsl
from fuzzydsl.lang.diagnostics import FuzzyDslError

ROOT = Path(__file__).resolve().parents[1]
SUGENO1 = ROOT / "tests" / "fixtures" / "formats" / "sugeno1.fz"


def reference(x: float, y: float) -> tuple[float, float]:
    """sugeno1.fz by hand: and min, or probor, rule weights, per-rule weighted average."""
    x, y = min(max(x, 0.0), 10.0), min(max(y, -5.0), 5.0)
    low, mid, high = trap(x, 0, 0, 2, 5), math.exp(-(((x - 5) / 2) ** 2)), tri(x, 5, 10, 10)
    neg = 1 / (1 + math.exp(1.5 * (y + 1)))
    zero = 1 / (1 + abs(y / 2) ** 6)
    pos = math.exp(-0.5 * ((y - 5) / 2.5) ** 2)
    probor = lambda a, b: a + b - a * b  # noqa: E731
    z_rules = [
        (min(low, neg), 2 * x - y + 1),
        (min(low, 1 - neg), -0.5 * x + 3 * y),
        (0.7 * probor(mid, zero), x + 0.25 * y - 2),
        (high, 10 - x),
        (0.5 * min(1 - high, pos), 4.0),
    ]
    w_rules = [
        (high, 40.0),
        (0.5 * min(1 - high, pos), 5.0),
        (min(mid, neg), 40.0),
        (probor(low, pos), 0.5 * x + 2 * y + 12),
    ]
    out = []
    for rules, default in ((z_rules, 0.0), (w_rules, 25.0)):
        den = sum(w for w, _ in rules)
        out.append(sum(w * f for w, f in rules) / den if den > 0 else default)
    return out[0], out[1]


def test_first_order_matches_the_reference() -> None:
    ctrl = fuzzydsl.compile(fuzzydsl.load(SUGENO1)).controller()
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-1, 11, 2000), rng.uniform(-6, 6, 2000)
    got = ctrl.evaluate(x=x, y=y)
    ref = np.array([reference(a, b) for a, b in zip(x, y, strict=True)])
    assert np.max(np.abs(got["z"] - ref[:, 0])) < 1e-12
    assert np.max(np.abs(got["w"] - ref[:, 1])) < 1e-12


def test_linear_consequent_is_recorded_per_input() -> None:
    model = fuzzydsl.load(SUGENO1)
    rule = model.ir.controllers["plant"].rule_blocks[0].rules[0]
    c = rule.consequents[0]
    assert c.linear is not None and c.value is not None
    assert {k: v.value for k, v in c.linear.items()} == {"x": 2.0, "y": -1.0}
    assert c.value.value == 1.0


def test_a_product_of_inputs_is_not_first_order(tmp_path: Path) -> None:
    text = SUGENO1.read_text().replace("then z = 2*x - y + 1", "then z = x*y")
    with pytest.raises(FuzzyDslError) as info:
        fuzzydsl.load(tmp_path / "bad.fz", text=text)
    d = info.value.diagnostics[0]
    assert "linear" in d.message and d.span is not None and d.span.line == 29


@pytest.mark.parametrize("or_op", ["max", "probor", "sum"])
def test_or_and_not_in_a_sugeno_rule_block(or_op: str, tmp_path: Path) -> None:
    text = SUGENO1.read_text().replace("or probor", f"or {or_op}")
    ctrl = fuzzydsl.compile(fuzzydsl.load(tmp_path / "v.fz", text=text)).controller()
    x, y = np.array([4.0]), np.array([0.5])
    got = ctrl.evaluate(x=x, y=y)["z"][0]
    low, mid = trap(4.0, 0, 0, 2, 5), math.exp(-(((4.0 - 5) / 2) ** 2))
    neg, zero = 1 / (1 + math.exp(1.5 * 1.5)), 1 / (1 + abs(0.25) ** 6)
    pos = math.exp(-0.5 * ((0.5 - 5) / 2.5) ** 2)
    disj = {"max": max(mid, zero), "probor": mid + zero - mid * zero,
            "sum": min(1.0, mid + zero)}[or_op]
    rules = [(min(low, neg), 2 * 4 - 0.5 + 1), (min(low, 1 - neg), -2 + 1.5),
             (0.7 * disj, 4 + 0.125 - 2), (0.0, 6.0), (0.5 * min(1.0, pos), 4.0)]
    expected = sum(w * f for w, f in rules) / sum(w for w, _ in rules)
    assert got == pytest.approx(expected, abs=1e-12)
