"""`tune --data --method anfis`: the analytic gradient against finite differences through the
evaluator, a fit that reaches the noise, determinism, and the cases it refuses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fuzzydsl
from fuzzydsl.data.columns import evaluator_for
from fuzzydsl.tune.anfis import _jacobian, fit_anfis
from fuzzydsl.tune.data_fit import DataSet, FitProblem, split_linear
from tests.conftest import run_cli

MODEL = """
input x [0, 1] {
  A = gauss(0 tunable [-0.3, 0.3], 0.3 tunable [0.1, 0.6])
  B = gauss(0.5 tunable [0.2, 0.8], 0.3 tunable [0.1, 0.6])
  C = gauss(1 tunable [0.7, 1.3], 0.3 tunable [0.1, 0.6])
}
input y [0, 1] {
  P = gauss_sd(0 tunable [-0.3, 0.3], 0.3 tunable [0.1, 0.6])
  Q = gauss_sd(1 tunable [0.7, 1.3], 0.3 tunable [0.1, 0.6])
}
output z [0, 10]
table Z(x, y) tunable [0, 10] {
  x \\ y | P  Q
  A     | 5  5
  B     | 5  5
  C     | 5  5
}
controller fit(x, y) -> (z) {
  and product
  defuzzify weighted_average
  default 0
  z = table Z
}
"""
NOISE = 0.05


def _problem(tmp_path: Path) -> tuple[FitProblem, fuzzydsl.LoadedModel, np.ndarray]:
    """The model, 600 noisy rows from it with its cells drawn anew and its memberships
    moved by up to a fifth of their ranges, and the fit problem over every slot."""
    (tmp_path / "m.fz").write_text(MODEL)
    model = fuzzydsl.load(tmp_path / "m.fz")
    ev = evaluator_for(fuzzydsl.compile(model), None, "numpy")
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, (600, 2))
    truth = model.slots.values.astype(float).copy()
    cells = [i for i, s in enumerate(model.slots.slots) if s.kind == "cell"]
    truth[cells] = rng.uniform(1, 9, len(cells))
    others = [i for i in range(len(truth)) if i not in cells]
    span = model.slots.upper[others] - model.slots.lower[others]
    truth[others] += rng.uniform(-0.2, 0.2, len(others)) * span
    y = ev.run(x, truth) + rng.normal(0, NOISE, (600, 1))
    data = DataSet(x, y, (0,))
    s = model.slots
    lower, upper = s.lower.astype(float), s.upper.astype(float)
    linear, searched = split_linear(ev.run, data, s.values.astype(float), lower, upper,
                                    list(range(len(s))), ev.plan)
    problem = FitProblem(ev.run, data, s.values.astype(float), lower, upper, tuple(linear),
                         tuple(searched), plan=ev.plan)
    return problem, model, truth


def test_the_split_read_off_the_plan_is_the_probed_one(tmp_path: Path) -> None:
    problem, model, _ = _problem(tmp_path)
    probed = split_linear(problem.run, problem.train, problem.values, problem.lower,
                          problem.upper, list(range(len(model.slots))))
    assert (list(problem.linear), list(problem.searched)) == probed
    assert len(problem.linear) == 6 and len(problem.searched) == 10


def test_the_gradient_is_the_evaluators_finite_difference(tmp_path: Path) -> None:
    problem, _, _ = _problem(tmp_path)
    slots = problem.solve()
    assert problem.plan is not None
    jac = _jacobian(problem.plan, problem, slots)
    for k, slot in enumerate(problem.searched):
        h = 1e-6
        up, down = slots.copy(), slots.copy()
        up[slot] += h
        down[slot] -= h
        fd = ((problem.predict(problem.train, up) - problem.predict(problem.train, down))
              / (2 * h)).T.reshape(-1)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-5, atol=1e-6)


def test_anfis_reaches_the_noise_and_is_deterministic(tmp_path: Path) -> None:
    problem, _, _ = _problem(tmp_path)
    cells_only = problem.score(problem.train, problem.solve())
    first = fit_anfis(problem)
    again = fit_anfis(problem)
    np.testing.assert_array_equal(first.slots, again.slots)
    assert first.history == again.history
    rmse = float(np.sqrt(first.loss))
    assert rmse < 1.05 * NOISE < np.sqrt(cells_only)
    # Every slot stays in its bounds, and the loss is the evaluator's on the result.
    assert np.all((first.slots >= problem.lower) & (first.slots <= problem.upper))
    assert first.loss == problem.score(problem.train, first.slots)
    losses = [h.loss for h in first.history]
    assert losses == sorted(losses, reverse=True)  # only improving steps are taken


def test_tune_data_method_anfis_end_to_end(tmp_path: Path) -> None:
    problem, _, _ = _problem(tmp_path)
    rows = np.column_stack([problem.train.x, problem.train.observed])
    csv = tmp_path / "train.csv"
    csv.write_text("x,y,z\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in rows.tolist()))
    run = run_cli(["tune", str(tmp_path / "m.fz"), "--data", str(csv), "--method", "anfis",
                   "-o", str(tmp_path / "out.fz")])
    assert run.status == 0, run.stderr
    assert "10 by Levenberg-Marquardt (anfis)" in run.stderr
    fitted = fuzzydsl.load(tmp_path / "out.fz")
    ev = evaluator_for(fuzzydsl.compile(fitted), None, "numpy")
    rmse = float(np.sqrt(np.mean((ev.run(problem.train.x, None) - problem.train.observed) ** 2)))
    assert rmse < 1.06 * NOISE  # the written (rounded) values fit as well


def test_tune_data_method_anfis_keeps_the_models_expectations(tmp_path: Path) -> None:
    # As the search path does: a fit that breaks an `expect` of its model writes nothing.
    problem, _, _ = _problem(tmp_path)
    rows = np.column_stack([problem.train.x, problem.train.observed])
    csv = tmp_path / "train.csv"
    csv.write_text("x,y,z\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in rows.tolist()))
    # Every cell starts at 5: z = 5 everywhere, until the fit moves the cells.
    (tmp_path / "m.fz").write_text(MODEL + "expect fit: 4.9 <= z <= 5.1\n")
    argv = ["tune", str(tmp_path / "m.fz"), "--data", str(csv), "--method", "anfis",
            "-o", str(tmp_path / "out.fz")]
    run = run_cli(argv)
    assert run.status == 1, run.stderr
    assert "10 by Levenberg-Marquardt (anfis)" in run.stderr
    assert "the tuned model breaks 1 expectation" in run.stderr
    assert not (tmp_path / "out.fz").exists()
    assert run_cli([*argv, "--ignore-expectations"]).status == 0
    assert (tmp_path / "out.fz").exists()


@pytest.mark.parametrize(("change", "argv", "message"), [
    (None, ["--method", "anfis"], "fuzzydsl: error: --method anfis fits to data: give "
                                  "--data TRAIN"),
    (("gauss(0.5 tunable [0.2, 0.8], 0.3 tunable [0.1, 0.6])",
      "tri(0.2 tunable [0.1, 0.3], 0.5, 0.8)"), ["--method", "anfis", "--data"],
     "fuzzydsl: error: --method anfis: term 'x.B' is not a Gaussian: the analytic gradient "
     "covers gauss and gauss_sd"),
    (None, ["--method", "anfis", "--loss", "mae", "--data"],
     "fuzzydsl: error: --method anfis: it minimises the squared error: use --loss mse"),
])
def test_anfis_refuses_what_its_gradient_does_not_cover(
        tmp_path: Path, change: tuple[str, str] | None, argv: list[str], message: str) -> None:
    text = MODEL if change is None else MODEL.replace(*change)
    (tmp_path / "m.fz").write_text(text)
    (tmp_path / "d.csv").write_text("x,y,z\n0.1,0.2,3\n0.5,0.5,4\n0.9,0.1,6\n")
    if argv[-1] == "--data":
        argv = [*argv, str(tmp_path / "d.csv")]
    run = run_cli(["tune", str(tmp_path / "m.fz"), *argv, "-o", str(tmp_path / "o.fz")])
    assert run.status == 2
    assert run.stderr.strip().splitlines()[-1] == message
