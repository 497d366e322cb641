"""`fuzzydsl eval`: CSV rows through a model, equal to the API; positioned errors; safe -o."""

from __future__ import annotations

import csv
import io
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl

TARGET = str(ROOT / "models" / "target_flc.fz")
HIERARCHY = str(ROOT / "models" / "khepera_hierarchy.fz")


@pytest.fixture(scope="module")
def target() -> fuzzydsl.CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(TARGET))


def _write(path: Path, text: str) -> str:
    path.write_text(text, encoding="utf-8", newline="")
    return str(path)


def _table(text: str) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def test_rows_equal_the_api_and_other_columns_pass_through(
        tmp_path: Path, target: fuzzydsl.CompiledModel) -> None:
    rng = np.random.default_rng(7)
    d = rng.uniform(-50, 750, 300).tolist()
    phi = rng.uniform(-2, 2, 300).tolist()
    lines = ["id,phi,note,d"] + [f"{i},{p!r},\"x,{i}\",{a!r}"
                                 for i, (a, p) in enumerate(zip(d, phi, strict=True))]
    data = _write(tmp_path / "data.csv", "\n".join(lines) + "\n")
    run = run_cli(["eval", TARGET, data])
    assert run.status == 0, run.stderr
    header, rows = _table(run.stdout)
    assert header == ["id", "phi", "note", "d", "VR", "VL"]
    expected = target.evaluate(d=d, phi=phi)
    got = np.array([[float(r[4]), float(r[5])] for r in rows])
    # The text is repr: it reads back to the very same floats.
    assert np.array_equal(got[:, 0], expected["VR"])
    assert np.array_equal(got[:, 1], expected["VL"])
    assert [r[:4] for r in rows] == [[str(i), repr(p), f"x,{i}", repr(a)]
                                     for i, (a, p) in enumerate(zip(d, phi, strict=True))]
    # The input rows come out as written, quotes included.
    assert run.stdout.splitlines()[1].startswith('0,' + repr(phi[0]) + ',"x,0",')


def test_small_chunks_give_the_same_file(tmp_path: Path) -> None:
    rows = "\n".join(f"{i * 7.5},{(i % 13 - 6) / 4}" for i in range(100))
    data = _write(tmp_path / "data.csv", "d,phi\n" + rows + "\n\n")
    whole = run_cli(["eval", TARGET, data])
    chunked = run_cli(["eval", TARGET, data, "--chunk-rows", "3"])
    assert whole.status == chunked.status == 0
    a, b = _table(whole.stdout), _table(chunked.stdout)
    assert a[0] == b[0] and len(a[1]) == len(b[1]) == 100  # the blank line is no row
    assert [r[:2] for r in a[1]] == [r[:2] for r in b[1]]
    # Equal to the last bits or nearly: the evaluator's single-sample path (a chunk of one
    # row) may round differently from the batched one.
    np.testing.assert_allclose(np.array(a[1], dtype=float), np.array(b[1], dtype=float),
                               rtol=1e-13, atol=0)


def test_an_observed_output_column_gets_a_predicted_twin(tmp_path: Path,
                                                         target: fuzzydsl.CompiledModel) -> None:
    data = _write(tmp_path / "data.csv", "d,phi,VR\n100,0.5,42\n")
    header, rows = _table(run_cli(["eval", TARGET, data]).stdout)
    assert header == ["d", "phi", "VR", "VR.predicted", "VL"]
    assert rows[0][2] == "42"
    assert float(rows[0][3]) == target.evaluate(d=100.0, phi=0.5)["VR"][0]


def test_a_system_reads_indexed_columns(tmp_path: Path) -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load(HIERARCHY))
    rng = np.random.default_rng(3)
    n = 20
    values = {"d_t": rng.uniform(0, 700, n), "phi_t": rng.uniform(-1.5, 1.5, n),
              "d_o": rng.uniform(0, 300, (n, 8)), "phi_o": rng.uniform(-3, 3, (n, 8))}
    names = ["d_t", "phi_t"] + [f"d_o[{i}]" for i in range(1, 9)] + \
        [f"phi_o[{i}]" for i in range(1, 9)]
    cols = np.column_stack([values["d_t"], values["phi_t"], values["d_o"], values["phi_o"]])
    text = ",".join(names) + "\n" + "\n".join(",".join(map(repr, r)) for r in cols.tolist())
    run = run_cli(["eval", HIERARCHY, _write(tmp_path / "s.csv", text + "\n")])
    assert run.status == 0, run.stderr
    header, rows = _table(run.stdout)
    expected = compiled.evaluate(**values)
    outputs = list(compiled.main_evaluator().outputs)
    assert header == names + outputs
    for k, o in enumerate(outputs):
        assert np.array_equal([float(r[len(names) + k]) for r in rows], expected[o])


def test_every_bad_cell_is_reported_at_its_line_and_column(tmp_path: Path) -> None:
    data = _write(tmp_path / "bad.csv", "d,phi,note\n120,abc,a\n1,2\n5,6,7\nxx,1,2\n")
    run = run_cli(["eval", TARGET, data, "--chunk-rows", "2"])
    assert run.status == 2
    assert run.stdout == ""  # nothing half-written
    assert run.stderr == (
        f"{data}:2:5: error: 'abc' is not a number in column 'phi'\n"
        "    120,abc,a\n"
        "        ^~~\n"
        f"{data}:3:1: error: this row has 2 fields; the header has 3\n"
        "    1,2\n"
        "    ^\n"
        f"{data}:5:1: error: 'xx' is not a number in column 'd'\n"
        "    xx,1,2\n"
        "    ^~\n")


def test_a_missing_column_is_named_with_a_guess(tmp_path: Path) -> None:
    data = _write(tmp_path / "d.csv", "d,ph\n1,2\n")
    run = run_cli(["eval", TARGET, data])
    assert run.status == 2
    assert run.stderr.splitlines()[0] == (
        f"{data}:1:1: error: the header has no column 'phi'; the model reads 'd', 'phi'")
    assert run.stderr.splitlines()[-1] == "  hint: did you mean 'ph' for 'phi'?"


@pytest.mark.parametrize(("text", "message"), [
    ("", "1:1: error: the data file has no header row naming its columns"),
    ("d,phi,d\n", "1:7: error: column 'd' appears twice in the header"),
    ("d,phi\n1,1\n\xff,1\n", "3:1: error: not valid UTF-8 text"),
    ("d,phi\n1,1\n2,\"3\n", "3:1: error: not a valid CSV row (unexpected end of data)"),
    ("d,phi\n1,1,2\n", "2:1: error: this row has 3 fields; the header has 2"),
])
def test_broken_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "x.csv"
    path.write_bytes(text.encode("latin-1"))
    run = run_cli(["eval", TARGET, str(path)])
    assert run.status == 2
    assert run.stderr.startswith(f"{path}:{message}"), run.stderr
    assert "Traceback" not in run.stderr


LONE_CR = "error: a carriage return (\\r) not followed by \\n: lines end at \\n or \\r\\n"


@pytest.mark.parametrize(("text", "line", "column", "quoted"), [
    ("d,phi\r1,1\r", 1, 6, "d,phi"),  # old Mac line ends
    ("d,phi\n1,1\r2,1\n", 2, 4, "1,1"),
    ("d,phi\n\"a\rb\",1\r3,4\n", 2, 8, '"a\rb",1'),  # the quoted one is part of the cell
])
def test_a_lone_carriage_return_is_named_and_its_line_quoted_up_to_it(
    tmp_path: Path, text: str, line: int, column: int, quoted: str
) -> None:
    # This was "not a valid CSV header (new-line character seen in unquoted field - do you
    # need to open the file in universal-newline mode?)" at column 1, quoting two lines.
    path = tmp_path / "x.csv"
    path.write_bytes(text.encode())
    run = run_cli(["eval", TARGET, str(path)])
    assert run.status == 2
    assert run.stderr.splitlines()[0] == f"{path}:{line}:{column}: {LONE_CR}"
    shown = quoted.replace("\r", " ")  # the printer shows a control character as a space
    assert run.stderr.splitlines()[1:3] == [f"    {shown}", " " * (4 + column - 1) + "^"]


def test_empty_cells_are_refused_under_the_default_nan_policy(tmp_path: Path) -> None:
    data = _write(tmp_path / "n.csv", "d,phi\n1,2\n\n3,\n")
    run = run_cli(["eval", TARGET, data])
    assert (run.status, run.stdout) == (2, "")
    assert run.stderr == (
        f"{data}:4:1: error: input 'phi' is missing (NaN) and controller 'target' has NaN "
        "policy `error`\n"
        "    3,\n"
        "    ^\n"
        "  hint: declare `nan default` or `nan ignore` in the controller to accept NaN "
        "inputs\n")


def test_empty_cells_follow_a_declared_nan_policy(tmp_path: Path) -> None:
    shutil.copytree(ROOT / "models", tmp_path / "models")
    model = tmp_path / "models" / "target_flc.fz"
    model.write_text(model.read_text().replace("  default 0 ", "  nan default\n  default 0 "))
    compiled = fuzzydsl.compile(fuzzydsl.load(model))
    data = _write(tmp_path / "n.csv", "d,phi\n100,\nNA,0.5\n100,0.5\n")
    run = run_cli(["eval", str(model), data])
    assert run.status == 0, run.stderr
    _header, rows = _table(run.stdout)
    expected = compiled.evaluate(d=[100.0, 100.0], phi=[0.5, 0.5])
    # A NaN in either input gives each output its default (0); the full row is evaluated.
    assert [float(r[2]) for r in rows] == [0.0, 0.0, expected["VR"][1]]


def test_the_output_never_lands_on_an_input_or_an_existing_file(tmp_path: Path) -> None:
    data = _write(tmp_path / "d.csv", "d,phi\n1,2\n")
    before = Path(data).read_bytes()
    run = run_cli(["eval", TARGET, data, "-o", data, "--force"])
    assert (run.status, run.stderr) == (
        2, f"fuzzydsl: error: -o '{data}' would overwrite the data file '{data}', which this "
        "command reads; choose another file\n")
    assert Path(data).read_bytes() == before
    out = tmp_path / "out.csv"
    out.write_text("keep")
    run = run_cli(["eval", TARGET, data, "-o", str(out)])
    assert run.status == 2 and out.read_text() == "keep"
    assert run_cli(["eval", TARGET, data, "-o", str(out), "--force"]).status == 0
    assert out.read_text().splitlines()[0] == "d,phi,VR,VL"


def test_stdin_to_stdout() -> None:
    proc = subprocess.run([sys.executable, "-m", "fuzzydsl", "eval", TARGET, "-"],
                          input=b"d,phi\n100,0.25\n", capture_output=True, cwd=ROOT,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.decode().splitlines()[0] == "d,phi,VR,VL"


@pytest.mark.parametrize(("argv", "message"), [
    (["--chunk-rows", "0"], "argument --chunk-rows: 0 is outside 1..10000000"),
    (["--chunk-rows", "x"], "argument --chunk-rows: 'x' is not a whole number"),
    (["--controller", "targt"], "no controller 'targt' in "),
    (["-o", "DATA/out.csv"], "is not a folder"),
    (["-o", "."], "is a folder"),
])
def test_bad_options(tmp_path: Path, argv: list[str], message: str) -> None:
    data = _write(tmp_path / "d.csv", "d,phi\n1,2\n")
    run = run_cli(["eval", TARGET, data, *(a.replace("DATA", data) for a in argv)])
    assert run.status == 2 and run.stdout == ""
    assert message in run.stderr.strip().splitlines()[-1], run.stderr
    assert "Traceback" not in run.stderr


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-4, 4)), min_size=1, max_size=40))
def test_any_numbers_round_trip_to_the_api(rows: list[tuple[float, float]]) -> None:
    compiled = _TARGET_CACHE.setdefault("m", fuzzydsl.compile(fuzzydsl.load(TARGET)))
    text = "d,phi\n" + "".join(f"{a!r},{b!r}\n" for a, b in rows)
    from fuzzydsl.data.columns import evaluator_for
    from fuzzydsl.data.csv_table import DataReader

    ev = evaluator_for(compiled, None, "numpy")
    reader = DataReader(io.BytesIO(text.encode()), "mem.csv", ev.columns)
    (chunk,) = list(reader.chunks())
    a = np.array(rows)
    expected = compiled.evaluate(d=a[:, 0], phi=a[:, 1])
    assert np.array_equal(chunk.columns, a)
    assert np.array_equal(ev.run(chunk.columns, None)[:, 0], expected["VR"])


_TARGET_CACHE: dict[str, fuzzydsl.CompiledModel] = {}
