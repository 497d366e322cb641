"""`diff --behaviour` and same-notation detection: a model against itself changes nothing;
one changed cell changes the outputs around that cell's Gaussian centres (computed here from
the partition's definition, docs/language.md); two notations of one curve are no change."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

import fuzzydsl
from fuzzydsl.review.behaviour_diff import behaviour_diff
from fuzzydsl.review.diff import diff_models

TARGET = ROOT / "models" / "target_flc.fz"


@pytest.fixture(scope="module")
def one_cell(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the models with Table I's cell (d = M, phi = Z) raised from M to VL."""
    root = tmp_path_factory.mktemp("models")
    shutil.copytree(ROOT / "models", root, dirs_exist_ok=True)
    rules = root / "rules" / "velocity.fz"
    text = rules.read_text()
    row = "  M       | L   M   S   M   L   VL  VL"
    assert text.count(row) == 1
    rules.write_text(text.replace(row, "  M       | L   M   S   VL  L   VL  VL"))
    return root / "target_flc.fz"


def _compiled(path: Path) -> fuzzydsl.CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(path))


def _partition_weight(x: float, lo: float, hi: float, n: int, k: int) -> float:
    """Term k's share of the total membership at x: n Gaussians evenly spaced over [lo, hi],
    neighbours crossing at 0.5 (eq. 5: exp(-((x - c) / s)^2), so s = (h / 2) / sqrt(ln 2))."""
    h = (hi - lo) / (n - 1)
    s = (h / 2) / math.sqrt(math.log(2))
    mu = [math.exp(-(((x - (lo + i * h)) / s) ** 2)) for i in range(n)]
    return mu[k] / sum(mu)


def test_a_model_against_itself_changes_nothing() -> None:
    c = _compiled(TARGET)
    d = behaviour_diff(c, c)
    assert d.same and [x.outputs for x in d.declarations] == [[]]
    run = run_cli(["diff", str(TARGET), str(TARGET), "--behaviour"])
    assert run.status == 0
    assert run.stdout.splitlines()[-1] == "  controller target: same on 2936 points"


def test_one_cell_changes_the_region_of_its_centres(one_cell: Path) -> None:
    d = behaviour_diff(_compiled(TARGET), _compiled(one_cell))
    (decl,) = d.declarations
    (vr,) = decl.outputs  # VL reads Table II, untouched
    assert vr.output == "VR"
    # The cell's centres: d = M (the third of five over [0, 700]) = 350, phi = Z = 0.
    d_step, phi_step = 700 / 43, math.pi / 43  # the sample's grid spacing
    assert abs(vr.point["d"] - 350) < d_step and abs(vr.point["phi"]) < phi_step
    # The cell moved from M = 40 to VL = 80: the output moves by 40 times the cell's weight.
    peak = 40 * _partition_weight(350, 0, 700, 5, 2) * _partition_weight(
        0, -math.pi / 2, math.pi / 2, 7, 3)
    assert 0.97 * peak <= vr.largest <= peak + 1e-9
    assert vr.new - vr.old == pytest.approx(vr.largest)
    # Far from the cell the change vanishes: at the corners it is below 1e-6 of the peak.
    corner = 40 * _partition_weight(0, 0, 700, 5, 2) * _partition_weight(
        math.pi / 2, -math.pi / 2, math.pi / 2, 7, 3)
    assert corner < 1e-6 * peak
    assert not d.same and 0 < vr.share <= 1


def test_behaviour_in_every_format_and_the_heat_map(one_cell: Path, tmp_path: Path) -> None:
    old, new = str(TARGET), str(one_cell)
    text = run_cli(["diff", old, new, "--behaviour"])
    assert text.status == 1
    assert "  controller target VR: largest change " in text.stdout
    doc = json.loads(run_cli(["diff", old, new, "--behaviour", "--format", "json"]).stdout)
    (decl,) = doc["behaviour"]["declarations"]
    assert [o["output"] for o in decl["outputs"]] == ["VR"]
    assert doc["changes"][0]["path"] == ["table", "VR", "cell", "M", "Z"]
    md = run_cli(["diff", old, new, "--behaviour", "--format", "markdown"]).stdout
    assert "| controller `target` | `VR` |" in md
    png = tmp_path / "change.png"
    assert run_cli(["diff", old, new, "--behaviour", "--plot", str(png)]).status == 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = run_cli(["diff", old, new, "--behaviour", "--plot", str(png)])
    assert again.status == 2 and "--force" in again.stderr
    lone = run_cli(["diff", old, new, "--plot", str(tmp_path / "x.png")])
    assert lone.status == 2 and lone.stderr == "fuzzydsl: error: --plot needs --behaviour\n"


def test_scenarios_side_by_side(one_cell: Path, tmp_path: Path) -> None:
    trips = tmp_path / "trips.yaml"
    trips.write_text("scenarios:\n  - {name: ahead, start: [0, 0], heading: 0, "
                     "target: [300, 0]}\n")
    run = run_cli(["diff", str(TARGET), str(one_cell), "--behaviour", "--scenarios",
                   str(trips), "--format", "json"])
    (row,) = json.loads(run.stdout)["behaviour"]["scenarios"]
    assert row["name"] == "ahead" and row["reached"] == [True, True]
    # Straight ahead, phi = 0: the changed cell (d = M, phi = Z) speeds up the right wheel.
    assert row["J"][0] != row["J"][1]


MODEL = """input x [-500, 500] {{
  {terms}
}}
output y [0, 100]
consts level {{
  {consts}
}}
table T(x) : level {{
  x \\ y | {labels}
  y     | {cells}
}}
controller k(x) -> (y) {{
  default 0
  y = table T
}}
"""


def _model(tmp_path: Path, name: str, terms: str, consts: str, labels: str, cells: str
           ) -> fuzzydsl.LoadedModel:
    path = tmp_path / name
    path.write_text(MODEL.format(terms=terms, consts=consts, labels=labels, cells=cells))
    return fuzzydsl.load(path)


def test_two_notations_of_one_curve_are_no_change(tmp_path: Path) -> None:
    # The FLL round trip: gauss(a, s) comes back as gauss_sd(a, s / sqrt(2)), rounded.
    a = _model(tmp_path, "a.fz", "N = gauss(-250, 150.14)\n  P = gauss(250, 150.14)",
               "LOW = 10\n  HIGH = 90", "N P", "LOW HIGH")
    b = _model(tmp_path, "b.fz", "N = gauss_sd(-250, 106.165)\n  P = gauss(250, 150.14)",
               "LOW = 10\n  HIGH = 90", "N P", "LOW HIGH")
    d = diff_models(a.ir, b.ir)
    assert d.same
    (note,) = d.notations
    assert (note.path, note.old, note.new) == (("variable", "x", "term", "N"),
                                                "gauss(-250, 150.14)", "gauss_sd(-250, 106.165)")
    run = run_cli(["diff", str(tmp_path / "a.fz"), str(tmp_path / "b.fz")])
    assert run.status == 0
    assert run.stdout.splitlines() == [
        "no semantic change",
        "= variable x term N: gauss(-250, 150.14) and gauss_sd(-250, 106.165): same behaviour, "
        "different notation"]
    # A different width is a change, not a notation.
    c = _model(tmp_path, "c.fz", "N = gauss_sd(-250, 107)\n  P = gauss(250, 150.14)",
               "LOW = 10\n  HIGH = 90", "N P", "LOW HIGH")
    assert not diff_models(a.ir, c.ir).same


def test_a_partition_and_its_terms_written_out_are_no_change(tmp_path: Path) -> None:
    a = _model(tmp_path, "a.fz", "N P = tri_partition()", "LOW = 10\n  HIGH = 90", "N P",
               "LOW HIGH")
    # Two triangles over [-500, 500] that cross at 0.5: peaks at the ends, feet one
    # spacing (1000) beyond them.
    b = _model(tmp_path, "b.fz", "N = tri(-1500, -500, 500)\n  P = tri(-500, 500, 1500)",
               "LOW = 10\n  HIGH = 90", "N P", "LOW HIGH")
    d = diff_models(a.ir, b.ir)
    assert d.same, d.changes
    assert [n.path[-1] for n in d.notations] == ["N", "P"]
    assert d.notations[0].old.endswith("(from tri_partition())")


def test_a_renamed_constant_with_its_value_is_no_change(tmp_path: Path) -> None:
    a = _model(tmp_path, "a.fz", "N P = tri_partition()", "LOW = 10\n  HIGH = 90", "N P",
               "LOW HIGH")
    b = _model(tmp_path, "b.fz", "N P = tri_partition()", "SLOW = 10\n  HIGH = 90", "N P",
               "SLOW HIGH")
    d = diff_models(a.ir, b.ir)
    assert d.same
    (note,) = d.notations
    assert (note.path, note.old, note.new) == (("consts", "level", "LOW"), "LOW = 10",
                                                "SLOW = 10")
    # Renamed and revalued: a change.
    c = _model(tmp_path, "c.fz", "N P = tri_partition()", "SLOW = 11\n  HIGH = 90", "N P",
               "SLOW HIGH")
    assert not diff_models(a.ir, c.ir).same
    assert np.isclose(behaviour_diff(fuzzydsl.compile(a), fuzzydsl.compile(c))
                      .declarations[0].outputs[0].largest, 1.0)
