"""Scenario files: the shipped YAML, the angle parser, positioned errors, random layouts."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.sim.layouts import LayoutRules, generate_layouts, layouts_yaml, write_layouts
from fuzzydsl.sim.scenarios import load_scenarios, parse_angle, parse_scenarios

SCENARIOS = Path(__file__).resolve().parents[1] / "models" / "scenarios"

# Tables IX and X as printed: target, obstacle centres, initial orientation, J before, J after.
PRINTED = {
    "ix-1": ((300, 200), [(100, 100)], math.pi / 2, 385.27, 374.65),
    "ix-2": ((300, 300), [(150, 150)], 0.0, 469.68, 455.44),
    "ix-3": ((200, 250), [(100, 150)], math.pi / 2, 343.78, 332.23),
    "x-1": ((300, 300), [(100, 150), (200, 200)], 0.0, 470.48, 456.12),
    "x-2": ((300, 300), [(100, 150), (200, 150)], math.pi / 4, 516.61, 469.93),
    "x-3": ((250, 300), [(100, 150), (150, 200)], math.pi / 4, 448.69, 422.69),
    "x-4": ((300, 300), [(100, 100), (150, 200)], math.pi / 4, 507.11, 477.49),
}


def test_paper_file_matches_tables_ix_and_x() -> None:
    paper = load_scenarios(SCENARIOS / "paper.yaml")
    assert [s.name for s in paper.scenarios] == list(PRINTED)
    for s in paper.scenarios:
        target, centres, heading, before, after = PRINTED[s.name]
        assert s.start == (0.0, 0.0)
        assert s.target == target
        assert [(o.x, o.y) for o in s.obstacles] == centres
        assert s.heading == heading
        assert s.paper is not None and (s.paper.J_before, s.paper.J_after) == (before, after)
        assert all(o.r == paper.defaults.obstacle_radius for o in s.obstacles)
    assert len(paper.tagged("table-ix")) == 3 and len(paper.tagged("table-x")) == 4


@pytest.mark.parametrize("name", ["paper", "free_space", "random_train", "random_test"])
def test_shipped_files_load(name: str) -> None:
    assert load_scenarios(SCENARIOS / f"{name}.yaml").scenarios


def test_free_space_has_no_obstacles_and_a_target_behind() -> None:
    free = load_scenarios(SCENARIOS / "free_space.yaml")
    assert all(not s.obstacles for s in free.scenarios)
    assert free.tagged("behind")


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("pi", math.pi),
        ("pi/2", math.pi / 2),
        ("-pi/4", -math.pi / 4),
        ("3*pi/4", 3 * math.pi / 4),
        ("+2 * pi / 3", 2 * math.pi / 3),
        ("0.5*pi", math.pi / 2),
        ("1.25", 1.25),
        ("-0.5", -0.5),
    ],
)
def test_parse_angle_accepts_the_documented_forms(text: str, value: float) -> None:
    assert parse_angle(text) == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize("text", ["pie/2", "pi*2", "2pi", "__import__('os')", "pi/0", "", "1/2"])
def test_parse_angle_rejects_everything_else(text: str) -> None:
    with pytest.raises(ValueError, match="angle"):
        parse_angle(text)


@settings(deadline=None)  # no timing in tests: the CI machine is shared
@given(st.floats(-100.0, 100.0, allow_nan=False))
def test_parse_angle_reads_plain_numbers(value: float) -> None:
    assert parse_angle(repr(value)) == value


def _errors(text: str) -> list[tuple[str, int, int, str]]:
    with pytest.raises(FuzzyDslError) as info:
        parse_scenarios(text, "bad.yaml")
    out = []
    for d in info.value.diagnostics:
        assert d.span is not None and d.span.file == "bad.yaml"
        out.append((d.code, d.span.line, d.span.column, d.message))
    return out


def test_yaml_syntax_error_has_line_and_column() -> None:
    [(code, line, _, message)] = _errors("scenarios:\n  - name: a\n    target: [1, 2\n")
    assert code == "scenario-yaml" and line == 4 and "syntax" in message


def test_unknown_key_points_at_the_key() -> None:
    text = "scenarios:\n  - name: a\n    target: [1, 2]\n    colour: red\n"
    assert _errors(text) == [("scenario-schema", 4, 5, "scenarios.0.colour: unknown key 'colour'")]


def test_bad_heading_points_at_the_value() -> None:
    [(code, line, column, message)] = _errors(
        "scenarios:\n  - name: a\n    target: [1, 2]\n    heading: pie/2\n"
    )
    assert (code, line, column) == ("scenario-schema", 4, 14)
    assert "cannot read angle 'pie/2'" in message


def test_missing_key_points_at_its_mapping_and_all_errors_are_reported() -> None:
    text = (
        "scenarios:\n  - name: a\n    heading: 0\n"
        "  - name: b\n    target: [1, 2]\n    obstacles: [[1, 2, 3, 4]]\n"
    )
    errors = _errors(text)
    assert [(line, message) for _, line, _, message in errors] == [
        (2, "scenarios.0.target: missing required key 'target'"),
        (
            6,
            "scenarios.1.obstacles.0: an obstacle written as a list must be [x, y] or "
            "[x, y, r], got 4 items",
        ),
    ]


def test_duplicate_names_and_non_mapping_files_are_rejected() -> None:
    dup = "scenarios:\n  - {name: a, target: [1, 2]}\n  - {name: a, target: [3, 4]}\n"
    assert "repeated: a" in _errors(dup)[0][3]
    assert "must be a mapping" in _errors("- 1\n- 2\n")[0][3]
    assert "must be a mapping" in _errors("")[0][3]


def test_missing_file_is_a_diagnostic(tmp_path: Path) -> None:
    with pytest.raises(FuzzyDslError) as info:
        load_scenarios(tmp_path / "nope.yaml")
    assert info.value.diagnostics[0].code == "scenario-io"


def test_layouts_are_reproducible_and_keep_a_path_open() -> None:
    rules = LayoutRules()
    first, again = generate_layouts(25, seed=7), generate_layouts(25, seed=7)
    assert first == again and first != generate_layouts(25, seed=8)
    for s in first:
        assert rules.min_obstacles <= len(s.obstacles) <= rules.max_obstacles
        ends = [s.start, s.target]
        for i, o in enumerate(s.obstacles):
            for p in ends:  # rounding to 0.1 mm may eat at most 0.15 mm of the margin
                gap = math.hypot(o.x - p[0], o.y - p[1]) - rules.body_radius - rules.obstacle_radius
                assert gap >= rules.end_clearance - 0.15
            for q in s.obstacles[i + 1 :]:
                free = math.hypot(o.x - q.x, o.y - q.y) - 2 * rules.obstacle_radius
                assert free >= 2 * rules.body_radius + rules.gap_margin - 0.15


@pytest.mark.parametrize(
    ("name", "count", "seed"), [("random_train", 10, 101), ("random_test", 30, 202)]
)
def test_committed_random_files_are_what_the_generator_writes(
    name: str, count: int, seed: int
) -> None:
    path = f"models/scenarios/{name}.yaml"
    command = f"python -m fuzzydsl.sim.layouts {path} --count {count} --seed {seed}"
    expected = layouts_yaml(generate_layouts(count, seed), command, LayoutRules())
    assert (SCENARIOS / f"{name}.yaml").read_text(encoding="utf-8") == expected


def test_write_layouts_round_trips(tmp_path: Path) -> None:
    out = tmp_path / "layouts.yaml"
    layouts = write_layouts(out, 5, seed=3)
    assert load_scenarios(out).scenarios == tuple(layouts)


# -- hardening: non-numbers, duplicate keys, unreadable text, geometry, step limit -------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("scenarios:\n  - {name: a, target: [1, 2], heading: yes}\n",
         [(2, 40, "scenarios.0.heading: expected a number, got the boolean 'yes'")]),
        ("scenarios:\n  - {name: a, target: [.nan, 2]}\n",
         [(2, 24, "scenarios.0.target.0: expected a finite number, got '.nan'")]),
        ("scenarios:\n  - {name: a, target: [1, '2']}\n",
         [(2, 27, "scenarios.0.target.1: expected a number, got '2'")]),
        ("defaults:\n  t_max: .inf\nscenarios:\n  - {name: a, target: [1, 2]}\n",
         [(2, 10, "defaults.t_max: expected a finite number, got '.inf'")]),
        ("defaults:\n  dt: 1e-300\nscenarios:\n  - {name: a, target: [1, 2]}\n",
         [(2, 7, "defaults: t_max 60 s at dt 1e-300 s needs 6e+301 steps; the limit is "
          "1,000,000 steps (t_max / dt)")]),
        ("scenarios:\n  - name: a\n    target: [1, 2]\n    target: [3, 4]\n",
         [(4, 5, "scenarios.0.target: key 'target' given twice")]),
        ("defaults: {dt: 0.01}\ndefaults: {dt: 0.02}\nscenarios:\n  - {name: a, target: [1, 2]}\n",
         [(2, 1, "defaults: key 'defaults' given twice")]),
        ("scenarios:\n  - {name: a, target: [100, 0], obstacles: [[100, 5]]}\n",
         [(2, 23, "scenarios.0: the target (100, 0) lies inside obstacle 0 (centre (100, 5), "
          "radius 15)")]),
        ("scenarios:\n  - {name: a, target: [100, 0], obstacles: [[5, 5, 10]]}\n",
         [(2, 45, "scenarios.0: the start (0, 0) lies inside obstacle 0 (centre (5, 5), "
          "radius 10)")]),
    ],
)
def test_bad_values_are_positioned_errors(
    text: str, expected: list[tuple[int, int, str]]
) -> None:
    assert [(line, col, msg) for _, line, col, msg in _errors(text)] == expected


def test_misspelt_keys_get_a_suggestion_that_is_never_the_key_itself() -> None:
    text = ("defaults:\n  obstacle_radus: 5\nscenarios:\n  - name: a\n    target: [1, 2]\n"
            "    obstacles: [{x: 1, y: 2, rr: 3}]\n    traget: [1, 2]\n")
    with pytest.raises(FuzzyDslError) as info:
        parse_scenarios(text, "bad.yaml")
    got = [(d.message, d.hint) for d in info.value.diagnostics]
    assert got == [
        ("defaults.obstacle_radus: unknown key 'obstacle_radus'",
         "did you mean 'obstacle_radius'?"),
        ("scenarios.0.obstacles.0.rr: unknown key 'rr'", "did you mean 'r'?"),
        ("scenarios.0.traget: unknown key 'traget'", "did you mean 'target'?"),
    ]


@pytest.mark.parametrize(
    ("data", "line", "column", "message"),
    [
        (b"scenarios:\n  - {name: a, target: [1, 2]}\n  \xff\n", 3, 3,
         "scenario file is not valid UTF-8: byte 0xff cannot be read as text"),
        (b"scenarios: " + b"[" * 50_000 + b"]" * 50_000 + b"\n", 1, 75,
         "YAML nested more than 64 levels deep"),
        (b"scenarios:\n  - {name: a\x00, target: [1, 2]}\n", 2, 13,
         "character U+0000 is not allowed in YAML"),
    ],
)
def test_unreadable_text_is_one_positioned_error(
    tmp_path: Path, data: bytes, line: int, column: int, message: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_bytes(data)
    with pytest.raises(FuzzyDslError) as info:
        load_scenarios(path)
    [d] = info.value.diagnostics
    assert d.span is not None and (d.span.line, d.span.column, d.message) == (line, column, message)


def test_a_cyclic_alias_does_not_hang_the_duplicate_check() -> None:
    with pytest.raises(FuzzyDslError):
        parse_scenarios("scenarios: &a [*a]\n", "bad.yaml")


def test_exponent_numbers_without_a_dot_are_numbers() -> None:
    sset = parse_scenarios("defaults: {dt: 1e-2}\nscenarios:\n  - {name: a, target: [1e2, 0]}\n")
    assert sset.defaults.dt == 0.01 and sset.scenarios[0].target == (100.0, 0.0)


def test_many_scenarios_parse_and_duplicates_are_found_among_them() -> None:
    rows = "".join(f"  - {{name: s{k}, target: [100, {k % 50}]}}\n" for k in range(3000))
    assert len(parse_scenarios("scenarios:\n" + rows).scenarios) == 3000
    with pytest.raises(FuzzyDslError, match=r"repeated: s7$"):
        parse_scenarios("scenarios:\n" + rows + "  - {name: s7, target: [1, 2]}\n")


PAPER_TEXT = (SCENARIOS / "paper.yaml").read_text(encoding="utf-8")


@settings(deadline=None, max_examples=150)
@given(st.integers(0, len(PAPER_TEXT) - 1), st.integers(0, 8),
       st.text(alphabet="[]{}:-,.#&*!|>'\"\n\t \x00\ufeffyesnoNaninf0123456789e", max_size=6))
def test_mutated_scenario_files_load_or_give_positioned_errors(
    at: int, cut: int, insert: str
) -> None:
    text = PAPER_TEXT[:at] + insert + PAPER_TEXT[at + cut:]
    try:
        sset = parse_scenarios(text, "m.yaml")
    except FuzzyDslError as exc:
        assert exc.diagnostics
        assert all(d.span is not None and d.span.file == "m.yaml" for d in exc.diagnostics)
        return
    for s in sset.scenarios:  # whatever loads holds only finite numbers
        assert all(math.isfinite(v) for v in (*s.start, *s.target, s.heading))
        assert all(math.isfinite(o.x) and math.isfinite(o.y) for o in s.obstacles)


def test_alias_bombs_and_self_references_are_refused() -> None:
    lines = ["a0: &a0 [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]" for k in range(1, 9)]
    bomb = "\n".join(lines) + "\nscenarios: *a8\n"
    assert _errors(bomb) == [
        ("scenario-yaml", 1, 1, "YAML aliases expand to more than 1,000,000 values")]
    [(code, line, _, message)] = _errors("scenarios: &a [*a]\n")
    assert (code, line, message) == (
        "scenario-yaml", 1, "a YAML alias refers to a collection that contains it")
