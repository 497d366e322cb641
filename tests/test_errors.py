"""One test per error kind: message, line and column, and the exact rendered CLI stderr."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import INVALID, fixture_pairs, run_cli

import fuzzydsl
from fuzzydsl.diagnostics import Diagnostic, FuzzyDslError, Severity

# fixture -> (code, line, column, a fragment of the message) of its first diagnostic.
KINDS: dict[str, tuple[str, int, int, str]] = {
    "syntax_unexpected_token": ("syntax", 3, 10, "unexpected '('; expected '=', a name"),
    "syntax_unterminated_string": ("syntax", 2, 8, "unterminated string"),
    "syntax_nesting": ("syntax", 2, 76, "brackets nested more than 64 deep"),
    "syntax_depth": ("syntax", 3, 16, "the expression is nested more than 100 levels deep"),
    "syntax_two_items": ("syntax", 3, 15, "unexpected '1'; expected ',', ')'"),
    "encoding_invalid_utf8": ("encoding", 2, 44, "not valid UTF-8 (byte 0xe9"),
    "undefined_variable": ("undefined", 6, 14, "undefined variable 'distt'"),
    "undefined_table": ("undefined", 13, 3, "undefined table 'gian'"),
    "undefined_term": ("undefined", 10, 8, "'HIHG' is not a term of 'x'"),
    "undefined_constant": ("undefined", 14, 20, "'FASTT' is not a constant of 'speed'"),
    "duplicate_variable": ("duplicate", 4, 7, "variable 'x' is declared twice"),
    "duplicate_term": ("duplicate", 3, 3, "term 'A' is defined twice"),
    "table_header_order": ("table-header", 7, 7, "read P Z N, but variable 'x' orders its "
                           "terms N Z P"),
    "table_header_label": ("table-header", 9, 7, "('MID' is not one of them)"),
    "table_header_axes": ("table-header", 3, 3, "header names a, c, but table 't' is "
                          "declared over (a, b)"),
    "cell_label": ("cell", 9, 16, "'SLWO' is not one of the constants of 'speed'"),
    "table_shape_row": ("table-shape", 4, 3, "row 'HI' has 1 cell; the header has 2"),
    "table_shape_subcolumns": ("table-shape", 3, 15, "5 sub-column labels do not split "
                               "evenly under 2 column groups"),
    "membership_sigma": ("membership", 2, 3, "sigma must be > 0 (got 0)"),
    "membership_order": ("membership", 3, 3, "a <= b <= c <= d (got 2, 8, 6, 10)"),
    "membership_arity": ("arity", 2, 7, "'tri' takes 3 parameters (a, b, c), got 2"),
    "partition_argument": ("arity", 3, 11, "tri_partition() takes no parameters"),
    "membership_shape": ("shape", 2, 7, "unknown membership shape 'gaus'"),
    "universe_order": ("universe", 1, 9, "the universe needs lo < hi (got [1, 1])"),
    "import_missing": ("import-missing", 1, 8, "file not found: 'lib/absent.fz'"),
    "import_cycle": ("import-cycle", 2, 8, "import cycle: import_cycle.fz -> "
                     "lib/cycle_b.fz -> import_cycle.fz"),
    "import_escape": ("import-escape", 1, 8, "import '../valid/gauss_table.fz' leaves"),
    "coverage_gap": ("coverage", 2, 7, "input 'x' is uncovered on [3, 7]"),
    "no_default": ("no-default", 6, 21, "output 'y' of controller 'k' has no declared value"),
    "no_rules": ("no-rules", 7, 24, "output 'z' of controller 'k' has no rules"),
    "unit_unknown": ("unit", 1, 16, "unknown unit 'mms'"),
    "bounds_order": ("bounds", 2, 20, "bounds need lo < hi (got [5, 2])"),
    "tunable_no_bounds": ("tunable", 1, 7, "table 't' has tunable cells but no bounds"),
    "weight_range": ("weight", 8, 39, "a rule weight lies in [0, 1] (got 1.5)"),
    "weight_bounds": ("weight", 8, 51,
                      "a tunable rule weight's bounds lie in [0, 1] (got [-1, 1])"),
    "operator_unknown": ("operator", 7, 7, "unknown and 'prodcut'"),
    "not_a_number": ("not-a-number", 1, 13, "'tau' is not a number here"),
    "linear_consequent": ("linear", 8, 30, "must be linear in the inputs"),
    "port_role": ("port-role", 6, 14, "'y' is an output variable, used as an input"),
    "rule_kind": ("rule-kind", 10, 26, "a Sugeno rule gives a value"),
    "mamdani_resolution": ("resolution", 8, 21, "needs a `resolution N`"),
    "system_cycle": ("cycle", 12, 3, "the graph has a loop: a -> b -> a"),
    "system_undefined": ("undefined", 12, 3, "undefined controller 'kk'"),
    "many_errors": ("unit", 2, 16, "unknown unit 'mms'"),
}

# Where a close name exists, the hint offers it.
HINTS = {
    "undefined_variable": "did you mean 'dist'?",
    "undefined_table": "did you mean 'gain'?",
    "undefined_term": "did you mean 'HIGH'?",
    "undefined_constant": "did you mean 'FAST'?",
    "cell_label": "did you mean 'SLOW'?",
    "membership_shape": "did you mean 'gauss'?",
    "operator_unknown": "did you mean 'product'?",
    "system_undefined": "did you mean 'k'?",
}

PAIRS = {model.stem: (model, err) for model, err in fixture_pairs(INVALID, ".err")}


def _diagnostics(path: Path) -> list[Diagnostic]:
    """Every diagnostic of loading `path`: the raised errors, or the warnings."""
    try:
        loaded = fuzzydsl.load(path)
    except FuzzyDslError as exc:
        return exc.diagnostics
    return loaded.warnings


def test_every_invalid_fixture_has_a_kind() -> None:
    assert set(PAIRS) == set(KINDS)


@pytest.mark.parametrize("name", sorted(KINDS))
def test_error_kind(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    code, line, column, fragment = KINDS[name]
    model, expected_err = PAIRS[name]
    monkeypatch.chdir(INVALID)
    diags = _diagnostics(Path(model.name))
    errors = [d for d in diags if d.severity is Severity.ERROR]
    first = (errors or diags)[0]
    assert first.code == code
    assert first.span is not None
    assert (first.span.line, first.span.column) == (line, column)
    assert fragment in first.message
    if name in HINTS:
        assert first.hint == HINTS[name]
    run = run_cli(["compile", model.name])
    warning_only = not errors
    assert run.status == (0 if warning_only else 2)
    assert "Traceback" not in run.stderr
    assert run.stderr == expected_err.read_text(encoding="utf-8")
    head = f"{model.name}" if not name.startswith("import_cycle") else "lib/cycle_b.fz"
    severity = "warning" if warning_only else "error"
    assert f"{head}:{line}:{column}: {severity}: {first.message}\n" in run.stderr


def test_independent_problems_are_all_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(INVALID)
    diags = _diagnostics(Path("many_errors.fz"))
    assert [(d.code, d.span.line if d.span else 0) for d in diags] == [
        ("unit", 2), ("membership", 3), ("membership", 4), ("universe", 6), ("undefined", 11),
    ]


def test_two_broken_items_give_one_error_each(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(INVALID)
    diags = _diagnostics(Path("syntax_two_items.fz"))
    assert [(d.span.line, d.span.column) for d in diags if d.span] == [(3, 15), (8, 1)]
    assert diags[1].message == "unexpected 'consts'; expected ']'"


def test_caret_underlines_the_span(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(INVALID)
    lines = PAIRS["undefined_table"][1].read_text(encoding="utf-8").splitlines()
    source, caret = lines[1], lines[2]
    start = caret.index("^")
    assert source[start:start + len(caret.strip())] == "y = table gian"
