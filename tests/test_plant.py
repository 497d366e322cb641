"""User plants (docs/plants.md): the robot through the protocol is the built-in simulator to
the bit, the tank example tunes, and a bad plant is one line and exit 2."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

import fuzzydsl
from fuzzydsl.sim.khepera_plant import khepera_plant, sim_result
from fuzzydsl.sim.plant import read_plant_scenarios
from fuzzydsl.sim.plant_runner import run_on_plant
from fuzzydsl.sim.runner import run_scenarios
from fuzzydsl.sim.scenarios import load_scenarios
from tests.conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
TANK = ROOT / "models" / "examples" / "tank"

# Short episodes that end every way: a near target reached, an obstacle hit head-on, a far
# target still ahead at t_max, and an obstacle beside the way (sensed, not hit).
ROBOT_SCENARIOS = """
defaults: {obstacle_radius: 15, t_max: 1.5, dt: 0.01}
scenarios:
  - {name: near, start: [0, 0], heading: 0, target: [60, 20]}
  - {name: wall, start: [0, 0], heading: 0, target: [300, 0], obstacles: [[70, 0]]}
  - {name: far, start: [0, 0], heading: pi/2, target: [900, 900]}
  - {name: beside, start: [0, 0], heading: 0, target: [150, 60], obstacles: [[80, 80]]}
"""

ROBOT_PLANT_MODULE = """
import fuzzydsl
from fuzzydsl.sim.khepera_plant import khepera_plant

robot = khepera_plant(fuzzydsl.compile(fuzzydsl.load({model!r})))
"""


@pytest.fixture()
def robot_dir(tmp_path: Path) -> Path:
    """The flat robot model with its imports, the short scenarios, the robot as a plant."""
    for name in ("khepera_flat.fz", "target_flc.fz"):
        shutil.copy(ROOT / "models" / name, tmp_path / name)
    shutil.copytree(ROOT / "models" / "rules", tmp_path / "rules")
    (tmp_path / "scen.yaml").write_text(ROBOT_SCENARIOS)
    (tmp_path / "robot_plant.py").write_text(
        ROBOT_PLANT_MODULE.format(model=str(tmp_path / "khepera_flat.fz")))
    return tmp_path


def test_the_robot_through_the_protocol_is_the_built_in_simulator_to_the_bit(
        robot_dir: Path) -> None:
    model = fuzzydsl.load(robot_dir / "khepera_flat.fz")
    compiled = fuzzydsl.compile(model)
    rng = np.random.default_rng(3)
    slots = np.vstack([model.slots.values,
                       rng.uniform(model.slots.lower, model.slots.upper,
                                   (2, len(model.slots.values)))])
    path = robot_dir / "scen.yaml"
    built_in = run_scenarios(compiled, load_scenarios(path), slots=slots)
    through = sim_result(run_on_plant(compiled, khepera_plant(compiled),
                                      read_plant_scenarios(path), slots=slots))
    # Every way of ending is among the runs, so each stop path is compared.
    assert built_in.reached.any() and built_in.collided.any() and built_in.timed_out.any()
    for name in ("reached", "collided", "timed_out", "J", "time", "min_clearance",
                 "wheel_change"):
        np.testing.assert_array_equal(getattr(through, name), getattr(built_in, name),
                                      err_msg=name)
    assert built_in.trajectories is not None and through.trajectories is not None
    for name in ("t", "x", "y", "alpha"):
        np.testing.assert_array_equal(getattr(through.trajectories, name),
                                      getattr(built_in.trajectories, name), err_msg=name)


def test_tune_with_the_robot_as_plant_equals_tune_on_the_robot(robot_dir: Path) -> None:
    common = ["--scenarios", str(robot_dir / "scen.yaml"), "--generations", "1",
              "--population", "4", "--seed", "7", "--slots", "VR[S,*", "VL[S,*", "--force"]
    built_in = run_cli(["tune", str(robot_dir / "khepera_flat.fz"), *common, "--backend",
                        "numpy", "--report", str(robot_dir / "a.json")])
    plant = run_cli(["tune", str(robot_dir / "khepera_flat.fz"), *common, "--plant",
                     f"{robot_dir / 'robot_plant.py'}:robot", "--report",
                     str(robot_dir / "b.json")])
    assert built_in.status == 0, built_in.stderr
    assert plant.status == 0, plant.stderr
    a = json.loads((robot_dir / "a.json").read_text())
    b = json.loads((robot_dir / "b.json").read_text())
    assert a["best_fitness"] == b["best_cost"]
    assert [(h["best"], h["mean"]) for h in a["history"]] == \
        [(h["best"], h["mean"]) for h in b["history"]]
    assert [(r["J_before"], r["J_after"]) for r in a["scenarios"]] == \
        [(r["cost_before"], r["cost_after"]) for r in b["rows"]]


def _tank_cost(level: float, setpoint: float, table: fuzzydsl.CompiledModel, dt: float,
               t_max: float) -> float:
    """The tank of tank_plant.py, one episode, written out step by step."""
    area, outflow = 1.0, 0.3
    ctrl = table.controller("level")
    rate, cost = 0.0, 0.0
    for _ in range(round(t_max / dt)):
        e = min(max(setpoint - level, -2.0), 2.0)
        r = min(max(rate, -0.2), 0.2)
        q = max(float(ctrl.evaluate_array(np.array([[e, r]]))[0, 0]), 0.0)
        rate = (q - outflow * level ** 0.5) / area
        level = max(level + rate * dt, 0.0)
        cost += (setpoint - level) ** 2 * dt
    return cost


def test_the_tank_plant_costs_what_a_step_by_step_loop_gives() -> None:
    from fuzzydsl.sim.plant_loader import load_plant

    compiled = fuzzydsl.compile(fuzzydsl.load(TANK / "tank.fz"))
    episodes = read_plant_scenarios(TANK / "scenarios.yaml")
    run = run_on_plant(compiled, load_plant(f"{TANK / 'tank_plant.py'}:plant"), episodes)
    assert episodes.dt is not None and episodes.t_max is not None
    expected = [_tank_cost(float(s["level"]), float(s["setpoint"]), compiled, episodes.dt,
                           episodes.t_max) for s in episodes.rows]
    np.testing.assert_allclose(run.cost[0], expected, rtol=1e-9)
    assert not run.failed.any() and run.done.all()  # a regulator that held out succeeded


def test_the_tank_example_tunes_and_improves_its_cost(tmp_path: Path) -> None:
    argv = ["tune", str(TANK / "tank.fz"), "--plant", f"{TANK / 'tank_plant.py'}:plant",
            "--scenarios", str(TANK / "scenarios.yaml"), "--generations", "3", "--seed", "1",
            "-o", str(tmp_path / "tuned.fz")]
    first = run_cli([*argv, "--report", str(tmp_path / "r1.json")])
    assert first.status == 0, first.stderr
    again = run_cli([*argv, "--force", "--report", str(tmp_path / "r2.json")])
    r1 = json.loads((tmp_path / "r1.json").read_text())
    r2 = json.loads((tmp_path / "r2.json").read_text())
    assert r1["history"] == r2["history"]  # seeded: the same run twice
    before = sum(r["cost_before"] for r in r1["rows"])
    after = sum(r["cost_after"] for r in r1["rows"])
    assert after < 0.8 * before
    # The written model costs what the report says, re-run from its file.
    tuned = fuzzydsl.compile(fuzzydsl.load(tmp_path / "tuned.fz"))
    from fuzzydsl.sim.plant_loader import load_plant

    rerun = run_on_plant(tuned, load_plant(f"{TANK / 'tank_plant.py'}:plant"),
                         read_plant_scenarios(TANK / "scenarios.yaml"))
    # To rounding: the model's own values take the evaluator's path without slot rows.
    np.testing.assert_allclose(rerun.cost[0], [r["cost_after"] for r in r1["rows"]],
                               rtol=1e-12)
    assert again.status == 0




def test_a_plant_tune_that_breaks_an_expectation_writes_nothing(tmp_path: Path) -> None:
    """As `tune` on scenarios: the tuned model is checked against its source's `expect`
    statements before it is written. The point holds for the untuned model (q = 0.590535 at
    e = 0.5, rate = 0, read off `explain`) and no 3-generation tune keeps it to 1e-9."""
    (tmp_path / "tank.fz").write_text((TANK / "tank.fz").read_text()
                                      + "\nexpect level(e = 0.5, rate = 0) -> q = 0.590535 "
                                        "within 1e-6\n")
    argv = ["tune", str(tmp_path / "tank.fz"), "--plant", f"{TANK / 'tank_plant.py'}:plant",
            "--scenarios", str(TANK / "scenarios.yaml"), "--generations", "3", "--seed", "1",
            "-o", str(tmp_path / "tuned.fz")]
    refused = run_cli(argv)
    assert refused.status == 1, refused.stderr
    assert "nothing written (--ignore-expectations writes it anyway)" in refused.stderr
    assert not (tmp_path / "tuned.fz").exists()
    forced = run_cli([*argv, "--ignore-expectations"])
    assert forced.status == 0, forced.stderr
    assert (tmp_path / "tuned.fz").is_file()


def _write_plants(folder: Path) -> None:
    tank = (TANK / "tank_plant.py").read_text()
    (folder / "good.py").write_text(tank)
    (folder / "raising.py").write_text(tank.replace(
        "        q = np.clip(", "        if state['cost'][0] > 0.5:\n"
        "            raise ValueError('valve stuck')\n        q = np.clip("))
    (folder / "no_step.py").write_text(tank.replace("def step(", "def stride("))
    (folder / "broken_import.py").write_text("import no_such_module_here\n")
    (folder / "exiting.py").write_text("import sys\nsys.exit(3)\n")
    (folder / "exit_step.py").write_text(tank.replace(
        "        q = np.clip(", "        raise SystemExit(3)\n        q = np.clip("))


@pytest.mark.parametrize(("spec", "expected"), [
    ("nothing.py:plant", "fuzzydsl: error: no plant module 'nothing.py'"),
    ("no_such_package_xyz:plant", "fuzzydsl: error: no plant module 'no_such_package_xyz'"),
    ("good.py:plants", "fuzzydsl: error: plant module 'good.py' has no 'plants'"),
    ("good.py", "fuzzydsl: error: --plant 'good.py': give MODULE:NAME"),
    ("no_step.py:plant", "fuzzydsl: error: 'no_step.py:plant' is not a plant: it has no "
                         "method 'step' (see docs/plants.md)"),
    ("good.py:np", "fuzzydsl: error: 'good.py:np' is not a plant: it has no attribute 'name'"),
    ("broken_import.py:plant", "fuzzydsl: error: plant module 'broken_import.py' raised "
                               "ModuleNotFoundError on import"),
    ("raising.py:plant", "fuzzydsl: error: plant 'tank' raised ValueError in step at step "),
    # sys.exit() in a plant once ended fuzzydsl with the plant's status, and no message.
    ("exiting.py:plant", "fuzzydsl: error: plant module 'exiting.py' raised SystemExit on "
                         "import: 3"),
    ("exit_step.py:plant", "fuzzydsl: error: plant 'tank' raised SystemExit in step at step "),
])
def test_a_bad_plant_is_one_line_and_exit_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            spec: str, expected: str) -> None:
    _write_plants(tmp_path)
    monkeypatch.chdir(tmp_path)
    run = run_cli(["tune", str(TANK / "tank.fz"), "--plant", spec, "--scenarios",
                   str(TANK / "scenarios.yaml"), "--generations", "1", "-o", "out.fz"])
    assert run.status == 2
    lines = [line for line in run.stderr.splitlines() if not line.startswith("tuning ")]
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith(expected), lines[0]
    assert "Traceback" not in run.stderr


def test_a_settings_file_imports_plants_from_the_model_folder_only(tmp_path: Path) -> None:
    model_dir = tmp_path / "model"
    shutil.copytree(TANK, model_dir)
    (tmp_path / "outside.py").write_text((TANK / "tank_plant.py").read_text())
    settings = model_dir / "settings.yaml"
    base = ["tune", str(model_dir / "tank.fz"), "--scenarios", str(model_dir / "scenarios.yaml"),
            "--generations", "1", "--population", "2", "--settings", str(settings)]
    settings.write_text("plant: ../outside.py:plant\n")
    run = run_cli([*base, "-o", str(tmp_path / "a.fz")])
    assert run.status == 2
    assert run.stderr.strip().splitlines() == [
        f"fuzzydsl: error: {settings}: plant '../outside.py:plant': ../outside.py lies outside "
        f"the model's folder '{model_dir}'; a settings file imports plants from there only"]
    # Inside the folder, relative to it (not to the working folder), it is found.
    settings.write_text("plant: tank_plant.py:plant\n")
    run = run_cli([*base, "-o", str(tmp_path / "b.fz")])
    assert run.status == 0, run.stderr
    assert "with plant 'tank'" in run.stderr


def test_a_plant_needs_scenarios_and_does_not_go_with_data(tmp_path: Path) -> None:
    spec = f"{TANK / 'tank_plant.py'}:plant"
    run = run_cli(["tune", str(TANK / "tank.fz"), "--plant", spec, "-o", str(tmp_path / "a")])
    assert (run.status, run.stderr.strip()) == (2, "fuzzydsl: error: plant 'tank' needs "
                                                   "--scenarios FILE: the episodes' starting "
                                                   "conditions (see docs/plants.md)")
    data = tmp_path / "d.csv"
    data.write_text("e,rate,q\n0,0,0.4\n")
    run = run_cli(["tune", str(TANK / "tank.fz"), "--plant", spec, "--data", str(data),
                   "-o", str(tmp_path / "b.fz")])
    assert (run.status, run.stderr.strip()) == (
        2, "fuzzydsl: error: --plant applies to tuning on scenarios, not to --data")


def test_a_plant_that_observes_other_inputs_is_refused(tmp_path: Path) -> None:
    (tmp_path / "p.py").write_text((TANK / "tank_plant.py").read_text().replace(
        'inputs = ("e", "rate")', 'inputs = ("e", "level_rate")'))
    run = run_cli(["tune", str(TANK / "tank.fz"), "--plant", f"{tmp_path / 'p.py'}:plant",
                   "--scenarios", str(TANK / "scenarios.yaml"), "-o", str(tmp_path / "a.fz")])
    assert run.status == 2
    assert run.stderr.strip().splitlines()[-1] == (
        "fuzzydsl: error: plant 'tank' observes e, level_rate; 'level' also needs input rate")


def test_plant_scenario_errors_are_positioned(tmp_path: Path) -> None:
    bad = tmp_path / "s.yaml"
    bad.write_text(textwrap.dedent("""\
        scenarios:
          - {name: a, level: 1}
          - {level: 2}
        """))
    with pytest.raises(fuzzydsl.FuzzyDslError) as err:
        read_plant_scenarios(bad)
    (diag,) = err.value.diagnostics
    assert diag.message == "scenario 2 must be a mapping with a 'name'"
    assert diag.span is not None and diag.span.line == 3


def test_run_with_the_robot_as_plant_prints_the_built_in_J(robot_dir: Path) -> None:
    common = [str(robot_dir / "khepera_flat.fz"), "--scenarios", str(robot_dir / "scen.yaml"),
              "--json"]
    built_in = run_cli(["run", *common, "--backend", "numpy"])
    plant = run_cli(["run", *common, "--plant", f"{robot_dir / 'robot_plant.py'}:robot"])
    assert built_in.status == 0 and plant.status == 0, plant.stderr
    a, b = json.loads(built_in.stdout)["scenarios"], json.loads(plant.stdout)["scenarios"]
    assert [r["J"] for r in a] == [r["cost"] for r in b]
    word = {(True, False): "ok", (False, True): "failed", (False, False): "missed"}
    assert [word[(r["reached"] and not r["collided"], r["collided"])] for r in a] == \
        [r["outcome"] for r in b]
