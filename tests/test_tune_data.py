"""`tune --data`: the consequents solved exactly, the hybrid GA, reports and clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli
from fit_model import MODEL, memberships

import fuzzydsl


@pytest.fixture
def work(tmp_path: Path) -> Path:
    (tmp_path / "m.fz").write_text(MODEL)
    rng = np.random.default_rng(11)
    for name, n in (("train", 200), ("val", 100)):
        x = rng.uniform(0, 10, n)
        y = memberships(x, 1.8) @ np.array([20.0, 70.0, 40.0]) + rng.normal(0, 1.0, n)
        (tmp_path / f"{name}.csv").write_text(
            "x,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), y.tolist(),
                                                              strict=True)))
    return tmp_path


def _cells(path: Path) -> list[float]:
    model = fuzzydsl.load(path)
    return [model.slots.slots[model.slots.index(f"Y[{t}]")].value for t in ("LO", "MID", "HI")]


def test_consequents_alone_are_one_least_squares_solve(work: Path) -> None:
    run = run_cli(["tune", str(work / "m.fz"), "--data", str(work / "train.csv"),
                   "--slots", "Y[*", "-o", str(work / "out" / "m.fz"),
                   "--report", str(work / "r.json")])
    assert run.status == 0, run.stderr
    data = np.loadtxt(work / "train.csv", delimiter=",", skiprows=1)
    want = np.linalg.lstsq(memberships(data[:, 0]), data[:, 1], rcond=None)[0]
    # Written with the digits tune gives a slot of range 100 (two decimals): equal to that.
    np.testing.assert_allclose(_cells(work / "out" / "m.fz"), want, rtol=0, atol=0.005)
    report = json.loads((work / "r.json").read_text())
    assert (report["linear_slots"], report["searched_slots"]) == (3, 0)
    (train,) = report["rows"]
    assert train["loss_after"] < train["loss_before"]
    assert "least squares: 3 slots" in run.stdout


def test_membership_parameters_are_searched_with_the_solve_inside(work: Path) -> None:
    run = run_cli(["tune", str(work / "m.fz"), "--data", str(work / "train.csv"),
                   "--validate", str(work / "val.csv"), "--generations", "3",
                   "--population", "6", "--seed", "2", "--report", str(work / "r.json")])
    assert run.status == 0, run.stderr
    report = json.loads((work / "r.json").read_text())
    assert (report["linear_slots"], report["searched_slots"]) == (3, 1)
    train, val = report["rows"]
    assert (train["set"], val["set"]) == ("train", "validate")
    # The GA starts from the model's sigma with the cells solved for it, so it can only do
    # better than the consequents alone; the data were made with sigma 1.8.
    alone = run_cli(["tune", str(work / "m.fz"), "--data", str(work / "train.csv"),
                     "--slots", "Y[*", "--report", str(work / "a.json")])
    assert alone.status == 0
    only_cells = json.loads((work / "a.json").read_text())["rows"][0]["loss_after"]
    assert train["loss_after"] <= only_cells * (1 + 1e-6)


@pytest.mark.parametrize(("extra", "message"), [
    (["--dt", "0.1"], "fuzzydsl: error: --dt applies to tuning on scenarios, not to --data"),
    (["--ridge", "-1"], "argument --ridge: -1 is not a finite number >= 0"),
    (["--output-weight", "q=1"], "'q' is not an observed output (y)"),
    (["--controller", "nope"], "no controller 'nope'"),
])
def test_bad_options(work: Path, extra: list[str], message: str) -> None:
    run = run_cli(["tune", str(work / "m.fz"), "--data", str(work / "train.csv"), *extra,
                   "--report", str(work / "r.json")])
    assert run.status == 2 and message in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def test_data_only_options_need_data(work: Path) -> None:
    run = run_cli(["tune", str(work / "m.fz"), "--ridge", "1",
                   "--report", str(work / "r.json")])
    assert (run.status, run.stderr) == (2, "fuzzydsl: error: --ridge needs --data TRAIN\n")


def test_data_without_an_output_column_or_with_a_bad_cell(work: Path) -> None:
    (work / "in.csv").write_text("x\n1\n2\n")
    report = ["--report", str(work / "r.json")]
    run = run_cli(["tune", str(work / "m.fz"), "--data", str(work / "in.csv"), *report])
    assert run.status == 2
    assert "has no column named after an output of 'c' (y): nothing to fit" in run.stderr
    (work / "bad.csv").write_text("x,y\n1,2\n3,x4\n")
    run = run_cli(["tune", str(work / "m.fz"), "--data", str(work / "bad.csv"), *report])
    assert run.status == 2
    assert run.stderr.startswith(f"{work / 'bad.csv'}:3:3: error: 'x4' is not a number in "
                                 "column 'y'")


def test_the_bundled_fitting_example(tmp_path: Path) -> None:
    folder = ROOT / "models" / "examples" / "fit"
    run = run_cli(["tune", str(folder / "surface.fz"), "--data", str(folder / "train.csv"),
                   "--validate", str(folder / "validate.csv"), "--report",
                   str(tmp_path / "r.json")])
    assert run.status == 0, run.stderr
    lines = run.stdout.splitlines()
    train = lines[1].split()
    val = lines[2].split()
    # The table learns the surface: validation RMSE falls from about 5 to under 1.
    assert float(val[-1]) < 1.0 < 5.0 < float(val[-3])
    assert float(train[-1]) < 1.0
