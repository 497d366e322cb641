"""The evaluator's fast paths agree with its general path to 1e-12.

The general path (memberships, firing strength of every rule, weighted sums) runs on a copy
of each plan without grid blocks (`dataclasses.replace(plan, grid_blocks=())`), so every
full-grid shortcut is off; it is compared with the fast paths on random inputs, inside and
outside the universes, with no slots, one slot vector, and one slot row per sample.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import fuzzydsl
from fuzzydsl.api import CompiledModel
from fuzzydsl.backends import evaluate
from fuzzydsl.backends.evaluate import evaluate_plan
from fuzzydsl.backends.nan_policy import NanInputError
from fuzzydsl.backends.systems import GraphPlan, InstanceStage
from fuzzydsl.compiler.plan import ControllerPlan

F64 = NDArray[np.float64]
MODELS = Path(__file__).resolve().parent.parent / "models"
RTOL = 1e-12

# Every kind of grid the fast paths distinguish: Gaussian and gauss_sd terms (the exp path),
# triangles (other shapes), 2 and 3 inputs, merged outputs, weighted sum, a gap where no rule
# fires (c = 2), tunable cells, a tunable membership centre and a tunable default.
MODEL = """
input a [0, 10] {
  L M H = gauss_partition()
}
input b [-1, 1] {
  N = gauss_sd(-1, 0.4)
  Z = gauss_sd(0, 0.4)
  P = gauss(1 tunable [0.5, 1.5], 0.5)
}
input c [0, 4] {
  LO = tri(0, 0, 2)
  HI = tri(2, 4, 4)
}
output y [-10, 10]
output z [-10, 10]

table T2(a, b) tunable [-10, 10] {
  a \\ b | N  Z  P
  L     | 1  2  3
  M     | 4  -5  6
  H     | 7  8  9.5
}

table T3(a, b, c) tunable [-10, 10] {
  c \\ a / b | L        | M        | H
            | N  Z  P  | N  Z  P  | N  Z  P
  LO        | 1  2  3  | 4  5  6  | 7  8  9
  HI        | -1 0  2  | 3  1  4  | 2  6  8
}

table T2c(c, a) {
  c \\ a | L  M  H
  LO    | 1  2  3
  HI    | 4  5  6
}

controller avg(a, b) -> (y, z) {
  and product
  defuzzify weighted_average
  default 0.5 tunable [0, 1]
  y = table T2
  z = copy table T2
}

controller wsum(a, b) -> (y) {
  and product
  defuzzify weighted_sum
  default 1
  y = table T2
}

controller three(a, b, c) -> (y) {
  and product
  default -3
  y = table T3
}

controller gaps(c, a) -> (y) {
  and product
  default 7
  y = table T2c
}

system chain(a_in: a, b_in[1..3]: b, c_in: c) -> (out: y) {
  first     = avg(a_in, 0.25)
  member[i] = three(a_in, b_in[i], c_in) for i in 1..3
  gap       = gaps(c_in, first.y)
  const k = 1 tunable [0, 2]
  out = gap.y + k * sum(member[i].y for i in 1..3)
}
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> CompiledModel:
    path = tmp_path_factory.mktemp("fastpaths") / "grids.fz"
    path.write_text(MODEL)
    return fuzzydsl.compile(fuzzydsl.load(path))


@pytest.fixture(scope="module")
def hierarchy() -> CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(MODELS / "khepera_hierarchy.fz"))


def general(plan: ControllerPlan) -> ControllerPlan:
    """The same controller with every grid shortcut off."""
    return dataclasses.replace(plan, grid_blocks=())


def general_graph(graph: GraphPlan) -> GraphPlan:
    """The same system with every controller on the general path."""
    stages = tuple(dataclasses.replace(s, plan=general(s.plan)) if isinstance(s, InstanceStage)
                   else s for s in graph.stages)
    return dataclasses.replace(graph, stages=stages)


def inputs(plan: ControllerPlan, rng: np.random.Generator, n: int) -> F64:
    """Random inputs reaching 20% past each end of every universe."""
    width = plan.input_hi - plan.input_lo
    return rng.uniform(plan.input_lo - 0.2 * width, plan.input_hi + 0.2 * width,
                       (n, len(plan.inputs)))


def slot_cases(model: CompiledModel, rng: np.random.Generator, n: int
               ) -> Iterator[tuple[str, F64 | None]]:
    """No slots, one slot vector, one row per sample: values scaled by 0.5 .. 1.5."""
    base = model.slots.values
    yield "none", None
    yield "vector", base * rng.uniform(0.5, 1.5, base.size)
    yield "rows", base * rng.uniform(0.5, 1.5, (n, base.size))


def assert_close(got: F64, want: F64, model: CompiledModel | None = None) -> None:
    """Equal to RTOL; where consequents have mixed signs (the small model) an output near 0
    is a cancellation, so there the error is bounded by RTOL times the largest consequent."""
    assert got.shape == want.shape
    atol = 0.0 if model is None else RTOL * float(np.max(np.abs(model.slots.values))) * 1.5
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=atol)


def test_every_controller_takes_a_fast_path(small: CompiledModel,
                                            hierarchy: CompiledModel) -> None:
    plans = [c.plan for m in (small, hierarchy) for c in m.controllers.values()]
    assert all(p.product_grid is not None for p in plans)
    assert all(general(p).product_grid is None for p in plans)
    # The exp path is taken where every term is a Gaussian, the generic one elsewhere.
    assert hierarchy.controllers["sensor"].plan.product_grid.exp_scale is not None
    assert small.controllers["three"].plan.product_grid.exp_scale is None


@pytest.mark.parametrize("n", [1, 2, 37, evaluate.CHUNK + 5])
def test_controllers_match_the_general_path(small: CompiledModel, hierarchy: CompiledModel,
                                            n: int) -> None:
    rng = np.random.default_rng(n)
    for model in (small, hierarchy):
        for name, ctrl in model.controllers.items():
            x = inputs(ctrl.plan, rng, n)
            for case, s in slot_cases(model, rng, n):
                got = evaluate_plan(ctrl.plan, x, s)
                want = evaluate_plan(general(ctrl.plan), x, s)
                assert np.all(np.isfinite(got)), (name, case)
                assert_close(got, want, model if model is small else None)


def test_slots_change_the_fast_path_outputs(small: CompiledModel) -> None:
    # Guards the comparison above: slot values must reach the fast paths at all.
    plan = small.controllers["avg"].plan
    x = inputs(plan, np.random.default_rng(3), 50)
    s = small.slots.values * 1.3
    assert not np.allclose(evaluate_plan(plan, x, s), evaluate_plan(plan, x))
    assert_close(evaluate_plan(plan, x, s), evaluate_plan(plan, x, np.tile(s, (50, 1))), small)


def test_weighted_sum_is_not_divided(small: CompiledModel) -> None:
    plan = small.controllers["wsum"].plan
    x = np.array([[2.0, 0.3], [9.0, -0.7]])
    s = plan.input_term_start
    for row, got in zip(x, evaluate_plan(plan, x), strict=True):
        mu = [np.exp(-((row[0] - plan.term_params[s[0]:s[1], 0])
                       / plan.term_params[s[0]:s[1], 1]) ** 2)]
        mu_b = []
        for t in range(s[1], s[2]):
            centre, width = plan.term_params[t, :2]
            k = 0.5 if plan.term_names[t] in ("b.N", "b.Z") else 1.0
            mu_b.append(np.exp(-k * ((row[1] - centre) / width) ** 2))
        table = plan.cons[:9, 0].reshape(3, 3)
        want = float(mu[0] @ table @ np.array(mu_b))
        assert got[0] == pytest.approx(want, rel=1e-12)


def test_nothing_fires_gives_the_default(small: CompiledModel) -> None:
    plan = small.controllers["gaps"].plan
    x = np.array([[2.0, 3.0], [1.0, 3.0], [2.0, 8.0]])  # c = 2 is the gap between LO and HI
    got = evaluate_plan(plan, x)
    assert got[0, 0] == 7.0 and got[2, 0] == 7.0 and got[1, 0] != 7.0
    assert_close(got, evaluate_plan(general(plan), x))
    for row in x:  # one sample at a time takes the single-sample path where it exists
        assert_close(evaluate_plan(plan, row[None]), evaluate_plan(general(plan), row[None]))


def test_nan_inputs_follow_the_policy_on_every_path(hierarchy: CompiledModel) -> None:
    plan = hierarchy.controllers["target"].plan
    x = np.array([[300.0, 0.1], [np.nan, 0.2]])
    with pytest.raises(NanInputError, match="input 'd' is NaN at sample 1"):
        evaluate_plan(plan, x)  # error: the default policy, on the fast path too
    for policy in ("default", "ignore"):
        fast = dataclasses.replace(plan, nan_policy=policy)
        slow = dataclasses.replace(general(plan), nan_policy=policy)
        got, want = evaluate_plan(fast, x), evaluate_plan(slow, x)
        assert not np.isnan(got).any()
        assert_close(got, want)
        assert_close(evaluate_plan(fast, x[1:]), want[1:])


def test_slot_groups_equal_repeated_rows(small: CompiledModel, hierarchy: CompiledModel,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(evaluate, "CHUNK", 64)  # several blocks, each a whole number of groups
    rng = np.random.default_rng(11)
    for model, name in ((small, "three"), (hierarchy, "sensor"), (small, "gaps")):
        plan = model.controllers[name].plan
        x = inputs(plan, rng, 8 * 41)
        s = model.slots.values * rng.uniform(0.5, 1.5, (41, len(model.slots)))
        got = evaluate_plan(plan, x, s, slot_group=8)
        want = evaluate_plan(general(plan), x, np.repeat(s, 8, axis=0))
        assert_close(got, want, model if model is small else None)


def test_blocks_do_not_change_results(hierarchy: CompiledModel,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    plan = hierarchy.controllers["sensor"].plan
    rng = np.random.default_rng(5)
    x = inputs(plan, rng, 1000)
    s = hierarchy.slots.values * rng.uniform(0.5, 1.5, (1000, len(hierarchy.slots)))
    whole = [evaluate_plan(plan, x), evaluate_plan(plan, x, s)]
    monkeypatch.setattr(evaluate, "CHUNK", 96)
    assert_close(evaluate_plan(plan, x), whole[0])
    assert_close(evaluate_plan(plan, x, s), whole[1])


@pytest.mark.parametrize("n", [1, 3, 70])
def test_systems_match_the_general_path(small: CompiledModel, hierarchy: CompiledModel,
                                        n: int) -> None:
    rng = np.random.default_rng(100 + n)
    cases = (
        (small.systems["chain"], small,
         {"a_in": rng.uniform(-1, 11, n), "b_in": rng.uniform(-1.2, 1.2, (n, 3)),
          "c_in": np.where(rng.random(n) < 0.3, 2.0, rng.uniform(0, 4, n))}),
        (hierarchy.systems["khepera"], hierarchy,
         {"d_t": rng.uniform(-50, 750, n), "phi_t": rng.uniform(-1.7, 1.7, n),
          "d_o": rng.uniform(-10, 160, (n, 8)), "phi_o": rng.uniform(-1.7, 1.7, (n, 8))}),
    )
    for graph, model, values in cases:
        ref = general_graph(graph)
        for _, s in slot_cases(model, rng, n):
            got = graph.evaluate(s, probes=True, **values)
            want = ref.evaluate(s, probes=True, **values)
            assert got.keys() == want.keys()
            for key in want:
                assert_close(np.asarray(got[key]), np.asarray(want[key]),
                             model if model is small else None)


def test_system_broadcasts_one_row_of_inputs(hierarchy: CompiledModel) -> None:
    graph = hierarchy.systems["khepera"]
    rng = np.random.default_rng(8)
    d_o, phi_o = rng.uniform(0, 150, (1, 8)), rng.uniform(-1.5, 1.5, (1, 8))
    d_t = rng.uniform(0, 700, 4)
    got = graph.evaluate(d_t=d_t, phi_t=0.3, d_o=d_o, phi_o=phi_o)
    for i in range(4):
        one = graph.evaluate(d_t=d_t[i], phi_t=0.3, d_o=d_o, phi_o=phi_o)
        for key in got:
            assert got[key][i] == pytest.approx(float(one[key][0]), rel=RTOL)


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(d=finite, phi=st.floats(-3.0, 3.0), row=st.booleans())
def test_single_samples_match_the_general_path(hierarchy: CompiledModel, d: float, phi: float,
                                               row: bool) -> None:
    plan = hierarchy.controllers["target"].plan
    x = np.array([[d, phi]]) if row else np.array([d, phi])
    assert_close(evaluate_plan(plan, x), evaluate_plan(general(plan), x))


# `and min` over many rules: the conjunction runs in blocks of sample rows (issue 12).
MIN_MODEL = """
input e [-1, 1] {
  NEG = sigmoid(-8, -0.3)
  ZERO = bell(0.3, 2, 0)
  POS = sigmoid(8, 0.3)
}
input de [-1, 1] {
  DN DZ DP = tri_partition()
}
input q [0, 1] {
  LO HI = tri_partition()
}
output u [-2, 2]
output w [0, 1]

controller pid(e, de, q) -> (u, w) {
  and min
  or max
  default 0
  rules {
    if e is NEG and de is DN and q is HI then u = -1.5, w = 0.9
    if e is POS or de is DP then u = 1 weight 0.8
    if e is ZERO and not de is DZ then u = 0.5 * e - 0.25 * de + 0.1
    if not (e is NEG or e is POS) and q is LO then w = 0.1
    if e is not ZERO then w = 0.9 weight 0.5
    if q is LO then u = 0.25
  }
}
"""


def test_min_conjunction_equals_the_one_gather_reduction() -> None:
    rng = np.random.default_rng(11)
    ext = rng.uniform(0, 1, (37, 9))
    ext[3, 4] = np.nan  # a NaN membership stays NaN in every clause that reads it
    lits = rng.integers(0, 9, (23, 3))
    want = ext[:, lits].min(axis=2)
    for budget in (1, 5, 23, 24, 10**6):
        np.testing.assert_array_equal(evaluate.min_conjunction(ext, lits, budget), want)


def test_min_blocks_change_no_bit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "pid.fz"
    path.write_text(MIN_MODEL)
    plan = fuzzydsl.compile(fuzzydsl.load(path)).controllers["pid"].plan
    assert plan.and_code != 0 and not plan.single_clause
    x = inputs(plan, np.random.default_rng(3), 500)
    whole = evaluate_plan(plan, x)
    monkeypatch.setattr(evaluate, "MIN_GATHER", 1)  # one sample row per block
    np.testing.assert_array_equal(evaluate_plan(plan, x), whole)
    # The unblocked reference, by hand: min over each clause's literals, max over clauses.
    mu = evaluate.memberships(plan, evaluate.clamp_inputs(plan, x), plan.term_params)
    ext = np.concatenate([mu, 1.0 - mu, np.ones((x.shape[0], 1))], axis=1)
    conj = ext[:, plan.clause_lits].min(axis=2)
    fire = np.maximum.reduceat(conj, plan.rule_clause_start[:-1], axis=1) * plan.rule_weight
    np.testing.assert_array_equal(evaluate.firing(plan, mu, plan.rule_weight), fire)
