"""diff: golden outputs for known variants, records, exit codes, formatting-only changes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzydsl import api
from fuzzydsl.cli.main import main
from fuzzydsl.review.diff import (
    NO_CHANGE,
    Change,
    diff_models,
    render_json,
    render_markdown,
    render_text,
)
from fuzzydsl.review.fmt import format_text

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).parent / "fixtures" / "diff"
INDICES = "models/rules/indices.fz"
FIXED = "models/variants/table4_fixed.fz"
BASE = "tests/fixtures/diff/base.fz"
CHANGED = "tests/fixtures/diff/changed.fz"
EXT = {"text": "txt", "markdown": "md", "json": "json"}


@pytest.fixture(autouse=True)
def _at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    # Paths in the output are shown relative to the working folder, as users type them.
    monkeypatch.chdir(ROOT)


@pytest.mark.parametrize("fmt", ["text", "markdown", "json"])
@pytest.mark.parametrize(("old", "new", "golden"), [
    (INDICES, FIXED, "table4_fixed"),
    (BASE, CHANGED, "base_changed"),
])
def test_golden_output(old: str, new: str, golden: str, fmt: str,
                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["diff", old, new, "--format", fmt]) == 1
    expected = (FIXTURES / f"{golden}.{EXT[fmt]}").read_text()
    assert capsys.readouterr().out == expected


def test_table4_fix_is_exactly_one_cell() -> None:
    d = diff_models(api.load(INDICES).ir, api.load(FIXED).ir)
    # I_left's axes are (I1, I2, I3): group M is I1, sub-column L is I2, row Z is I3.
    assert d.changes == [Change("change", ("table", "I_left", "cell", "M", "L", "Z"), "0", "2",
                                f"{INDICES}:11", f"{FIXED}:16")]
    assert list(d.grids) == ["I_left"]


def test_the_fixed_cell_is_the_printed_zero() -> None:
    old = api.load(INDICES).ir.tables["I_left"]
    cell = next(c for c in old.cells if c.key == ("M", "L", "Z"))
    assert cell.value is not None and cell.value.value == 0.0


def test_records_of_many_kinds() -> None:
    d = diff_models(api.load(BASE).ir, api.load(CHANGED).ir)
    by_path = {c.path: c for c in d.changes}
    assert by_path[("consts", "speed", "S")].old == "20"
    assert by_path[("consts", "speed", "S")].new == "25"
    assert by_path[("consts", "speed", "M")].kind == "add"
    assert by_path[("variable", "a", "term", "L", "sigma")].new == "0.5"
    assert by_path[("table", "V", "cell", "F", "Z")].new == "F~"
    assert by_path[("controller", "fast")].kind == "add"
    assert by_path[("system", "car", "instance", "back")].new == "fast(dist)"
    rules = [c for c in d.changes if c.path == ("controller", "slow", "rule")]
    assert [c.kind for c in rules] == ["remove", "add"]
    assert rules[1].new == "if d is F or d is N then v = 30 weight 0.5"


def test_reverse_diff_swaps_old_and_new() -> None:
    a, b = api.load(BASE).ir, api.load(CHANGED).ir
    forward = {(c.path, c.old, c.new) for c in diff_models(a, b).changes if c.kind == "change"}
    backward = {(c.path, c.new, c.old) for c in diff_models(b, a).changes if c.kind == "change"}
    assert forward == backward


def test_same_model_is_no_change(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["diff", INDICES, INDICES]) == 0
    assert capsys.readouterr().out == NO_CHANGE + "\n"


def test_formatting_only_change_is_no_change() -> None:
    text = (ROOT / "models" / "khepera_hierarchy.fz").read_text()
    # Collapse every run of spaces and drop comments: the model means the same.
    squashed = "\n".join(" ".join(line.split("#")[0].split()) for line in text.splitlines())
    path = ROOT / "models" / "khepera_hierarchy.fz"
    a = api.load(path).ir
    b = api.load(path, text=squashed).ir
    c = api.load(path, text=format_text(text)).ir
    assert render_text(diff_models(a, b)) == NO_CHANGE + "\n"
    assert render_markdown(diff_models(a, c)) == NO_CHANGE + "\n"
    assert json.loads(render_json(diff_models(a, b)))["same"] is True


def test_reordered_declarations_are_no_change(tmp_path: Path) -> None:
    src = (FIXTURES / "base.fz").read_text()
    blocks = src.split("\n\n")
    drive = next(i for i, b in enumerate(blocks) if b.startswith("controller drive"))
    slow = next(i for i, b in enumerate(blocks) if b.startswith("controller slow"))
    # Swap the two controllers: declaration order carries no meaning.
    blocks[drive], blocks[slow] = blocks[slow], blocks[drive]
    (tmp_path / "a.fz").write_text(src)
    (tmp_path / "b.fz").write_text("\n\n".join(blocks))
    d = diff_models(api.load(tmp_path / "a.fz").ir, api.load(tmp_path / "b.fz").ir)
    assert d.same


def test_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.fz"
    bad.write_text("input x [0, 1 {\n}\n")
    assert main(["diff", INDICES, str(bad)]) == 2
    assert "error: unexpected" in capsys.readouterr().err
    assert main(["diff", INDICES, str(tmp_path / "missing.fz")]) == 2


TERMS = ("input d [0, 1] {\n  A B C = gauss_partition()\n}\n"
         "input p [0, 1] {\n  X Y = gauss_partition()\n}\n")


def test_transposed_and_reordered_table_is_no_change(tmp_path: Path) -> None:
    a, b = tmp_path / "a.fz", tmp_path / "b.fz"
    a.write_text(TERMS + "table T(d, p) {\n  d \\ p | X  Y\n"
                 "  A | 1  4\n  B | 2  5\n  C | 3  6\n}\n")
    b.write_text(TERMS + "table T(d, p) {\n  p \\ d | C  A  B\n  Y | 6  4  5\n  X | 3  1  2\n}\n")
    assert diff_models(api.load(a).ir, api.load(b).ir).same


def test_added_row_shows_added_cells(tmp_path: Path) -> None:
    a, b = tmp_path / "a.fz", tmp_path / "b.fz"
    a.write_text(TERMS + "table T(d, p) {\n  d \\ p | X  Y\n  A | 1  4\n  B | 2  5\n}\n")
    b.write_text(TERMS + "table T(d, p) {\n  d \\ p | X  Y\n"
                 "  A | 1  4\n  B | 2  5\n  C | 3  .\n}\n")
    d = diff_models(api.load(a).ir, api.load(b).ir)
    text = render_text(d)
    assert "~ table T: labels d: A B -> A B C" in text
    assert "  C     | +3  +." in text
    assert [c.kind for c in d.changes if c.path[2:3] == ("cell",)] == ["add", "add"]


LABELS = ["Z", "S", "M"]
SPEEDS = "consts k {\n  Z = 0\n  S = 20\n  M = 40\n}\n"


def _grid(cells: list[list[str]]) -> str:
    rows = "\n".join(f"  {r} | {' '.join(row)}" for r, row in zip("ABC", cells, strict=True))
    return f"table T(d, p) : k {{\n  d \\ p | X Y\n{rows}\n}}\n"


@settings(max_examples=25, deadline=None)
@given(st.lists(st.lists(st.sampled_from(LABELS), min_size=2, max_size=2), min_size=3,
                max_size=3),
       st.integers(0, 2), st.integers(0, 1), st.sampled_from(LABELS))
def test_one_edited_cell_is_one_record(tmp_path_factory: pytest.TempPathFactory,
                                       cells: list[list[str]], row: int, col: int,
                                       label: str) -> None:
    path = tmp_path_factory.getbasetemp() / "cells.fz"
    edited = [list(r) for r in cells]
    edited[row][col] = label
    old = api.load(path, text=TERMS + SPEEDS + _grid(cells)).ir
    new = api.load(path, text=TERMS + SPEEDS + _grid(edited)).ir
    d = diff_models(old, new)
    if label == cells[row][col]:
        assert d.same
    else:
        key = ("ABC"[row], "XY"[col])
        assert [(c.kind, c.path, c.old, c.new) for c in d.changes] == [
            ("change", ("table", "T", "cell", *key), cells[row][col], label)]
