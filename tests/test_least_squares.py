"""Consequents by least squares: BVLS against numpy.linalg.lstsq, a closed-form ridge and a
brute-force search over active sets; the linear map of a real model against memberships
computed by hand; a nonlinear slot refused by name."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from fit_model import MODEL, memberships
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.tune.least_squares import (
    NotLinear,
    bounded_lstsq,
    fit_linear_slots,
    linear_map,
    loss,
)


def _objective(a: np.ndarray, y: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum((a @ x - y) ** 2))


def test_wide_bounds_give_the_ordinary_least_squares_solution() -> None:
    rng = np.random.default_rng(0)
    a, y = rng.normal(size=(40, 6)), rng.normal(size=40)
    x = bounded_lstsq(a, y, np.full(6, -1e9), np.full(6, 1e9))
    np.testing.assert_allclose(x, np.linalg.lstsq(a, y, rcond=None)[0], rtol=1e-10)


def test_ridge_matches_its_closed_form() -> None:
    rng = np.random.default_rng(1)
    a, y, p = rng.normal(size=(30, 5)), rng.normal(size=30), rng.normal(size=5)
    lam = 0.7
    want = np.linalg.solve(a.T @ a + lam * np.eye(5), a.T @ y + lam * p)
    got = bounded_lstsq(a, y, np.full(5, -1e9), np.full(5, 1e9), ridge=lam, prior=p)
    np.testing.assert_allclose(got, want, rtol=1e-10)


def _brute_force(a: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """The least objective over every choice of variables held at a bound (3^n)."""
    n = a.shape[1]
    best = np.inf
    for pattern in itertools.product((0, 1, 2), repeat=n):  # 0 free, 1 at lo, 2 at hi
        x = np.where(np.array(pattern) == 1, lo, hi).astype(float)
        free = np.array(pattern) == 0
        if free.any():
            x[free] = np.linalg.lstsq(a[:, free], y - a[:, ~free] @ x[~free], rcond=None)[0]
        if np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12):
            best = min(best, _objective(a, y, x))
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_bounded_solution_is_the_best_feasible_point(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n + 3, n))
    y = rng.normal(size=n + 3) * 3
    lo = rng.uniform(-1, 0, n)
    hi = lo + rng.uniform(0.1, 1.5, n)
    x = bounded_lstsq(a, y, lo, hi)
    assert np.all(x >= lo) and np.all(x <= hi)
    best = _brute_force(a, y, lo, hi)
    assert _objective(a, y, x) == pytest.approx(best, rel=1e-9, abs=1e-12)


@pytest.fixture(scope="module")
def controller(tmp_path_factory: pytest.TempPathFactory) -> fuzzydsl.CompiledModel:
    path = Path(tmp_path_factory.mktemp("ls")) / "m.fz"
    path.write_text(MODEL)
    return fuzzydsl.compile(fuzzydsl.load(path))


def test_fitted_cells_equal_lstsq_on_hand_computedmemberships(
        controller: fuzzydsl.CompiledModel) -> None:
    slots = controller.slots
    cells = [slots.index(f"Y[{t}]") for t in ("LO", "MID", "HI")]
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 10, 400)
    truth = np.array([20.0, 70.0, 40.0])
    observed = memberships(x) @ truth + rng.normal(0, 2.0, x.size)
    c = controller.controller("c")
    s0 = np.array([s.value for s in slots.slots])

    def evaluate(s: np.ndarray) -> np.ndarray:
        return c.evaluate_array(x[:, None], s)

    fitted = fit_linear_slots(evaluate, s0, cells, np.zeros(3), np.full(3, 100.0),
                              observed[:, None])
    want = np.linalg.lstsq(memberships(x), observed, rcond=None)[0]
    np.testing.assert_allclose(fitted[cells], want, rtol=1e-9)
    # The other slot (MID's sigma) is left as it was.
    assert fitted[slots.index("x.MID.sigma")] == s0[slots.index("x.MID.sigma")]
    # The fit beats the model's own table and sits at the noise floor.
    before = loss(evaluate(s0), observed[:, None])
    after = loss(evaluate(fitted), observed[:, None])
    assert after < before and np.sqrt(after) < 2.0 * 1.1


def test_bounds_hold_and_the_map_is_checked(controller: fuzzydsl.CompiledModel) -> None:
    slots = controller.slots
    cells = [slots.index(f"Y[{t}]") for t in ("LO", "MID", "HI")]
    x = np.linspace(0, 10, 50)
    c = controller.controller("c")
    s0 = np.array([s.value for s in slots.slots])

    def evaluate(s: np.ndarray) -> np.ndarray:
        return c.evaluate_array(x[:, None], s)

    # Observations far above the bounds: every cell ends at its upper bound.
    fitted = fit_linear_slots(evaluate, s0, cells, np.zeros(3), np.full(3, 100.0),
                              np.full((50, 1), 500.0))
    np.testing.assert_array_equal(fitted[cells], [100.0, 100.0, 100.0])
    m = linear_map(evaluate, s0, cells, lo=np.zeros(3), hi=np.full(3, 100.0))
    np.testing.assert_allclose(m.a, memberships(x), rtol=1e-12, atol=1e-15)


def test_a_membership_parameter_is_not_linear(controller: fuzzydsl.CompiledModel) -> None:
    slots = controller.slots
    sigma = slots.index("x.MID.sigma")
    x = np.linspace(0, 10, 50)
    c = controller.controller("c")
    s0 = np.array([s.value for s in slots.slots])
    with pytest.raises(NotLinear) as err:
        linear_map(lambda s: c.evaluate_array(x[:, None], s), s0,
                   [slots.index("Y[LO]"), sigma], lo=np.array([0.0, 1.0]),
                   hi=np.array([100.0, 4.0]))
    assert err.value.slots == [sigma]


def test_losses() -> None:
    p = np.array([[1.0, 0.0], [3.0, 0.0]])
    o = np.array([[0.0, 0.0], [0.0, 2.0]])
    assert loss(p, o, "mse") == pytest.approx((5.0 + 2.0) / 2)
    assert loss(p, o, "mae") == pytest.approx((2.0 + 1.0) / 2)
    assert loss(p, o, "max") == pytest.approx((3.0 + 2.0) / 2)
    assert loss(p, o, "mse", np.array([1.0, 0.0])) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="unknown loss"):
        loss(p, o, "rmse")


@pytest.mark.parametrize("model", ["fit", "target"])
def test_the_plans_map_equals_the_probed_one(controller: fuzzydsl.CompiledModel,
                                             model: str) -> None:
    from fuzzydsl.backends.evaluate import sugeno_linear_map

    compiled = controller if model == "fit" else fuzzydsl.compile(
        fuzzydsl.load(ROOT / "models" / "target_flc.fz"))
    c = next(iter(compiled.controllers.values()))
    slots = compiled.slots
    s0 = np.array([s.value for s in slots.slots])
    free = [i for i, s in enumerate(slots.slots) if s.kind == "cell"]
    rng = np.random.default_rng(2)
    x = np.column_stack([rng.uniform(lo - 1, hi + 1, 200) for lo, hi in
                         zip(c.plan.input_lo, c.plan.input_hi, strict=True)])
    probed = linear_map(lambda s: c.evaluate_array(x, s), s0, free, lo=slots.lower[free],
                        hi=slots.upper[free])
    found = sugeno_linear_map(c.plan, x, s0, free)
    assert found is not None
    a, b = found
    scale = float(np.max(np.abs(probed.a @ s0[free] + probed.b)))
    np.testing.assert_allclose(a, probed.a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b, probed.b, rtol=0, atol=1e-12 * scale)
    # A membership parameter is no consequent: the plan gives no map for it.
    other = [i for i, s in enumerate(slots.slots) if s.kind != "cell"]
    if other:
        assert sugeno_linear_map(c.plan, x, s0, free + other[:1]) is None
