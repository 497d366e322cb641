"""CMA-ES beside the GA: reproducible by seed, a resumed run equal to an uninterrupted one,
checkpoints checked, and `tune --method cmaes` on data and on the robot's scenarios."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.tune.cmaes import run_cmaes
from fuzzydsl.tune.settings import GASettings

pytest.importorskip("cma")


def _bowl(x: np.ndarray) -> np.ndarray:
    """A shifted quadratic with its minimum (0) at 0.3 in every coordinate."""
    return np.sum((x - 0.3) ** 2, axis=1)


SETTINGS = GASettings(population=8, generations=30, seed=4)


def test_same_seed_same_run_and_it_finds_the_minimum() -> None:
    a = run_cmaes(_bowl, np.zeros(4), np.ones(4), SETTINGS, current=np.full(4, 0.9))
    b = run_cmaes(_bowl, np.zeros(4), np.ones(4), SETTINGS, current=np.full(4, 0.9))
    assert a.best.tobytes() == b.best.tobytes() and a.best_cost == b.best_cost
    assert a.evaluations == 8 * 31 and a.generations_done == 30
    assert a.best_cost < 1e-3 and np.all((a.best >= 0) & (a.best <= 1))
    other = run_cmaes(_bowl, np.zeros(4), np.ones(4), SETTINGS.model_copy(update={"seed": 5}),
                      current=np.full(4, 0.9))
    assert other.best_cost != a.best_cost


def test_resume_replays_to_the_uninterrupted_result(tmp_path: Path) -> None:
    whole = run_cmaes(_bowl, np.zeros(3), np.ones(3), SETTINGS, current=np.full(3, 0.5))
    ck = tmp_path / "ck.json"
    short = SETTINGS.model_copy(update={"generations": 12})
    run_cmaes(_bowl, np.zeros(3), np.ones(3), short, current=np.full(3, 0.5), checkpoint=ck)
    resumed = run_cmaes(_bowl, np.zeros(3), np.ones(3), SETTINGS, current=np.full(3, 0.5),
                        resume=ck)
    assert resumed.best.tobytes() == whole.best.tobytes()
    assert resumed.evaluations == whole.evaluations
    assert [h.best_cost for h in resumed.history] == [h.best_cost for h in whole.history]


@pytest.mark.parametrize(("edit", "code"), [
    (lambda s: {**s, "kind": "x"}, "is not a CMA-ES checkpoint"),
    (lambda s: {**s, "costs": [[1.0]]}, "is damaged"),
    (lambda s: {**s, "best": [float("nan")] * 3}, "is damaged"),
    (lambda s: {**s, "lower": [0.0, 0.0, -1.0]}, "was made for other slots"),
    (lambda s: {**s, "settings": {**s["settings"], "population": 9}},
     r"population=9 \(now 8\)"),
    (lambda s: {**s, "last_first": [0.0, 0.0, 0.0]}, "does not replay exactly"),
])
def test_tampered_checkpoints_are_refused(tmp_path: Path, edit: object, code: str) -> None:
    ck = tmp_path / "ck.json"
    run_cmaes(_bowl, np.zeros(3), np.ones(3), SETTINGS, current=np.full(3, 0.5), checkpoint=ck)
    state = json.loads(ck.read_text())
    ck.write_text(json.dumps(edit(state)))  # type: ignore[operator]
    with pytest.raises(FuzzyDslError, match=code):
        run_cmaes(_bowl, np.zeros(3), np.ones(3), SETTINGS, current=np.full(3, 0.5),
                  resume=ck)


def test_nan_costs_count_as_the_worst() -> None:
    def cost(x: np.ndarray) -> np.ndarray:
        f = _bowl(x)
        return np.where(x[:, 0] > 0.6, np.nan, f)

    r = run_cmaes(cost, np.zeros(2), np.ones(2), SETTINGS, current=np.full(2, 0.9))
    assert np.isfinite(r.best_cost) and r.best[0] <= 0.6


def test_a_missing_cma_is_named(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "cma", None)
    run = run_cli(["tune", str(ROOT / "models" / "target_flc.fz"), "--method", "cmaes",
                   "--report", str(tmp_path / "r.json")])
    assert run.status == 2
    assert run.stderr == ("fuzzydsl: error: --method cmaes needs the cma package: "
                          "pip install '.[cmaes]' (or use --method ga)\n")


def test_tune_on_data_with_cmaes(tmp_path: Path) -> None:
    folder = ROOT / "models" / "examples" / "fit"
    run = run_cli(["tune", str(folder / "surface.fz"), "--data", str(folder / "train.csv"),
                   "--method", "cmaes", "--report", str(tmp_path / "r.json")])
    assert run.status == 0, run.stderr
    # Only cells are tunable there: CMA-ES has nothing to search, least squares does it all.
    assert json.loads((tmp_path / "r.json").read_text())["searched_slots"] == 0


def test_tune_scenarios_with_cmaes_is_reproducible(tmp_path: Path) -> None:
    argv = ["tune", str(ROOT / "models" / "target_flc.fz"), "--method", "cmaes",
            "--generations", "1", "--population", "4", "--seed", "3", "--slots", "VR[VS,*",
            "--backend", "numpy"]
    a, b = run_cli([*argv, "--report", str(tmp_path / "a.json")]), \
        run_cli([*argv, "--report", str(tmp_path / "b.json")])
    assert a.status == b.status == 0, a.stderr
    ra, rb = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert ra["best_fitness"] == rb["best_fitness"] and ra["evaluations"] == 8
