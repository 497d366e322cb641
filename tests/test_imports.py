"""Imports: relative to the importing file, merged once, and confined to the root's folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import fuzzydsl
from fuzzydsl.lang.diagnostics import FuzzyDslError

SENSOR = """input dist [0, 10] m {
  NEAR FAR = tri_partition()
}
output danger [0, 1]
"""


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def _codes(path: Path) -> list[tuple[str, str]]:
    with pytest.raises(FuzzyDslError) as exc:
        fuzzydsl.load(path)
    return [(d.code, d.message) for d in exc.value.diagnostics]


def test_imports_resolve_relative_to_the_importing_file(tmp_path: Path) -> None:
    _write(tmp_path, {
        "main.fz": 'import "lib/a.fz"\n',
        "lib/a.fz": 'import "deeper/b.fz"\n',
        "lib/deeper/b.fz": SENSOR,
    })
    model = fuzzydsl.load(tmp_path / "main.fz").ir
    assert set(model.variables) == {"dist", "danger"}
    assert len(model.files) == 3


def test_a_file_imported_twice_is_merged_once(tmp_path: Path) -> None:
    _write(tmp_path, {
        "main.fz": 'import "a.fz"\nimport "b.fz"\n',
        "a.fz": 'import "common.fz"\n',
        "b.fz": 'import "common.fz"\n',
        "common.fz": SENSOR,
    })
    model = fuzzydsl.load(tmp_path / "main.fz").ir
    assert model.variables["dist"].term_names() == ["NEAR", "FAR"]
    assert sorted(Path(f).name for f in model.files) == ["a.fz", "b.fz", "common.fz",
                                                         "main.fz"]


def test_parent_paths_cannot_leave_the_root_folder(tmp_path: Path) -> None:
    _write(tmp_path, {"models/main.fz": 'import "../secret.fz"\n', "secret.fz": SENSOR})
    (code, message), = _codes(tmp_path / "models" / "main.fz")
    assert code == "import-escape"
    assert "import '../secret.fz' leaves the model's folder" in message


def test_a_subfolder_may_climb_back_inside_the_root(tmp_path: Path) -> None:
    _write(tmp_path, {"main.fz": 'import "lib/a.fz"\n', "lib/a.fz": 'import "../common.fz"\n',
                      "common.fz": SENSOR})
    assert "dist" in fuzzydsl.load(tmp_path / "main.fz").ir.variables


def test_absolute_paths_are_confined_too(tmp_path: Path) -> None:
    outside = tmp_path / "outside.fz"
    _write(tmp_path, {"outside.fz": SENSOR, "m/main.fz": f'import "{outside}"\n'})
    assert _codes(tmp_path / "m" / "main.fz")[0][0] == "import-escape"


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="needs symlinks")
def test_a_symlink_pointing_outside_is_refused(tmp_path: Path) -> None:
    _write(tmp_path, {"secret.fz": SENSOR, "m/main.fz": 'import "link.fz"\n'})
    (tmp_path / "m" / "link.fz").symlink_to(tmp_path / "secret.fz")
    assert _codes(tmp_path / "m" / "main.fz")[0][0] == "import-escape"


def test_missing_cycle_and_non_model_imports(tmp_path: Path) -> None:
    _write(tmp_path, {
        "missing.fz": 'import "nope.fz"\n',
        "a.fz": 'import "b.fz"\n', "b.fz": 'import "a.fz"\n',
        "notes.fz": 'import "notes.txt"\n', "notes.txt": "hello\n",
        "self.fz": 'import "self.fz"\n',
    })
    assert _codes(tmp_path / "missing.fz")[0][0] == "import-missing"
    code, message = _codes(tmp_path / "a.fz")[0]
    assert code == "import-cycle"
    assert message.endswith("a.fz -> " + os.path.relpath(tmp_path / "b.fz") + " -> "
                            + os.path.relpath(tmp_path / "a.fz"))
    assert _codes(tmp_path / "notes.fz") == [("import-missing",
                                              "import 'notes.txt' is not a .fz file")]
    assert _codes(tmp_path / "self.fz")[0][0] == "import-cycle"


def test_names_collide_across_files(tmp_path: Path) -> None:
    _write(tmp_path, {"main.fz": 'import "a.fz"\n' + SENSOR, "a.fz": SENSOR})
    diags = _codes(tmp_path / "main.fz")
    assert [c for c, _ in diags] == ["duplicate", "duplicate"]
    assert "variable 'dist' is declared twice (first at " in diags[0][1]


def test_an_error_in_an_imported_file_names_that_file(tmp_path: Path) -> None:
    _write(tmp_path, {"main.fz": 'import "lib/bad.fz"\n', "lib/bad.fz": "input x [1, 0] {\n}\n"})
    with pytest.raises(FuzzyDslError) as exc:
        fuzzydsl.load(tmp_path / "main.fz")
    (diag,) = exc.value.diagnostics
    assert diag.span is not None
    assert Path(diag.span.file).resolve() == (tmp_path / "lib" / "bad.fz").resolve()
    assert (diag.span.line, diag.span.column) == (1, 9)


def test_an_imported_file_can_be_read_from_memory(tmp_path: Path) -> None:
    """`load_files(texts=...)`: an editor's unsaved import is read instead of the disk."""
    from fuzzydsl.lang.diagnostics import DiagnosticSink
    from fuzzydsl.lang.loader import load_files

    (tmp_path / "lib.fz").write_text("consts k {\n  A = 1\n}\n")
    root = tmp_path / "m.fz"
    root.write_text('import "lib.fz"\n')
    sink = DiagnosticSink()
    unsaved = {(tmp_path / "lib.fz").resolve(): "consts k {\n  A = 2\n  B = 3\n}\n"}
    result = load_files(root, sink, texts=unsaved)
    assert not sink.errors and result.model is not None
    consts = result.model.const_sets["k"].consts
    assert {c.name: c.value.value for c in consts} == {"A": 2.0, "B": 3.0}
