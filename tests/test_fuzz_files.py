"""Garbage in, for every kind of file a command reads: only clean errors come out.

Mutants of the bundled scenario YAML, GA settings YAML, GA checkpoint JSON, FLL, FIS and FCL
files (and .fz models, alongside tests/test_properties.py) are read in-process as the CLI
reads them (tests/fuzz_support.py): each is accepted or refused with status 2 and a
message; no exception but SystemExit escapes, nothing hangs, and a positioned message
quotes the line it names (lines end at \\n, \\r\\n or \\r). A few examples per kind keep
this cheap; bench/fuzz_campaign.py runs 10^5, and what it finds is pinned below.
"""

from __future__ import annotations

import re
import traceback
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import ROOT, run_cli
from fuzz_support import (
    KINDS,
    OPS,
    Outcome,
    mutate,
    run_target,
    seeds,
    verdict,
    work_copy,
    write_mutant,
    wrong_caret_lines,
)
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from fuzzydsl.formats.engine import MAX_RESOLUTION
from fuzzydsl.lang.diagnostics import SourceCache

# Each example takes a few ms to a few tens of ms: 15 per kind keep the file at seconds.
FEW = settings(max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture])
TIMEOUT = 60.0  # a hang fails the test instead of stalling the suite


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return work_copy(tmp_path_factory.mktemp("fuzz"))


def _printer_splits_lines_right() -> bool:
    """Whether the diagnostics printer ends lines at \\n, \\r\\n and \\r only (issue 12, D21)."""
    cache = SourceCache()
    cache.add("probe", "a\x0bb\x0cc\u2028d\n")
    return cache.line("probe", 1) == "a\x0bb\x0cc\u2028d"


def _assert_clean(outcome: Outcome, work: Path, warnings: bool = True) -> None:
    """No traceback, status 0 or 2 with a message, lines right; no Python warning unless
    `warnings` is False (a leaked RuntimeWarning is issue 12's D19, pinned below)."""
    if warnings:
        assert outcome.warnings == (), outcome.warnings
    if outcome.exception is not None:
        raise AssertionError("an exception escaped: " + "".join(
            traceback.format_exception(outcome.exception))) from outcome.exception
    assert verdict(outcome) in ("accepted", "error"), (outcome.status, outcome.stderr)
    wrong = [w for w in wrong_caret_lines(outcome.stderr, work)
             if w.cause == "position" or _printer_splits_lines_right()]
    assert not wrong, wrong


ops = st.lists(st.tuples(st.sampled_from(OPS), st.floats(0, 1, exclude_max=True),
                         st.integers(0, 1 << 16)), min_size=1, max_size=4)


def _mutant_case(work: Path, kind: str, pick: int, edits: list[tuple[str, float, int]]) -> None:
    base = seeds(kind)[pick % len(seeds(kind))]
    path = write_mutant(work, base, mutate(kind, base.data, edits), f"mutant-{kind}")
    _assert_clean(run_target(kind, path, timeout=TIMEOUT), work, warnings=False)


@pytest.mark.parametrize("kind", ["fz", "fll", "fis", "fcl"])
@FEW
@given(pick=st.integers(0, 1 << 16), edits=ops)
def test_mutants_load_or_fail_cleanly(work: Path, kind: str, pick: int,
                                      edits: list[tuple[str, float, int]]) -> None:
    _mutant_case(work, kind, pick, edits)


# The scenario, settings and checkpoint readers are hardened in another branch (issue 12,
# A6): until it is merged these fail, and a failure is not shrunk (seconds per kind).
@pytest.mark.parametrize("kind", ["scenario", "settings", "checkpoint"])
@settings(FEW, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(pick=st.integers(0, 1 << 16), edits=ops)
def test_tune_and_scenario_mutants_load_or_fail_cleanly(
        work: Path, kind: str, pick: int, edits: list[tuple[str, float, int]]) -> None:
    _mutant_case(work, kind, pick, edits)


@pytest.mark.parametrize("kind", KINDS)
def test_every_seed_is_accepted(work: Path, kind: str) -> None:
    """The unmutated examples load: the mutants start from valid files."""
    for base in seeds(kind):
        path = write_mutant(work, base, base.data, f"seed-{kind}")
        outcome = run_target(kind, path, timeout=TIMEOUT)
        assert verdict(outcome) == "accepted", (base.name, outcome.stderr, outcome.exception)


# ---- what the campaign found, pinned ---------------------------------------------------

HAND_FLL = Path(__file__).parent / "fixtures" / "formats" / "hand_mamdani.fll"


def _fll_with(old: str, new: str) -> bytes:
    text = HAND_FLL.read_text(encoding="utf-8")
    assert old in text
    return text.replace(old, new, 1).encode()


@pytest.mark.parametrize(("value", "shown"), [
    ("nan", "nan"), ("inf", "inf"), ("-inf", "-inf"), ("1e308", "1e+308"), ("1e20", "1e+20"),
    ("2.5", "2.5"), ("1", "1"), ("1000001", "1000001"), ("1" * 400, "inf"),
])
def test_fll_resolution_is_a_whole_number_within_the_limit(
        tmp_path: Path, value: str, shown: str) -> None:
    """A4: `Centroid nan|inf` gave ValueError/OverflowError; `Bisector 1e308` crashed compile."""
    src = tmp_path / "m.fll"
    src.write_bytes(_fll_with("defuzzifier: Centroid 300", f"defuzzifier: Centroid {value}"))
    run = run_cli(["import", str(src), "-o", str(tmp_path / "m.fz")])
    assert run.status == 2
    line = next(n for n, text in enumerate(src.read_text().splitlines(), 1)
                if "defuzzifier" in text)
    assert run.stderr.splitlines()[0] == (
        f"{src}:{line}:16: error: the resolution is a whole number from 2 to 1000000, "
        f"got {shown}"), run.stderr
    assert not (tmp_path / "m.fz").exists()


def test_fll_resolution_at_the_limit_imports_and_compiles(tmp_path: Path) -> None:
    src = tmp_path / "m.fll"
    src.write_bytes(_fll_with("defuzzifier: Centroid 300",
                              f"defuzzifier: Bisector {MAX_RESOLUTION}"))
    assert run_cli(["import", str(src), "-o", str(tmp_path / "m.fz")]).status == 0
    assert f"resolution {MAX_RESOLUTION}" in (tmp_path / "m.fz").read_text()
    assert run_cli(["compile", str(tmp_path / "m.fz")]).status == 0


@pytest.mark.parametrize(("kind", "old", "new", "message"), [
    ("fll", "term: cheap Triangle 0", "term: cheap Triangle nan",
     "a number must be finite, got nan"),
    ("fll", "default: 15", "default: -inf", "a number must be finite, got -inf"),
    ("fll", "rule: if ", "rule: if " + "(" * 5_000, "parentheses nest deeper than 100"),
    ("fis", "[0.3 -1]", "[0.3 inf]", "a parameter of term 'high' must be finite, got inf"),
    ("fcl", "(0, 1)", "(nan, 1)", "a number must be finite, got nan"),
    ("fcl", "IF ", "IF " + "(" * 5_000, "parentheses nest deeper than 100"),
])
def test_interchange_refuses_non_finite_numbers_and_deep_nesting(
        tmp_path: Path, kind: str, old: str, new: str, message: str) -> None:
    fixture = Path(__file__).parent / "fixtures" / "formats" / f"hand_mamdani.{kind}"
    text = fixture.read_text(encoding="utf-8")
    assert old in text
    src = tmp_path / f"m.{kind}"
    src.write_text(text.replace(old, new, 1), encoding="utf-8")
    run = run_cli(["import", str(src), "-o", str(tmp_path / "m.fz")])
    assert run.status == 2
    head = run.stderr.splitlines()[0]
    assert head.startswith(f"{src}:") and head.endswith(f": error: {message}"), run.stderr


COMMENT = {"fll": "# note", "fis": "% note", "fcl": "// note"}


@pytest.mark.parametrize("kind", ["fll", "fis", "fcl"])
@pytest.mark.parametrize("brk", ["\r", "\r\n", "\x0b", "\x0c", "\x1c", "\x85", "\u2028"])
def test_interchange_positions_count_lines_at_lf_crlf_cr_only(
        tmp_path: Path, kind: str, brk: str) -> None:
    """An error after an odd line break names the line that \\n, \\r\\n, \\r make."""
    fixture = Path(__file__).parent / "fixtures" / "formats" / f"hand_mamdani.{kind}"
    lines = fixture.read_text(encoding="utf-8").split("\n")
    lines[-2] = "???"  # an error on the last line
    lines.insert(1, COMMENT[kind] + brk + COMMENT[kind])  # one line, or two at \r and \r\n
    src = tmp_path / f"m.{kind}"
    src.write_bytes("\n".join(lines).encode())
    run = run_cli(["import", str(src), "-o", str(tmp_path / "m.fz")])
    assert run.status == 2
    expected = len(lines) - 1 + (brk in ("\r", "\r\n"))
    assert run.stderr.startswith(f"{src}:{expected}:"), run.stderr


@pytest.mark.parametrize("kind", ["fll", "fis", "fcl"])
def test_interchange_errors_quote_their_line_after_a_form_feed(work: Path, kind: str) -> None:
    fixture = Path(__file__).parent / "fixtures" / "formats" / f"hand_mamdani.{kind}"
    lines = fixture.read_text(encoding="utf-8").split("\n")
    lines[-2] = "???"
    lines.insert(1, COMMENT[kind] + "\x0c" + COMMENT[kind])
    path = work / "work" / f"form-feed.{kind}"
    path.write_bytes("\n".join(lines).encode())
    outcome = run_target(kind, path, timeout=TIMEOUT)
    assert outcome.status == 2
    assert wrong_caret_lines(outcome.stderr, work) == []


# Found by the campaign in files other readers own; each is a one-line error (or a correctly
# placed one) now. `edit` makes the file from the kind's first seed.
def _checkpoint(pattern: bytes, repl: bytes) -> Callable[[bytes], bytes]:
    return lambda seed: re.sub(pattern, repl, seed, count=1)


OTHERS = [
    pytest.param("scenario", lambda _: b"defaults:\n  t_max: 30\nscenarios:\n- name: a\xff\n",
                 id="scenario-invalid-utf8"),
    pytest.param("scenario", lambda _: b"scenarios: " + b"[" * 50_000 + b"\n",
                 id="scenario-deep-nesting"),
    pytest.param("scenario", lambda _: b"# a note\xc2\x85 after NEL\nscenarios: [\n",
                 id="scenario-nel-line"),
    pytest.param("settings", lambda _: b"population: 10\xc3\n", id="settings-invalid-utf8"),
    pytest.param("settings", lambda _: b"population: " + b"[" * 50_000 + b"\n",
                 id="settings-deep-nesting"),
    pytest.param("settings", lambda _: b"# a note\xc2\x85 after NEL\npopulation: [\n",
                 id="settings-nel-line"),
    pytest.param("fz", lambda _: (ROOT / "tests" / "fixtures" / "valid" / "system.fz")
                 .read_bytes().replace(b"s[2].danger", b"s[1e400].danger"),
                 id="fz-system-index-1e400"),
    # A subnormal trapezoid width: membership.py's division overflowed with a RuntimeWarning
    # on stderr (issue 12, D19); the same as the .fz `trap(0, 1e-320, 1, 3)`.
    pytest.param("fll", lambda seed: seed.replace(b"Trapezoid 0 0 1 3", b"Trapezoid 0 1e-320 1 3"),
                 id="fll-subnormal-trapezoid"),
    pytest.param("checkpoint", lambda _: b"[" * 50_000,
                 id="checkpoint-deep-json"),
    pytest.param("checkpoint", _checkpoint(rb'"evaluations": \d+', b'"evaluations": 1e400'),
                 id="checkpoint-evaluations-1e400"),
    pytest.param("checkpoint", _checkpoint(rb'"best_cost": [^,]+', b'"best_cost": ' + b"9" * 400),
                 id="checkpoint-400-digit-cost"),
    pytest.param("checkpoint", _checkpoint(rb'"lower": \[[^,\]]+', b'"lower": [' + b"1" * 400),
                 id="checkpoint-400-digit-bound"),
]


@pytest.mark.parametrize(("kind", "edit"), OTHERS)
def test_regressions_of_other_readers(work: Path, kind: str,
                                      edit: Callable[[bytes], bytes]) -> None:
    base = next(s for s in seeds(kind)
                if s.name.endswith(("valid/system.fz", "hand_mamdani.fll")) or
                kind not in ("fz", "fll"))
    path = write_mutant(work, base, edit(base.data), f"regression-{kind}")
    _assert_clean(run_target(kind, path, timeout=TIMEOUT), work)


def test_ci_profile_is_deterministic() -> None:
    """Whether a submission passes CI never depends on luck (tests/conftest.py)."""
    ci = settings.get_profile("ci")
    assert ci.derandomize and ci.database is None and ci.print_blob
    assert ci.deadline is None and HealthCheck.too_slow in ci.suppress_health_check
    assert settings.get_profile("campaign").max_examples > 10 * ci.max_examples
