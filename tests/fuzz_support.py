"""Mutants of the bundled input files, and the in-process targets that read them.

Shared by tests/test_fuzz_files.py (a few hypothesis examples per kind, in the suite) and
bench/fuzz_campaign.py (10^5 seeded mutants, in worker processes with timeouts). A mutant is
a bundled example (a "seed") with a few structured edits applied: delete, duplicate or
replace a token, insert garbage bytes or invalid UTF-8, deep nesting, huge and non-finite
numbers, odd line breaks, truncation. A target runs the CLI, or the loader the CLI calls,
in-process, as `fuzzydsl.cli.main.main` would: a FuzzyDslError is printed and gives status 2, any
other exception escapes (a traceback, in the CLI).

The rule every input must pass (issue 12): it is accepted (status 0) or refused with status
2 and a message, never a traceback or a hang, and a positioned message shows the source line
it names, with lines ending at \\n, \\r\\n or \\r and at nothing else.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import random
import re
import shutil
import signal
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import FrameType

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("fz", "scenario", "settings", "checkpoint", "fll", "fis", "fcl")
SUFFIX = {"fz": ".fz", "scenario": ".yaml", "settings": ".yaml", "checkpoint": ".json",
          "fll": ".fll", "fis": ".fis", "fcl": ".fcl"}

# ---- seeds: the bundled examples of every kind ----------------------------------------


@dataclass(frozen=True)
class Seed:
    """One bundled example: its bytes, and the folder (relative to the work copy) it lives in."""

    kind: str
    name: str
    data: bytes
    folder: str


def _files(kind: str, paths: Sequence[Path]) -> list[Seed]:
    return [Seed(kind, p.relative_to(ROOT).as_posix(), p.read_bytes(),
                 p.parent.relative_to(ROOT).as_posix()) for p in paths]


@cache
def seeds(kind: str) -> tuple[Seed, ...]:
    """The bundled examples of `kind`, generated where the repository holds none."""
    models = ROOT / "models"
    formats = ROOT / "tests" / "fixtures" / "formats"
    if kind == "fz":
        paths = [*sorted(models.glob("*.fz")), *sorted((models / "rules").glob("*.fz")),
                 *sorted((ROOT / "tests" / "fixtures" / "valid").glob("*.fz"))]
        return tuple(_files(kind, paths))
    if kind == "scenario":
        return tuple(_files(kind, [*sorted((models / "scenarios").glob("*.yaml")),
                                   ROOT / "docs" / "tutorial" / "trips.yaml"]))
    if kind == "settings":
        return tuple(Seed(kind, name, text.encode(), "work") for name, text in _settings_seeds())
    if kind == "checkpoint":
        return (Seed(kind, "toy-checkpoint.json", _checkpoint_seed().encode(), "work"),)
    found = _files(kind, sorted(formats.glob(f"*.{kind}")))
    return tuple(found + [Seed(kind, name, text.encode(), "work")
                          for name, text in _exported(kind)])


def _settings_seeds() -> list[tuple[str, str]]:
    from fuzzydsl.tune.settings import GASettings, dump_settings

    tuned = GASettings(population=12, generations=3, seed=7, tournament_size=3, elite=2)
    return [("defaults.yaml", dump_settings(GASettings())),
            ("tuned.yaml", dump_settings(tuned)),
            ("short.yaml", "population: 20  # individuals\ngenerations: 5\n")]


def _exported(fmt: str) -> list[tuple[str, str]]:
    """Our own exports of bundled models, as further seeds of the interchange formats."""
    import fuzzydsl
    from fuzzydsl.formats import FormatError, export_model

    out = []
    for model in (ROOT / "models" / "target_flc.fz",
                  ROOT / "tests" / "fixtures" / "formats" / "mamdani.fz",
                  ROOT / "tests" / "fixtures" / "formats" / "sugeno1.fz"):
        try:
            out.append((f"{model.stem}.{fmt}", export_model(fuzzydsl.load(model), fmt)))
        except (FormatError, fuzzydsl.FuzzyDslError):
            continue  # a model the format cannot express (FIS: each input once per rule)
    return out


# The toy GA run behind the checkpoint seed: 3 slots, 6 individuals, 2 generations.
TOY_LOWER = (0.0, -1.0, 10.0)
TOY_UPPER = (1.0, 1.0, 20.0)


def toy_settings(generations: int = 2) -> object:
    from fuzzydsl.tune.settings import GASettings

    return GASettings(population=6, generations=generations, seed=3, tournament_size=2, elite=1)


def _toy_cost(population: object) -> object:
    import numpy as np

    pop = np.asarray(population, dtype=np.float64)
    return ((pop - np.asarray(TOY_LOWER)) ** 2).sum(axis=1)


@cache
def _checkpoint_seed() -> str:
    import tempfile

    from fuzzydsl.tune.ga import run_ga

    with tempfile.TemporaryDirectory(prefix="fuzzydsl-seed-") as tmp:
        path = Path(tmp) / "checkpoint.json"
        run_ga(_toy_cost, TOY_LOWER, TOY_UPPER, toy_settings(), checkpoint=path)  # type: ignore[arg-type]
        return path.read_text(encoding="utf-8")


# ---- mutations ---------------------------------------------------------------------------

TOKEN = re.compile(rb"[A-Za-z_][A-Za-z0-9_]*|[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
                   rb"|[ \t]+|\r\n|[\r\n]|.", re.DOTALL)
NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
HUGE = [b"1e309", b"-1e309", b"1e308", b"-1.7976931348623157e308", b"1e400", b"1e-320",
        b"nan", b"NaN", b"-nan", b"inf", b"-inf", b"Infinity", b"-Infinity", b".inf",
        b"-.inf", b".nan", b"0", b"-0", b"0.0", b"99999999999999999999",
        b"1" * 400, b"1e20", b"1e10", b"1e8", b"2147483648", b"-1", b"0.5", b"1_000",
        b"0x10", b"1e", b"--1", b"yes", b"true", b"null", b"~", b'"1"']
GARBAGE = [b"\x00", b"\xff", b"\xfe\xff", b"\xc3", b"\xed\xa0\x80", b"\xf4\x90\x80\x80",
           b"\x80", b"\xef\xbb\xbf", b"\r", b"\x0b", b"\x0c", b"\x1c", b"\x1d", b"\x1e",
           b"\x85", b"\xc2\x85", b"\xe2\x80\xa8", b"\xe2\x80\xa9", b"\t", b"\\", b'"', b"'",
           b"#", b"%", b"//", b"/*", b"{", b"}", b"[", b"]", b"(", b")", b":", b";", b",",
           b"=", b"-", b"&", b"*", b"!", b"|", b">", b"<", b"@", b"`", b"\n", b"\r\n"]
OPS = ("delete", "duplicate", "replace", "swap", "huge", "garbage", "utf8", "nest",
       "truncate", "linebreak")
NEST = {"fz": (b"(", b")"), "scenario": (b"[", b"]"), "settings": (b"{a: ", b"}"),
        "checkpoint": (b"[", b"]"), "fll": (b"(", b")"), "fis": (b"[", b"]"),
        "fcl": (b"(", b")")}
DEPTHS = (3, 40, 1_000, 60_000)

Op = tuple[str, float, int]
"""One edit: its name, where (a fraction of the token list) and a free integer argument."""


def tokens(data: bytes) -> list[bytes]:
    return TOKEN.findall(data)


def mutate(kind: str, data: bytes, ops: Sequence[Op]) -> bytes:
    """`data` with the edits applied in order; each edit is total (never fails)."""
    toks = tokens(data)
    for name, at, arg in ops:
        toks = _apply(kind, toks, name, at, arg)
    return b"".join(toks)


def _apply(kind: str, toks: list[bytes], name: str, at: float, arg: int) -> list[bytes]:
    n = len(toks)
    k = min(int(at * n), max(n - 1, 0))
    if name == "truncate":
        return toks[:k]
    if name == "garbage":
        return [*toks[:k], GARBAGE[arg % len(GARBAGE)], *toks[k:]]
    if name == "linebreak":
        return [*toks[:k], (b"\r", b"\x0b", b"\x0c", b"\x1c", b"\xe2\x80\xa8", b"\xc2\x85",
                            b"\r\n", b"\n\r")[arg % 8], *toks[k:]]
    if name == "utf8":
        return [*toks[:k], bytes([0x80 + arg % 0x80]), *toks[k:]]
    if name == "nest":
        opening, closing = NEST[kind]
        depth = DEPTHS[arg % len(DEPTHS)]
        return [*toks[:k], opening * depth, b"1", closing * (depth if arg % 2 else 0), *toks[k:]]
    if not n:
        return toks
    if name == "delete":
        return toks[:k] + toks[k + 1:]
    if name == "duplicate":
        return [*toks[: k + 1], *toks[k:]]
    if name == "replace":
        return [*toks[:k], toks[arg % n], *toks[k + 1:]]
    if name == "swap":
        j = arg % n
        out = list(toks)
        out[k], out[j] = out[j], out[k]
        return out
    if name == "huge":
        numbers = [i for i, t in enumerate(toks) if NUMBER.fullmatch(t)]
        i = numbers[k % len(numbers)] if numbers else k
        return [*toks[:i], HUGE[arg % len(HUGE)], *toks[i + 1:]]
    raise ValueError(f"unknown mutation {name!r}")


def random_ops(rng: random.Random) -> list[Op]:
    """One to four edits, mostly one: most mutants stay close to a valid file."""
    count = rng.choice((1, 1, 1, 2, 2, 3, 4))
    return [(rng.choice(OPS), rng.random(), rng.randrange(1 << 16)) for _ in range(count)]


def campaign_mutant(kind: str, seed: int, index: int) -> tuple[Seed, list[Op], bytes]:
    """Mutant `index` of the campaign `seed`: the same numbers give the same bytes."""
    rng = random.Random(f"{seed}:{kind}:{index}")
    base = rng.choice(seeds(kind))
    ops = random_ops(rng)
    return base, ops, mutate(kind, base.data, ops)


# ---- targets: what reads each kind, in-process -----------------------------------------


@dataclass(frozen=True)
class Outcome:
    """What one input did: status 0 or 2, what it printed, and an escaped exception if any."""

    status: int | None
    stderr: str
    exception: BaseException | None = None
    # Python warnings raised while reading (printed on stderr by the CLI, e.g. NumPy's
    # RuntimeWarning): not a traceback, but not a clean message either.
    warnings: tuple[str, ...] = ()


class Hang(BaseException):
    """The watchdog's alarm: a BaseException so that no `except Exception` swallows it."""


@contextlib.contextmanager
def watchdog(seconds: float) -> Iterator[None]:
    """Raise Hang in the main thread after `seconds` (SIGALRM; 0 turns the watchdog off)."""
    if seconds <= 0:
        yield
        return

    def ring(_signum: int, _frame: FrameType | None) -> None:
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _cli(argv: list[str], err: io.StringIO) -> int:
    from fuzzydsl.cli.main import main

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        return main(argv)


def _guarded(load: Callable[[], object], err: io.StringIO) -> int:
    """`load()` handled as `fuzzydsl.cli.main.main` handles a command: FuzzyDslError -> status 2."""
    from fuzzydsl.cli.main import print_diagnostics
    from fuzzydsl.lang.diagnostics import FuzzyDslError

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            load()
        except FuzzyDslError as exc:
            print_diagnostics(exc.diagnostics)
            return 2
    return 0


def _resume(path: Path) -> None:
    from fuzzydsl.tune.ga import run_ga

    # One more generation than the seed's run, so the resumed state is bred from as well.
    run_ga(_toy_cost, TOY_LOWER, TOY_UPPER, toy_settings(3), resume=path)  # type: ignore[arg-type]


def run_target(kind: str, path: Path, timeout: float = 0) -> Outcome:
    """Read the file `path` of `kind` the way the CLI does; never raises except Hang."""
    err = io.StringIO()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outcome = _run(kind, path, timeout, err)
    shown = tuple(sorted({f"{w.category.__name__}: {w.message} ({Path(w.filename).name}:"
                          f"{w.lineno})" for w in caught}))
    return dataclasses.replace(outcome, warnings=shown)


def _run(kind: str, path: Path, timeout: float, err: io.StringIO) -> Outcome:
    from fuzzydsl.sim.scenarios import load_scenarios
    from fuzzydsl.tune.settings import load_settings

    try:
        with watchdog(timeout):
            if kind == "fz":
                status = _cli(["compile", str(path)], err)
            elif kind == "scenario":
                status = _guarded(lambda: load_scenarios(path), err)
            elif kind == "settings":
                status = _guarded(lambda: load_settings(path), err)
            elif kind == "checkpoint":
                status = _guarded(lambda: _resume(path), err)
            else:  # an interchange file: import it, then compile what the import wrote
                out = path.with_name(path.stem + "-imported.fz")
                status = _cli(["import", str(path), "-o", str(out), "--force", "--from", kind],
                              err)
                if status == 0:
                    status = _cli(["compile", str(out)], err)
    except Exception as exc:  # the finding itself: any exception the CLI would not catch
        return Outcome(None, err.getvalue(), exc)
    return Outcome(status, err.getvalue())


# ---- judging an outcome ------------------------------------------------------------------

HEAD = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): (?:error|warning|note): ")
LINE_END = re.compile(r"\r\n|\r|\n")
YAML_LINE_END = re.compile("\r\n|[\r\n\x85\u2028\u2029]")


def source_lines(text: str, file: str = "") -> list[str]:
    """Lines as the language server protocol counts them: ends at \\n, \\r\\n or \\r only;
    a YAML file's as YAML does (NEL, LS and PS too: its parser's line numbers count them)."""
    return (YAML_LINE_END if file.endswith((".yaml", ".yml")) else LINE_END).split(text)


# The printer shows these as a space, so that the caret under them still lines up.
UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")


@dataclass(frozen=True)
class WrongLine:
    """A positioned message whose quoted source line is not the line it names."""

    message: str
    shown: str
    actual: str
    # "printer": what it shows is (a window of) line N as str.splitlines counts, the
    # printer's rule (the position may count lines so too); "position": the line number
    # is wrong under either rule.
    cause: str


def wrong_caret_lines(stderr: str, base: Path | None = None) -> list[WrongLine]:
    """Each positioned message of `stderr` whose quoted source line is not the line named."""
    from fuzzydsl.lang.diagnostics import MAX_SHOWN_LINE

    shown = stderr.split("\n")
    wrong = []
    for i, head in enumerate(shown[:-1]):
        m = HEAD.match(head)
        if m is None or not shown[i + 1].startswith("    "):
            continue
        file = Path(m["file"])
        if base is not None and not file.is_absolute():
            file = base / file
        try:
            text = file.read_bytes().decode("utf-8", errors="replace").removeprefix("\ufeff")
        except OSError:
            continue
        number = int(m["line"])
        actual = UNPRINTABLE.sub(" ", _line(source_lines(text, file.name), number))
        if len(actual) > MAX_SHOWN_LINE:
            continue  # shown as a window around the caret
        quoted = shown[i + 1][4:]
        if number == 1:
            quoted = quoted.removeprefix("\ufeff")  # shown as read, invisible on screen
        if quoted != actual:
            # `in`: the printer shows a window of a long line
            cause = "printer" if quoted in _line(text.splitlines(), number) else "position"
            wrong.append(WrongLine(head, quoted, actual, cause))
    return wrong


def _line(lines: list[str], number: int) -> str:
    return (lines[number - 1] if 1 <= number <= len(lines) else "").replace("\t", " ")


def verdict(outcome: Outcome) -> str:
    """accepted, error (clean), or traceback (also for a status or message out of rule)."""
    if outcome.exception is not None:
        return "traceback"
    if "Traceback (most recent call last)" in outcome.stderr:
        return "traceback"
    if outcome.status == 0:
        return "accepted"
    if outcome.status == 2 and "error: " in outcome.stderr:
        return "error"
    return "traceback"


def work_copy(dest: Path) -> Path:
    """A copy of the folders seeds live in, so a mutant's imports resolve beside it."""
    for folder in ("models", "tests/fixtures/valid", "tests/fixtures/formats", "docs/tutorial"):
        shutil.copytree(ROOT / folder, dest / folder, dirs_exist_ok=True)
    (dest / "work").mkdir(exist_ok=True)
    return dest


def write_mutant(work: Path, base: Seed, data: bytes, name: str = "mutant") -> Path:
    """The mutant written beside its seed in the work copy."""
    path = work / base.folder / f"{name}{SUFFIX[base.kind]}"
    path.write_bytes(data)
    return path
