"""Declared objectives of `tune` on scenarios: each term by hand, the default as before, errors,
--validate and --select-on validate, and both simulators giving the same terms."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

import fuzzydsl
from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.sim.closed_loop import Observation, simulate
from fuzzydsl.sim.robot import KHEPERA_II
from fuzzydsl.sim.runner import run_scenarios
from fuzzydsl.sim.scenarios import load_scenarios
from fuzzydsl.tune.fitness import penalised_cost
from fuzzydsl.tune.objectives import (
    DEFAULT_OBJECTIVE,
    Objective,
    cost_bound,
    match_targets,
    objective_cost,
    term_values,
)
from fuzzydsl.tune.settings import GASettings, parse_settings

DT = 0.01
# Straight along the x axis past a disc 100 mm off the line: the robot (radius 35) comes
# within 100 - 35 - 20 = 45 mm of its surface when it passes x = 250.
PASS_BY = """
defaults: {dt: 0.01, t_max: 20}
scenarios:
  - {name: pass, start: [0, 0], heading: 0, target: [500, 0], obstacles: [[250, 100, 20]]}
  - {name: free, start: [0, 0], heading: 0, target: [300, 0]}
"""


def _wobble(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """100 mm/s on both wheels, the right one 100 and 100 + 2 in turn: a known jitter."""
    _wobble.calls += 1  # type: ignore[attr-defined]
    vr = np.full(obs.d_t.shape, 100.0 + (2.0 if _wobble.calls % 2 else 0.0))  # type: ignore[attr-defined]
    return vr, np.full(obs.d_t.shape, 100.0)


@pytest.fixture
def pass_by(tmp_path: Path):  # type: ignore[no-untyped-def]
    path = tmp_path / "pass.yaml"
    path.write_text(PASS_BY)
    return load_scenarios(path)


def _straight(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    return np.full(obs.d_t.shape, 100.0), np.full(obs.d_t.shape, 100.0)


def test_terms_against_the_recorded_trajectory(pass_by) -> None:  # type: ignore[no-untyped-def]
    res = simulate(_straight, pass_by, record=True)
    assert res.success.all()
    obj = Objective(J=1.0, time=1.0, clearance={"weight": 1.0, "margin": 60.0},
                    smoothness=1.0, match={"values": {"pass": 400.0}})
    targets = match_targets(obj, res.names, [None, None])
    values = term_values(obj, res, targets)
    tr = res.trajectories
    assert tr is not None
    for k, tx in enumerate((500.0, 300.0)):
        t, x, y = tr.path(0, k, float(res.time[0, k]))
        length = float(np.sum(np.hypot(np.diff(x), np.diff(y))))  # straight: chord = arc
        assert values["J"][0, k] == pytest.approx(length, rel=1e-12)
        # It stops at the first step within 15 mm of the target, 1 mm a step.
        assert values["time"][0, k] == pytest.approx(t[-1])
        assert tx - x[-1] <= KHEPERA_II.reach_tolerance < tx - x[-2]
        assert values["smoothness"][0, k] == 0.0  # constant speeds
    # Closest approach of the body to the disc surface, from the recorded poses.
    gap = float(np.min(np.hypot(tr.x[0, 0] - 250.0, tr.y[0, 0] - 100.0))) - 35.0 - 20.0
    assert values["clearance"][0, 0] == pytest.approx(60.0 - gap, abs=1e-9)
    assert values["clearance"][0, 0] == pytest.approx(15.0, abs=1e-6)
    assert values["clearance"][0, 1] == 0.0  # no obstacle: no penalty
    j = res.J[0, 0]
    assert values["match"][0, 0] == pytest.approx(((j - 400.0) / 400.0) ** 2, rel=1e-12)
    assert values["match"][0, 1] == 0.0  # no value to match


def test_smoothness_is_the_mean_squared_change_between_steps(pass_by) -> None:  # type: ignore[no-untyped-def]
    _wobble.calls = 0  # type: ignore[attr-defined]
    res = simulate(_wobble, pass_by, record=False)
    steps = np.rint(res.time / DT).astype(int)
    # Every change of VR is +-2 mm/s, VL never changes: (steps - 1) changes of 4 (mm/s)^2.
    assert (steps > 100).all()
    np.testing.assert_allclose(res.wheel_change, 4.0, rtol=1e-12)
    obj = Objective(smoothness=1.0)
    nan = np.full(2, np.nan)
    np.testing.assert_allclose(term_values(obj, res, nan)["smoothness"], 4.0, rtol=1e-12)


def test_the_default_declaration_is_todays_cost_bit_for_bit() -> None:
    """Random tables on the paper scenarios (some fail): the same floats as before."""
    model = fuzzydsl.load(ROOT / "models" / "khepera_hierarchy.fz")
    compiled = fuzzydsl.compile(model)
    scenarios = load_scenarios(ROOT / "models" / "scenarios" / "paper.yaml")
    rng = np.random.default_rng(4)
    rows = np.tile(model.slots.values, (6, 1))
    rows[1:] = rng.uniform(model.slots.lower, model.slots.upper, (5, len(model.slots)))
    res = run_scenarios(compiled, scenarios, slots=rows, record=False)
    assert res.success.all(axis=1).any() and not res.success.all()
    t_max = 60.0
    old_bound = KHEPERA_II.max_wheel_speed * t_max * len(scenarios.scenarios) * 1.01
    bound = cost_bound(DEFAULT_OBJECTIVE, len(scenarios.scenarios), KHEPERA_II.max_wheel_speed,
                       t_max, np.full(7, np.nan))
    assert bound == old_bound
    old = penalised_cost(res.J, res.reached & ~res.collided, res.collided, remaining=None,
                         j_bound=old_bound)
    new = objective_cost(DEFAULT_OBJECTIVE, res, np.full(7, np.nan), bound)
    np.testing.assert_array_equal(new, old)
    assert GASettings().objective == DEFAULT_OBJECTIVE == Objective(J=1.0)


def test_failures_still_rank_below_every_success_with_all_terms(pass_by) -> None:  # type: ignore[no-untyped-def]
    res = simulate(_straight, pass_by, record=False, t_max=3.0)  # "pass" times out
    full = simulate(_straight, pass_by, record=False)
    obj = Objective(J=1.0, time=50.0, clearance={"weight": 10.0}, smoothness=1.0,
                    match={"values": {"pass": 1.0}})
    targets = match_targets(obj, res.names, [None, None])
    bound = cost_bound(obj, 2, KHEPERA_II.max_wheel_speed, 20.0, targets)
    failed = objective_cost(obj, res, targets, bound)
    ok = objective_cost(obj, full, targets, bound)
    assert ok[0] < bound < failed[0]


def test_a_misspelt_term_is_positioned_with_a_hint(tmp_path: Path) -> None:
    path = tmp_path / "ga.yaml"
    path.write_text("population: 6\nobjective:\n  J: 1\n  clearence: {margin: 30}\n")
    with pytest.raises(FuzzyDslError) as err:
        parse_settings(path.read_text(), str(path))
    (diag,) = err.value.diagnostics
    assert diag.message.startswith("unknown objective term 'clearence'")
    assert diag.span is not None and (diag.span.line, diag.span.column) == (4, 3)
    assert diag.hint == "did you mean 'clearance'?"
    # The same through the command line: one positioned line, exit 2.
    run = run_cli(["tune", str(ROOT / "models" / "target_flc.fz"), "--settings", str(path),
                   "--report", str(tmp_path / "r.json")])
    assert run.status == 2
    assert run.stderr.startswith(f"{path}:4:3: error: unknown objective term 'clearence'")
    assert "did you mean 'clearance'?" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize(("text", "words"), [
    ("objective: {J: 0}\n", "no term with a weight above 0"),
    ("objective: {J: -1}\n", "greater than or equal to 0"),
    ("objective: {match: {weight: 1}}\n", "match needs either"),
    ("objective: {match: {values: {a: 0}}}\n", "must be above 0"),
    ("objective: {failures: ignored}\n", "'ranked'"),
    ("objective: {clearance: {margin: 0}}\n", "greater than 0"),
])
def test_invalid_objectives_are_located(text: str, words: str) -> None:
    with pytest.raises(FuzzyDslError) as err:
        parse_settings(text, "ga.yaml")
    diag = err.value.diagnostics[0]
    assert words in diag.message and diag.span is not None and diag.span.line == 1


def test_an_objective_left_partial_weighs_only_its_terms() -> None:
    s = parse_settings("objective: {time: 2, clearance: {margin: 5}}\n")
    assert s.objective.weights() == {"J": 0.0, "time": 2.0, "clearance": 1.0,
                                     "smoothness": 0.0, "match": 0.0}
    assert s.objective.clearance is not None and s.objective.clearance.margin == 5.0


def test_numpy_and_numba_give_the_same_term_values() -> None:
    pytest.importorskip("numba")
    from fuzzydsl.sim.numba_closed_loop import run_scenarios_numba

    model = fuzzydsl.load(ROOT / "models" / "khepera_hierarchy.fz")
    compiled = fuzzydsl.compile(model)
    scenarios = load_scenarios(ROOT / "models" / "scenarios" / "paper.yaml")
    rows = np.tile(model.slots.values, (3, 1))
    rows[1:] = np.random.default_rng(8).uniform(model.slots.lower, model.slots.upper,
                                                (2, len(model.slots)))
    a = run_scenarios(compiled, scenarios, slots=rows, record=False)
    b = run_scenarios_numba(compiled, scenarios, slots=rows, record=False)
    obj = Objective(J=1.0, time=1.0, clearance={"margin": 80.0}, smoothness=1.0,
                    match={"paper": "after"})
    paper = [(s.paper.J_before, s.paper.J_after) if s.paper else None
             for s in scenarios.scenarios]
    targets = match_targets(obj, a.names, paper)
    assert not np.isnan(targets).any()
    ta, tb = term_values(obj, a, targets), term_values(obj, b, targets)
    assert set(ta) == {"J", "time", "clearance", "smoothness", "match"}
    for name in ta:
        np.testing.assert_allclose(tb[name], ta[name], rtol=1e-9, atol=1e-9, err_msg=name)
    assert (a.wheel_change > 0).all()


# ---- the command line -----------------------------------------------------------------------

SCENARIOS = """
defaults: {t_max: 60}
scenarios:
  - {name: left, start: [0, 0], heading: 0, target: [250, 200]}
  - {name: behind, start: [0, 0], heading: pi, target: [200, -50]}
"""
VALIDATE = """
defaults: {t_max: 60}
scenarios:
  - {name: v-right, start: [0, 0], heading: 0, target: [300, -150]}
  - {name: v-far, start: [0, 0], heading: 1, target: [-200, 350]}
"""


@pytest.fixture()
def model_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    # Run from inside the copy: the numba kernels' comments name each rule's file as seen
    # from the working folder, so the same relative name keeps one cached kernel for
    # every test (and session) instead of compiling anew for each temporary folder.
    monkeypatch.chdir(tmp_path)
    shutil.copy(ROOT / "models" / "target_flc.fz", tmp_path / "target_flc.fz")
    shutil.copytree(ROOT / "models" / "rules", tmp_path / "rules")
    (tmp_path / "scen.yaml").write_text(SCENARIOS)
    (tmp_path / "val.yaml").write_text(VALIDATE)
    return tmp_path


def _tune(model_dir: Path, *extra: str):  # type: ignore[no-untyped-def]
    return run_cli(["tune", str(model_dir / "target_flc.fz"), "--scenarios",
                    str(model_dir / "scen.yaml"), "--generations", "3", "--population", "6",
                    "--seed", "5", "--slots", "VR[S,*", "VL[S,*", *extra])


def _sum_j_if_all_succeed(model: Path, scenarios: Path) -> float:
    res = run_scenarios(fuzzydsl.compile(fuzzydsl.load(model)), load_scenarios(scenarios),
                        record=False)
    assert res.success.all()
    return float(res.J.sum())


def test_validate_reports_the_validation_cost(model_dir: Path) -> None:
    out, report = model_dir / "o" / "t.fz", model_dir / "r.json"
    run = _tune(model_dir, "--validate", str(model_dir / "val.yaml"), "-o", str(out),
                "--report", str(report))
    assert run.status == 0, run.stderr
    data = json.loads(report.read_text())
    val = data["validate"]
    cost = {r["term"]: r for r in val["terms"]}["cost"]
    # Independently: the tuned and the untuned model run on the validation file.
    assert cost["after"] == pytest.approx(_sum_j_if_all_succeed(out, model_dir / "val.yaml"),
                                          rel=1e-12)
    assert cost["before"] == pytest.approx(
        _sum_j_if_all_succeed(model_dir / "target_flc.fz", model_dir / "val.yaml"), rel=1e-12)
    assert [h["generation"] for h in data["history"]] == [0, 1, 2, 3]
    assert all(isinstance(h["validate"], float) for h in data["history"])
    assert [r["name"] for r in val["scenarios"]] == ["v-right", "v-far"]
    assert "val before" in run.stdout and "validating on 2 scenarios" in run.stderr
    # Training alone is the same tuned model: validation only watches.
    plain = _tune(model_dir, "-o", str(model_dir / "p" / "t.fz"))
    assert plain.status == 0
    velocity = Path("rules") / "velocity.fz"
    assert (out.parent / velocity).read_text() == (model_dir / "p" / velocity).read_text()


def test_select_on_validate_returns_the_best_on_validation(model_dir: Path) -> None:
    report = model_dir / "r.json"
    run = _tune(model_dir, "--validate", str(model_dir / "val.yaml"), "--select-on",
                "validate", "--report", str(report), "--objective", "J=1,time=5")
    assert run.status == 0, run.stderr
    data = json.loads(report.read_text())
    best_val = min(h["validate"] for h in data["history"])
    cost = {r["term"]: r for r in data["validate"]["terms"]}["cost"]
    assert cost["after"] == pytest.approx(best_val, rel=1e-5)  # the values as written
    assert data["select_on"] == "validate" and data["objective"]["time"] == 5.0
    assert "selected on validation" in run.stdout
    terms = {r["term"]: r for r in data["terms"]}
    assert set(terms) == {"J", "time", "collisions", "misses", "cost"}
    assert terms["cost"]["before"] == pytest.approx(terms["J"]["before"]
                                                    + 5 * terms["time"]["before"])


def test_markdown_report_and_plot_show_validation(model_dir: Path) -> None:
    report, plot = model_dir / "r.md", model_dir / "c.png"
    run = _tune(model_dir, "--validate", str(model_dir / "val.yaml"), "--report", str(report),
                "--plot", str(plot))
    assert run.status == 0, run.stderr
    text = report.read_text()
    assert "| objective | weight | before | after | validation before | validation after |" \
        in text
    assert f"## Validation: {model_dir / 'val.yaml'}" in text
    assert plot.stat().st_size > 0


@pytest.mark.parametrize(("extra", "message"), [
    (["--objective", "J=1,tme=2"], "unknown term 'tme' (terms: J, time, clearance, "
     "smoothness, match); did you mean 'time'?"),
    (["--objective", "J=-1"], "'J=-1': give TERM=WEIGHT"),
    (["--select-on", "validate"], "--select-on validate needs --validate SCENARIOS.yaml"),
    (["--clearance-margin", "30"], "--clearance-margin needs the clearance term"),
])
def test_bad_objective_options(model_dir: Path, extra: list[str], message: str) -> None:
    run = _tune(model_dir, *extra, "--report", str(model_dir / "r.json"))
    assert run.status == 2 and message in run.stderr, run.stderr
    assert "Traceback" not in run.stderr and not (model_dir / "r.json").exists()


def test_scenario_options_refused_with_data(model_dir: Path) -> None:
    run = run_cli(["tune", str(model_dir / "target_flc.fz"), "--data", str(model_dir / "x.csv"),
                   "--objective", "J=1", "--report", str(model_dir / "r.json")])
    assert (run.status, run.stderr) == (
        2, "fuzzydsl: error: --objective applies to tuning on scenarios, not to --data\n")


def test_objective_option_equals_the_settings_file(model_dir: Path) -> None:
    settings = model_dir / "cost.yaml"
    settings.write_text("objective:\n  J: 1\n  time: 4\n  clearance: {weight: 2, margin: 30}\n")
    a = _tune(model_dir, "--settings", str(settings), "--report", str(model_dir / "a.json"))
    b = _tune(model_dir, "--objective", "J=1,time=4,clearance=2", "--clearance-margin", "30",
              "--report", str(model_dir / "b.json"))
    assert a.status == b.status == 0, a.stderr + b.stderr
    ra, rb = (json.loads((model_dir / n).read_text()) for n in ("a.json", "b.json"))
    assert ra["objective"] == rb["objective"] and ra["terms"] == rb["terms"]
    assert ra["objective"]["clearance"] == {"weight": 2.0, "margin": 30.0}


def test_resume_with_another_objective_is_refused(model_dir: Path) -> None:
    ck = model_dir / "ga.json"
    assert _tune(model_dir, "--checkpoint", str(ck)).status == 0
    run = _tune(model_dir, "--resume", str(ck), "--objective", "J=1,time=1",
                "--report", str(model_dir / "r.json"))
    assert run.status == 2 and "objective" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def test_match_values_name_training_scenarios_and_validation_adds_nothing(model_dir: Path
                                                                          ) -> None:
    settings = model_dir / "m.yaml"
    settings.write_text("objective:\n  J: 1\n  match: {weight: 100, values: {left: 300}}\n")
    report = model_dir / "r.json"
    run = _tune(model_dir, "--settings", str(settings), "--validate",
                str(model_dir / "val.yaml"), "--report", str(report))
    assert run.status == 0, run.stderr
    data = json.loads(report.read_text())
    j_left = next(r["J_after"] for r in data["scenarios"] if r["name"] == "left")
    match = {r["term"]: r for r in data["terms"]}["match"]
    assert match["after"] == pytest.approx(((j_left - 300) / 300) ** 2, rel=1e-12)
    assert {r["term"]: r for r in data["validate"]["terms"]}["match"]["after"] == 0.0


@pytest.mark.parametrize(("text", "message"), [
    ("objective: {match: {paper: after}}\n", "objective match: no scenario of "),
    ("objective: {match: {values: {lefft: 300}}}\n",
     "objective match: no scenario named 'lefft' (did you mean 'left'?) in "),
])
def test_match_without_a_value_is_refused(model_dir: Path, text: str, message: str) -> None:
    settings = model_dir / "m.yaml"
    settings.write_text(text)
    run = _tune(model_dir, "--settings", str(settings), "--report", str(model_dir / "r.json"))
    assert run.status == 2 and message in run.stderr, run.stderr
    assert "Traceback" not in run.stderr
