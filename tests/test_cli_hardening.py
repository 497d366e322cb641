"""Bad option values, unknown commands and models with nothing to run: exit 2, one clear line.

Table-driven over every numeric option of every command: each value is refused at parse
time (before any model is loaded or any GA generation spent) with the option's expectation.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import run_cli

from fuzzydsl import __version__
from fuzzydsl.cli.main import build_parser, json_text, main
from fuzzydsl.lang.loader import display_path

MODELS = Path(__file__).resolve().parents[1] / "models"
MODEL = str(MODELS / "target_flc.fz")

TINY_TUNE = ["--scenarios", str(MODELS / "scenarios" / "free_space.yaml"), "--generations", "1",
             "--population", "2", "--tournament-size", "1"]
BAD = ("0", "-1", "nan", "inf", "1e309", "fast")
SECONDS = "expected a finite number of seconds greater than 0, got '{}'"
FRACTION = "expected a number in [0, 1], got '{}'"
FRACTION_NO_ZERO = "expected a number in (0, 1], got '{}'"


def whole(minimum: int) -> str:
    return f"expected a whole number of at least {minimum}, got '{{}}'"


# (command, option, expectation, values it accepts among BAD)
OPTIONS = [
    ("run", "--dt", SECONDS, ()),
    ("run", "--t-max", SECONDS, ()),
    ("tune", "--dt", SECONDS, ()),
    ("tune", "--t-max", SECONDS, ()),
    ("tune", "--generations", whole(0), ("0",)),
    ("tune", "--population", whole(2), ()),
    ("tune", "--seed", whole(0), ("0",)),
    ("tune", "--tournament-size", whole(1), ()),
    ("tune", "--elite", whole(0), ("0",)),
    ("tune", "--crossover-rate", FRACTION, ("0",)),
    ("tune", "--mutation-rate", FRACTION, ("0",)),
    ("tune", "--mutation-scale", FRACTION_NO_ZERO, ()),
    ("explain", "--min-strength", FRACTION, ("0",)),
]

CASES = [
    pytest.param(cmd, opt, value, expect.format(value), id=f"{cmd}{opt}={value}")
    for cmd, opt, expect, accepted in OPTIONS
    for value in BAD
    if value not in accepted
]


def _fails(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    assert main(list(argv)) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and captured.out == ""
    return captured.err


@pytest.mark.parametrize(("command", "option", "value", "message"), CASES)
def test_bad_option_values_exit_2_naming_the_expectation(
    capsys: pytest.CaptureFixture[str], command: str, option: str, value: str, message: str
) -> None:
    err = _fails(capsys, command, MODEL, f"{option}={value}")
    assert err.splitlines() == [f"fuzzydsl {command}: error: argument {option}: {message} "
                                f"(see 'fuzzydsl {command} --help')"]


@pytest.mark.parametrize(
    ("command", "option", "value"),
    [(cmd, opt, value) for cmd, opt, _, accepted in OPTIONS for value in accepted],
)
def test_boundary_values_that_are_allowed_parse(command: str, option: str, value: str) -> None:
    args = build_parser().parse_args([command, MODEL, option, value])
    assert getattr(args, option[2:].replace("-", "_")) == 0


def test_good_values_parse_to_numbers() -> None:
    args = build_parser().parse_args(
        ["tune", MODEL, "--dt", "0.01", "--t-max", "1e2", "--population", "12",
         "--mutation-scale", "1", "--crossover-rate", "0.5"])
    assert (args.dt, args.t_max, args.population, args.mutation_scale, args.crossover_rate) == (
        0.01, 100.0, 12, 1.0, 0.5)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", MODEL, "--dt", "1e-6"],
         "fuzzydsl: error: t_max 60 s at dt 1e-06 s needs 6e+07 steps; the limit is "
         "1,000,000 steps (t_max / dt): raise dt or lower t_max"),
        (["run", MODEL, "--t-max", "1e9"],
         "fuzzydsl: error: t_max 1e+09 s at dt 0.005 s needs 2e+11 steps; the limit is "
         "1,000,000 steps (t_max / dt): raise dt or lower t_max"),
        (["tune", MODEL, "--population", "3", "--tournament-size", "5"],
         "fuzzydsl: error: invalid GA settings: tournament_size (5) exceeds population (3)"),
        (["tune", MODEL, "--population", "3", "--elite", "3"],
         "fuzzydsl: error: invalid GA settings: elite (3) must be smaller than population (3)"),
        # These two once got past parsing and ended in NumPy's MemoryError, with a traceback.
        (["tune", MODEL, "--population", "99999999999"],
         "fuzzydsl: error: invalid GA settings: --population: Input should be less than or "
         "equal to 100000"),
        (["test", MODEL, "--samples", "99999999999999"],
         "fuzzydsl test: error: argument --samples: expected a whole number from 0 to "
         "1,000,000, got '99999999999999' (see 'fuzzydsl test --help')"),
    ],
)
def test_values_wrong_together_are_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert _fails(capsys, *argv).splitlines() == [message]


@pytest.mark.parametrize("model", ["rules/velocity.fz", "variants/table4_fixed.fz"])
@pytest.mark.parametrize("command", ["run", "tune"])
def test_a_file_with_nothing_to_run(
    capsys: pytest.CaptureFixture[str], model: str, command: str
) -> None:
    path = str(MODELS / model)
    assert _fails(capsys, command, path).splitlines() == [
        f"fuzzydsl: error: {display_path(Path(path))} defines no controller or system to run",
        "  hint: run the model that imports this file, or add a controller or system to it",
    ]


@pytest.mark.parametrize(
    ("word", "message"),
    [
        ("compil", "fuzzydsl: error: unknown command 'compil'; did you mean 'compile'?"),
        ("rn", "fuzzydsl: error: unknown command 'rn'; did you mean 'run'?"),
        ("contoller", "fuzzydsl: error: unknown command 'contoller'; the commands are check, "
         "compile, diff, eval, explain, export, fmt, git-diff, graph, import, lsp, plot, run, "
         "test, tune"),
    ],
)
def test_unknown_commands_get_a_suggestion(
    capsys: pytest.CaptureFixture[str], word: str, message: str
) -> None:
    assert _fails(capsys, word, MODEL).splitlines() == [message]


def test_unrecognized_arguments_point_at_the_commands_own_help(
    capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(capsys, "explain", MODEL, "--input", "service", "3")
    assert err.splitlines() == [
        "fuzzydsl explain: error: unrecognized arguments: 3 (see 'fuzzydsl explain --help')"]


def test_option_errors_are_one_line_for_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert _fails(capsys, "run").splitlines() == [
        "fuzzydsl run: error: the following arguments are required: model "
        "(see 'fuzzydsl run --help')"]
    assert _fails(capsys, "tune", MODEL, "--init", "best").splitlines() == [
        "fuzzydsl tune: error: argument --init: invalid choice: 'best' (choose from 'random', "
        "'current') (see 'fuzzydsl tune --help')"]


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"fuzzydsl {__version__}\n"


def test_json_output_never_holds_nan_or_infinity() -> None:
    text = json_text({"J": math.nan, "rows": [math.inf, 1.5, (-math.inf,)], "n": 3})
    assert json.loads(text) == {"J": None, "rows": [None, 1.5, [None]], "n": 3}
    assert "NaN" not in text and "Infinity" not in text


def test_every_tune_option_has_help_and_its_default() -> None:
    parser = build_parser()
    tune = next(a for a in parser._actions if hasattr(a, "choices") and a.choices
                and "tune" in a.choices).choices["tune"]
    for action in tune._actions:
        assert action.help, action.dest
    helps = {a.dest: a.help for a in tune._actions}
    assert helps["population"] == ("individuals per generation (paper: 10) (default: 10, or "
                                   "the --settings file's)")
    assert helps["mutation_scale"].endswith("(default: 0.1, or the --settings file's)")


@pytest.mark.parametrize(("n", "text"), [(0, "0 rules"), (1, "1 rule"), (2, "2 rules")])
def test_counted_nouns_agree_with_their_number(n: int, text: str) -> None:
    from fuzzydsl.lang.wording import plural

    assert plural(n, "rule") == text
    assert plural(n, "weaker rule").endswith("rule" if n == 1 else "rules")


@pytest.mark.parametrize(
    ("expr", "message"),
    [("10 ^ 400", "10 ^ 400 is too large for a number (above 1.8e308)"),
     ("0 ^ -1", "0 cannot be raised to a negative power")],
)
def test_a_constant_power_that_fails_is_our_own_words(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    expr: str, message: str
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("p.fz").write_text(f"input x [0, {expr}]\n")
    err = _fails(capsys, "compile", "p.fz")
    assert err.splitlines()[0] == f"p.fz:1:13: error: {message}"


def test_auto_takes_numba_only_when_the_work_repays_compiling(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    from fuzzydsl.backends.selection import AUTO_NUMBA_WORK, choose, numba_available
    from fuzzydsl.cli.run import resolve_backend
    from fuzzydsl.sim.scenarios import load_scenarios

    big = "numba" if numba_available() else "numpy"
    assert choose("auto", AUTO_NUMBA_WORK - 1) == "numpy"
    assert choose("auto", AUTO_NUMBA_WORK) == big
    assert choose("auto") == big  # callers that cannot tell the work keep the old rule
    assert choose("numpy", 10**9) == "numpy"
    paper = load_scenarios(MODELS / "scenarios" / "paper.yaml")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # the note goes with the bar
    assert resolve_backend("auto", paper, None, None) == "numpy"  # 7 x 12,000 robot-steps
    assert capsys.readouterr().err == ""
    assert resolve_backend("auto", paper, None, None, runs=10 * 41) == big  # the default GA
    note = ("numba: compiling the model's kernels (10-20 s on its first run, cached after; "
            "--backend numpy skips this)\n")
    assert capsys.readouterr().err == (note if big == "numba" else "")


@pytest.mark.parametrize(("make", "reason"), [
    (lambda p: os.mkfifo(p), "not a regular file (a pipe, socket or device is never read)"),
    (lambda p: p.write_bytes(b"Engine: x\n\xff\n"), "not UTF-8 text (line 2, byte 11)"),
    (lambda p: p.mkdir(), "Is a directory"),
    (lambda p: None, "No such file or directory"),
])
def test_import_reads_only_regular_utf8_files(tmp_path: Path, make: Any, reason: str) -> None:
    source = tmp_path / "in.fll"
    make(source)
    run = run_cli(["import", str(source), "-o", str(tmp_path / "out.fz")])
    assert (run.status, run.stderr) == (2, f"fuzzydsl: error: cannot read '{source}': "
                                           f"{reason}\n")
    assert not (tmp_path / "out.fz").exists()


@contextlib.contextmanager
def _pipe_with_a_writer(path: Path) -> Iterator[None]:
    """A named pipe at `path` whose writer opens it once a reader does, then closes it at once.

    A reader that never blocks refuses the pipe; one that blocks on it gets an empty file
    rather than hanging the suite, and so fails the test on its message instead."""
    os.mkfifo(path)
    stop = threading.Event()

    def feed() -> None:
        while not stop.is_set():
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:  # ENXIO: no reader yet
                time.sleep(0.01)

    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    try:
        yield
    finally:
        stop.set()
        writer.join()


PIPE_REFUSED = "not a regular file (a pipe, socket or device is never read)"


@pytest.mark.parametrize(("argv", "message"), [
    (["fmt", "{pipe}"],
     "fuzzydsl: error: '{pipe}' is not a regular file (a pipe, socket or device is never read "
     "as a model)"),
    (["fmt", "--check", "{pipe}"],
     "fuzzydsl: error: '{pipe}' is not a regular file (a pipe, socket or device is never read "
     "as a model)"),
    (["run", MODEL, "--scenarios", "{pipe}"],
     f"{{pipe}}:1:1: error: cannot read scenario file: {PIPE_REFUSED}"),
    (["tune", MODEL, "--settings", "{pipe}", "-o", "{out}", *TINY_TUNE],
     f"{{pipe}}:1:1: error: cannot read GA settings file: {PIPE_REFUSED}"),
    (["tune", MODEL, "--resume", "{pipe}", "-o", "{out}", *TINY_TUNE],
     f"fuzzydsl: error: cannot read GA checkpoint {{pipe}}: {PIPE_REFUSED}"),
    (["tune", MODEL, "--method", "cmaes", "--resume", "{pipe}", "-o", "{out}", *TINY_TUNE],
     f"fuzzydsl: error: cannot read checkpoint '{{pipe}}': {PIPE_REFUSED}"),
], ids=["fmt", "fmt-check", "scenarios", "settings", "ga-checkpoint", "cmaes-checkpoint"])
def test_a_named_pipe_is_refused_by_every_reader(
    tmp_path: Path, argv: list[str], message: str
) -> None:
    # Each of these once read with Path.read_text, which blocks on a pipe with no writer.
    pipe, out = tmp_path / "in.pipe", tmp_path / "out.fz"
    with _pipe_with_a_writer(pipe):
        run = run_cli([a.format(pipe=pipe, out=out) for a in argv])
    assert run.status == 2
    assert run.stderr.splitlines()[-1] == message.format(pipe=pipe)
    assert "Traceback" not in run.stderr and not out.exists()


HIERARCHY = str(MODELS / "khepera_hierarchy.fz")


@pytest.mark.parametrize(("argv", "message"), [
    (["explain", MODEL, "--input", "d=1", "--input", "d=2", "--input", "phi=0"],
     "fuzzydsl explain: error: --input 'd=2': d is given twice"),
    (["explain", HIERARCHY, "--input", "d_o[3]=1", "--input", "d_o[3]=2"],
     "fuzzydsl explain: error: --input 'd_o[3]=2': d_o[3] is given twice"),
    (["plot", MODEL, "--what", "surface", "--at", "d=1", "--at", "d=2", "-o", "{tmp}/s.png"],
     "fuzzydsl plot: error: --at 'd=2': d is held twice"),
    (["tune", MODEL, "--objective", "J=1", "--objective", "time=1", "-o", "{tmp}/t.fz"],
     "fuzzydsl tune: error: argument --objective: given twice; list every term in one, e.g. "
     "--objective 'J=1,clearance=5' (see 'fuzzydsl tune --help')"),
    (["graph", HIERARCHY, "--format", "dot", "-o", "{tmp}/g.dot"],
     "fuzzydsl: error: --format dot prints on stdout and writes no -o file; drop "
     "-o '{tmp}/g.dot' (or redirect: > {tmp}/g.dot)"),
], ids=["explain-input", "explain-indexed", "plot-at", "tune-objective", "graph-dot-o"])
def test_an_option_value_that_would_be_dropped_in_silence_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    # Each of these once exited 0: the last --input, --at or --objective won, or -o was
    # ignored.
    err = _fails(capsys, *[a.format(tmp=tmp_path) for a in argv])
    assert err.splitlines() == [message.format(tmp=tmp_path)]
    assert list(tmp_path.iterdir()) == []


def test_emit_c_to_stdout_is_refused_rather_than_a_folder_named_dash(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # `-` is stdout for every other output; --emit c once made a folder called `-` instead.
    monkeypatch.chdir(tmp_path)
    assert _fails(capsys, "compile", MODEL, "--emit", "c", "-").splitlines() == [
        "fuzzydsl: error: --emit c writes NAME.h and NAME.c into a folder, not to stdout "
        "('-'): give a DIR"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("argv", "option"), [
    (["test", MODEL, "--junit", "-"], "--junit"),
    (["tune", MODEL, "-o", "-", *TINY_TUNE], "-o"),
    (["tune", MODEL, "-o", "t.fz", "--report", "-", *TINY_TUNE], "--report"),
    (["tune", MODEL, "-o", "t.fz", "--checkpoint", "-", *TINY_TUNE], "--checkpoint"),
], ids=["test-junit", "tune-o", "tune-report", "tune-checkpoint"])
def test_dash_is_refused_by_the_outputs_that_cannot_go_to_stdout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    argv: list[str], option: str
) -> None:
    # These once wrote a file called `-` (tune: and its imports' copies beside it), where
    # export, import and eval read `-` as stdout.
    monkeypatch.chdir(tmp_path)
    assert _fails(capsys, *argv).splitlines() == [
        f"fuzzydsl: error: {option} '-': this output cannot go to stdout; give a file name "
        "(./- for a file called '-')"]
    assert list(tmp_path.iterdir()) == []
