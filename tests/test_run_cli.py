"""`fuzzydsl run` end to end: the bundled models on the bundled scenarios."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from fuzzydsl.cli.main import main
from fuzzydsl.sim.scenarios import load_scenarios

MODELS = Path(__file__).resolve().parents[1] / "models"
PAPER = MODELS / "scenarios" / "paper.yaml"


def _run_json(capsys: pytest.CaptureFixture[str], *args: str) -> list[dict[str, object]]:
    assert main(["run", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)["scenarios"]  # type: ignore[no-any-return]


def test_untuned_hierarchy_succeeds_on_every_paper_scenario(
        capsys: pytest.CaptureFixture[str]) -> None:
    rows = _run_json(capsys, str(MODELS / "khepera_hierarchy.fz"))
    assert [r["name"] for r in rows] == ["ix-1", "ix-2", "ix-3", "x-1", "x-2", "x-3", "x-4"]
    for r in rows:
        assert r["reached"] and not r["collided"], r
        assert {"name", "reached", "collided", "J", "time", "min_clearance"} <= set(r)
        # A path is at least the straight line from start to target minus the tolerance.
        assert r["J"] > 300.0
        assert r["min_clearance"] > 0.0
        assert r["paper_J_before"] is not None


def test_target_controller_reaches_every_free_space_target(
        capsys: pytest.CaptureFixture[str]) -> None:
    rows = _run_json(capsys, str(MODELS / "target_flc.fz"), "--scenarios",
                     str(MODELS / "scenarios" / "free_space.yaml"))
    assert rows and all(r["reached"] and not r["collided"] for r in rows)
    assert all(r["min_clearance"] is None for r in rows)  # no obstacles, no clearance


def test_plot_and_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "paths.png"
    assert main(["run", str(MODELS / "target_flc.fz"), "--scenarios",
                 str(MODELS / "scenarios" / "free_space.yaml"), "--plot", str(out)]) == 0
    table = capsys.readouterr().out
    assert "reached their target without collision" in table
    assert out.read_bytes().startswith(b"\x89PNG")


def test_malformed_scenarios_exit_2_with_position(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenarios:\n  - name: a\n    target: [1, 2\n")
    assert main(["run", str(MODELS / "target_flc.fz"), "--scenarios", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:4:1: error: YAML syntax error" in err or f"{bad}:" in err
    assert "Traceback" not in err


def test_a_model_that_cannot_drive_the_robot(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    m = tmp_path / "m.fz"
    m.write_text("input x [0, 1] { a b = gauss_partition() }\noutput y [0, 1]\n"
                 "controller c(x) -> (y) { default 0 rules { if x is a then y = 1 } }\n")
    assert main(["run", str(m), "--scenarios", str(MODELS / "scenarios" / "free_space.yaml")]
                ) == 2
    assert "cannot drive the robot" in capsys.readouterr().err


# -- model variants run as their sources do (bundled scenarios searched up the tree) -----

VARIANT = MODELS / "variants" / "table4_fixed"


def test_copies_in_subfolders_find_the_bundled_scenarios() -> None:
    from fuzzydsl.cli.run import default_scenarios

    paper = MODELS / "scenarios" / "paper.yaml"
    for model in ("khepera_hierarchy.fz", "variants/tuned/khepera_hierarchy.fz",
                  "variants/table4_fixed/khepera_hierarchy.fz"):
        assert default_scenarios(str(MODELS / model)) == paper


def test_scenario_search_stops_at_the_project_root(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from fuzzydsl.cli.run import default_scenarios

    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "paper.yaml").write_text("scenarios: []\n")
    project = tmp_path / "project"
    (project / "a" / "b").mkdir(parents=True)
    (project / "pyproject.toml").write_text("")
    model = project / "a" / "b" / "m.fz"
    model.write_bytes((MODELS / "target_flc.fz").read_bytes())
    (model.parent / "rules").mkdir()
    (model.parent / "rules" / "velocity.fz").write_bytes(
        (MODELS / "rules" / "velocity.fz").read_bytes())
    assert default_scenarios(str(model)) is None  # tmp_path/scenarios lies above the root
    assert main(["run", str(model)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"fuzzydsl: error: no --scenarios given and no bundled scenarios/paper.yaml in "
        f"'{project / 'a' / 'b'}' or a parent folder up to '{project}'"]
    (project / "scenarios").mkdir()
    (project / "scenarios" / "paper.yaml").write_text("scenarios:\n  - {name: a, target: [1, 0]}\n")
    assert default_scenarios(str(model)) == project / "scenarios" / "paper.yaml"


def test_the_table_iv_variant_is_the_hierarchy_with_only_the_corrected_table() -> None:
    # Imports stay inside the root file's folder, so the variant is a copy: kept honest here.
    copies = sorted(p.relative_to(VARIANT) for p in VARIANT.rglob("*.fz"))
    assert [str(p) for p in copies] == [
        "khepera_hierarchy.fz", "rules/collision.fz", "rules/indices.fz", "rules/obstacle.fz",
        "rules/velocity.fz", "target_flc.fz"]
    for rel in copies:
        source = (MODELS / "variants" / "table4_fixed.fz" if str(rel) == "rules/indices.fz"
                  else MODELS / rel)
        assert (VARIANT / rel).read_bytes() == source.read_bytes(), rel


def test_the_table_iv_and_tuned_variants_run(capsys: pytest.CaptureFixture[str]) -> None:
    names = ["ix-1", "ix-2", "ix-3", "x-1", "x-2", "x-3", "x-4"]
    for model in (VARIANT / "khepera_hierarchy.fz",
                  MODELS / "variants" / "tuned" / "khepera_hierarchy.fz"):
        rows = _run_json(capsys, str(model), "--backend", "numpy")
        assert [r["name"] for r in rows] == names
        assert all(r["reached"] and not r["collided"] for r in rows)



def test_json_and_table_carry_the_shortest_path_and_the_ratio(
        capsys: pytest.CaptureFixture[str]) -> None:
    rows: list[dict[str, Any]] = _run_json(capsys, str(MODELS / "khepera_hierarchy.fz"),
                                           "--backend", "numpy")
    by_name = {r["name"]: r for r in rows}
    # ix-2: the obstacle mid-diagonal; two tangents of sqrt(d^2 - R^2) and an arc between
    # (tests/test_shortest_path.py solves it by hand), d = |(150, 150)|, R = 15 + 35.
    d, big_r = math.hypot(150, 150), 50.0
    ix2 = 2 * math.sqrt(d * d - big_r**2) + big_r * (math.pi - 2 * math.acos(big_r / d))
    assert math.isclose(by_name["ix-2"]["J_shortest"], ix2, rel_tol=1e-12)
    targets = {s.name: s.target for s in load_scenarios(PAPER).scenarios}
    for r in rows:
        assert math.isclose(r["J_ratio"], r["J"] / r["J_shortest"], rel_tol=1e-12)
        assert r["J_shortest"] >= math.hypot(*targets[r["name"]])  # all start at the origin
    assert main(["run", str(MODELS / "khepera_hierarchy.fz"), "--backend", "numpy"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[4:9] == ["(mm)", "shortest", "J/short", "time", "(s)"]
    assert table[3].split()[4:6] == [f"{ix2:.2f}", f"{by_name['ix-2']['J'] / ix2:.3f}"]


def test_a_failed_run_has_no_ratio(capsys: pytest.CaptureFixture[str]) -> None:
    rows: list[dict[str, Any]] = _run_json(capsys, str(MODELS / "khepera_flat.fz"),
                                           "--backend", "numpy")
    assert rows and all(not (r["reached"] and not r["collided"]) for r in rows)
    assert all(r["J_ratio"] is None and r["J_shortest"] is not None for r in rows)
