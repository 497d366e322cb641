"""Tuning constraints on the data and plant paths: the least-squares solve in the genes
against an independent solve written here (every face of the constraints enumerated, each
solved by numpy.linalg.lstsq), and tunes that never leave their constraints (hypothesis).
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from conftest import ROOT, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.data.columns import evaluator_for
from fuzzydsl.lang.constraints import slot_constraints
from fuzzydsl.sim.plant_runner import run_on_plant
from fuzzydsl.tune.constrained_lstsq import ordered_qp
from fuzzydsl.tune.data_fit import DataSet, FitProblem, split_constrained, split_linear
from fuzzydsl.tune.genome import search_space

# Four Gaussians on [0, 10]; Z is Y mirrored (a tie), Y nondecreasing along x; C's width
# is searched by the optimiser, the cells are solved by least squares.
MODEL = """
input x [0, 10] {
  A = gauss(0, 1.5)
  B = gauss(10/3, 1.5)
  C = gauss(20/3, 1.5 tunable [1, 3])
  D = gauss(10, 1.5)
}
output y [0, 100]
output z [0, 100]
table Y(x) tunable [0, 100] {
  x \\ y | A   B   C   D
  y     | 10  20  30  40
}
table Z(x) tunable [0, 100] {
  x \\ z | A   B   C   D
  z     | 40  30  20  10
}
controller c(x) -> (y, z) {
  default 0
  y = table Y
  z = table Z
}
tie Z(p) = Y(-p)
monotone Y along x nondecreasing
"""
CENTRES = np.array([0.0, 10 / 3, 20 / 3, 10.0])


def memberships(x: np.ndarray, sigma_c: float = 1.5) -> np.ndarray:
    """Normalised firing strengths from eq. (5), written out here."""
    widths = np.array([1.5, 1.5, sigma_c, 1.5])
    w = np.exp(-(((x[:, None] - CENTRES) / widths) ** 2))
    return w / w.sum(axis=1, keepdims=True)


def best_on_faces(a: np.ndarray, y: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """argmin |a v - y|^2 over lo <= v1 <= v2 <= ... <= vn <= hi, by brute force: the
    optimum lies on a face where neighbours are merged into blocks and each block is free
    or at a bound; every face is solved by lstsq and the best feasible one kept."""
    n = a.shape[1]
    best, best_v = np.inf, None
    for cuts in itertools.product((False, True), repeat=n - 1):  # True: a new block
        blocks = np.cumsum([0, *cuts])
        k = blocks[-1] + 1
        merged = np.stack([a[:, blocks == b].sum(axis=1) for b in range(k)], axis=1)
        for where in itertools.product((0, 1, 2), repeat=k):  # free, at lo, at hi
            fixed = np.array([lo if w == 1 else hi for w in where])
            free = np.array(where) == 0
            v = fixed.copy()
            if free.any():
                rest = y - merged[:, ~free] @ fixed[~free]
                v[free] = np.linalg.lstsq(merged[:, free], rest, rcond=None)[0]
            values = v[blocks]
            if (np.all(np.diff(values) >= -1e-12) and values.min() >= lo - 1e-12
                    and values.max() <= hi + 1e-12):
                cost = float(np.sum((a @ values - y) ** 2))
                if cost < best:
                    best, best_v = cost, values
    assert best_v is not None
    return best_v


def _write_csv(path: Path, *columns: np.ndarray) -> None:
    rows = zip(*(c.tolist() for c in columns), strict=True)
    path.write_text("x,y,z\n" + "".join(",".join(map(repr, r)) + "\n" for r in rows))


def _cells(model: fuzzydsl.LoadedModel, table: str) -> np.ndarray:
    s = model.slots
    return np.array([s.values[s.index(f"{table}[{t}]")] for t in "ABCD"])


def _fit(tmp_path: Path, text: str, seed: int, y_cells: list[float], z_cells: list[float]
         ) -> tuple[fuzzydsl.LoadedModel, str, np.ndarray, np.ndarray]:
    """`tune --data` of Y's cells on rows drawn from the given cells with noise 1: the tuned
    model, tune's stderr, the stacked memberships of y and z, and the stacked observations."""
    model = tmp_path / "m.fz"
    model.write_text(text)
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 10, 300)
    m = memberships(x)
    y = m @ np.array(y_cells) + rng.normal(0, 1.0, x.size)
    z = m @ np.array(z_cells) + rng.normal(0, 1.0, x.size)
    _write_csv(tmp_path / "fit.csv", x, y, z)
    out = tmp_path / "tuned.fz"
    run = run_cli(["tune", str(model), "--data", str(tmp_path / "fit.csv"), "--controller",
                   "c", "--slots", "Y[*", "--backend", "numpy", "-o", str(out)])
    assert run.status == 0, run.stderr
    # z = m @ Z = m @ reversed(Y): one problem in Y's four cells, stacked.
    return fuzzydsl.load(out), run.stderr, np.concatenate([m, m[:, ::-1]]), np.concatenate(
        [y, z])


def test_tied_monotone_cells_are_the_best_on_the_faces_of_the_constraints(
        tmp_path: Path) -> None:
    # A truth that breaks the order (B above C) and a mirror that is off: both bind.
    tuned, stderr, a, y = _fit(tmp_path, MODEL, 3, [15.0, 60.0, 35.0, 80.0],
                               [70.0, 30.0, 50.0, 5.0])  # loading raises on a broken one
    assert "least squares solves 4 genes for 8 linear slots" in stderr
    # Written in the cells' own style (two decimals), as tune writes every number.
    np.testing.assert_allclose(_cells(tuned, "Y"), best_on_faces(a, y, 0.0, 100.0),
                               atol=0.005)
    np.testing.assert_array_equal(_cells(tuned, "Z"), _cells(tuned, "Y")[::-1])


def test_a_tie_alone_is_one_summed_column_of_lstsq(tmp_path: Path) -> None:
    text = MODEL.replace("monotone Y along x nondecreasing\n", "")
    tuned, _, a, y = _fit(tmp_path, text, 4, [20.0, 40.0, 30.0, 50.0],
                          [45.0, 35.0, 45.0, 25.0])
    want = np.linalg.lstsq(a, y, rcond=None)[0]
    np.testing.assert_allclose(_cells(tuned, "Y"), want, atol=0.005)


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 4), st.integers(0, 2**31 - 1))
def test_the_active_set_solve_is_the_best_ordered_point(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n + 2, n))
    a[:, rng.integers(n)] *= rng.integers(0, 2)  # now and then a column that never fires
    y = rng.normal(size=n + 2) * 3
    gram, rhs = a.T @ a, a.T @ y
    start = np.sort(rng.uniform(-1, 1, n))
    got = ordered_qp(gram, rhs, np.full(n, -1.0), np.full(n, 1.0),
                     [(i, i + 1) for i in range(n - 1)], start)
    assert np.all(np.diff(got) >= -1e-12) and got.min() >= -1 and got.max() <= 1
    want = best_on_faces(a, y, -1.0, 1.0)
    assert np.sum((a @ got - y) ** 2) == pytest.approx(np.sum((a @ want - y) ** 2),
                                                       rel=1e-9, abs=1e-9)


LOADED = fuzzydsl.load("m.fz", text=MODEL)
EVALUATOR = evaluator_for(fuzzydsl.compile(LOADED), "c", "numpy")


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-50, 150), min_size=8, max_size=8), st.floats(1, 3),
       st.integers(0, 2**31 - 1))
def test_a_data_fit_never_leaves_its_constraints(truth: list[float], sigma: float,
                                                 seed: int) -> None:
    slots = LOADED.slots
    constraints = slot_constraints(LOADED.ir, slots)
    x = np.random.default_rng(seed).uniform(0, 10, 60)
    m = memberships(x, sigma)
    data = DataSet(x[:, None], np.stack([m @ truth[:4], m @ truth[4:]], axis=1), (0, 1))
    values = slots.values.astype(np.float64)
    chosen = search_space(constraints, slots, list(range(len(slots)))).indices

    run = EVALUATOR.run
    linear, searched = split_linear(run, data, values, slots.lower, slots.upper, chosen,
                                    EVALUATOR.plan)
    linear, searched = split_constrained(constraints, linear, searched)
    problem = FitProblem(run, data, values, slots.lower, slots.upper, tuple(linear),
                         tuple(searched), plan=EVALUATOR.plan,
                         linear_genome=search_space(constraints, slots, linear).genome)
    solved = problem.solve(np.array([sigma]))
    y = np.array([solved[slots.index(f"Y[{t}]")] for t in "ABCD"])
    z = np.array([solved[slots.index(f"Z[{t}]")] for t in "ABCD"])
    assert np.array_equal(z, y[::-1])
    assert np.all(np.diff(y) >= 0) and y.min() >= 0 and y.max() <= 100


def test_a_constraint_between_a_solved_and_a_searched_slot_searches_both() -> None:
    text = MODEL + "tie x.B.sigma = x.C.sigma\n"
    text = text.replace("B = gauss(10/3, 1.5)", "B = gauss(10/3, 1.5 tunable [1, 3])")
    model = fuzzydsl.load("m.fz", text=text)
    constraints = slot_constraints(model.ir, model.slots)
    s = model.slots
    cells = [s.index(f"{t}[{k}]") for t in "YZ" for k in "ABCD"]
    widths = [s.index("x.B.sigma"), s.index("x.C.sigma")]
    assert split_constrained(constraints, cells, widths) == (sorted(cells), sorted(widths))
    # A made-up order relation from a cell to a width moves that cell over, its tie and the
    # cells ordered against it with it: here both tables.
    from fuzzydsl.lang.constraints import Order, SlotConstraints

    joined = SlotConstraints(constraints.ties, (*constraints.order,
                                                Order(s.index("Y[A]"), widths[0], None)))
    linear, searched = split_constrained(joined, cells, widths)
    assert (linear, searched) == ([], sorted(cells + widths))


TANK = ROOT / "models" / "examples" / "tank"
SHORT = "defaults: {dt: 0.2, t_max: 1}\nscenarios:\n  - {name: fill, level: 0.2, setpoint: 1.5}\n"


@settings(max_examples=4, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_a_plant_tune_never_leaves_its_constraints(seed: int) -> None:
    """Every individual the search hands the plant keeps the tank table monotone along both
    axes, and the written model reloads under the constraints."""
    seen: list[np.ndarray] = []

    def recording(*args: object, **kwargs: object) -> object:
        seen.append(np.asarray(kwargs["slots"]))
        return run_on_plant(*args, **kwargs)  # type: ignore[arg-type]

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "tank.fz").write_text((TANK / "tank.fz").read_text()
                                      + "monotone inflow along e nondecreasing, "
                                      "rate nonincreasing\n")
        (work / "s.yaml").write_text(SHORT)
        with mock.patch("fuzzydsl.cli.tune_plant.run_on_plant", recording):
            run = run_cli(["tune", str(work / "tank.fz"), "--plant",
                           f"{TANK / 'tank_plant.py'}:Tank", "--scenarios",
                           str(work / "s.yaml"), "--generations", "2",
                           "--population", "4", "--seed", str(seed), "--init", "random",
                           "--backend", "numpy", "-o", str(work / "out.fz")])
        assert run.status == 0, run.stderr
        assert "the optimiser searches 9 genes for these 9 slots" in run.stderr
        tuned = fuzzydsl.load(work / "out.fz")  # a broken constraint would refuse to load
    names = [s.name for s in tuned.slots.slots]
    grid = [[names.index(f"inflow[{e},{r}]") for r in ("FALL", "STEADY", "RISE")]
            for e in ("NEG", "ZERO", "POS")]
    assert len(seen) > 2
    for rows in seen:
        for row in np.atleast_2d(rows):
            table = row[np.array(grid)]
            assert (np.diff(table, axis=0) >= 0).all() and (np.diff(table, axis=1) <= 0).all()
            assert table.min() >= 0 and table.max() <= 1
