"""fmt: golden pairs, every model of the project, generated models, and the CLI."""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzzydsl import api
from fuzzydsl.cli.main import main
from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.review.fmt import collect_comments, format_checked, format_text, lowered

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).parent / "fixtures" / "fmt"
MODELS = sorted((ROOT / "models").rglob("*.fz"))
GOLDEN = sorted(FIXTURES.glob("*.in.fz"))


def comment_texts(text: str) -> list[str]:
    """Every comment of a source, in order (what fmt must keep)."""
    return [c.text for c in collect_comments(text.split("\n"))]


def test_there_are_models_and_fixtures() -> None:
    assert len(MODELS) >= 5
    assert len(GOLDEN) >= 5


@pytest.mark.parametrize("src", GOLDEN, ids=lambda p: p.name.removesuffix(".in.fz"))
def test_golden_pair(src: Path) -> None:
    expected = src.with_name(src.name.replace(".in.fz", ".out.fz")).read_text()
    text = src.read_text()
    assert format_text(text, str(src)) == expected
    assert format_text(expected) == expected
    assert lowered(text, "x.fz") == lowered(expected, "x.fz")
    assert comment_texts(text) == comment_texts(expected)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ROOT)))
def test_models_keep_meaning_and_comments(path: Path) -> None:
    text = path.read_text()
    out = format_text(text, str(path))
    assert api.load(path).ir == api.load(path, text=out).ir
    assert format_text(out) == out
    assert comment_texts(out) == comment_texts(text)


def test_syntax_error_is_reported() -> None:
    with pytest.raises(FuzzyDslError) as info:
        format_text("input x [0, 1 {\n}\n", "bad.fz")
    diag = info.value.diagnostics[0]
    assert diag.code == "syntax"
    assert diag.span is not None and diag.span.line == 1


def test_comment_in_string_is_not_a_comment() -> None:
    out = format_text('import "a#b.fz"   # real\n')
    assert out == 'import "a#b.fz"  # real\n'


def test_minimal_parentheses_keep_associativity() -> None:
    src = "system s(a: x) -> (o: x) {\n  o = a - (b - c) - (d - e) * (f / (g / h))\n}\n"
    out = format_text(src)
    assert "o = a - (b - c) - (d - e) * (f / (g/h))" in out
    assert lowered(src, "x.fz") == lowered(out, "x.fz")


def test_unspaced_products_of_plain_operands() -> None:
    out = format_text("input x [-pi / 2, 2 * pi] {\n  A = gauss(pi / 6 * 2, 1)\n}\n")
    assert "input x [-pi/2, 2*pi] {" in out
    assert "A = gauss(pi/6 * 2, 1)" in out


def test_long_header_breaks_before_arrow() -> None:
    ports = ", ".join(f"input_number_{k}: v" for k in range(6))
    out = format_text(f"controller c({ports}) -> (o: w) {{ default 0 }}\n")
    first, second = out.splitlines()[:2]
    assert first == f"controller c({ports})"
    assert second == "    -> (o: w) {"


def test_format_checked_equals_format_text_on_models() -> None:
    text = (ROOT / "models" / "khepera_hierarchy.fz").read_text()
    assert format_checked(text) == format_text(text)


# ---- expressions generated at random -------------------------------------------------------

NAMES = st.sampled_from(["a", "b", "k_1", "pi"])
NUMBERS = st.sampled_from(["0", "1", "2.5", "1e3", "10"])


def _exprs() -> st.SearchStrategy[str]:
    leaf = st.one_of(NAMES, NUMBERS)

    def grow(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        binary = st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "^"]), inner).map(
            lambda t: f"({t[0]}) {t[1]} ({t[2]})")
        return st.one_of(
            binary,
            inner.map(lambda e: f"-({e})"),
            st.tuples(inner, inner).map(lambda t: f"max({t[0]}, {t[1]})"),
            inner.map(lambda e: f"s[({e})].v"),
            inner.map(lambda e: f"sum(({e}) for i in 1..3)"),
        )

    return st.recursive(leaf, grow, max_leaves=8)


@settings(max_examples=150, deadline=None)
@given(_exprs())
def test_expressions_print_back_to_the_same_tree(expr: str) -> None:
    src = f"system s(a: x) -> (o: x) {{\n  o = {expr}\n}}\n"
    out = format_text(src)
    assert lowered(src, "x.fz") == lowered(out, "x.fz")
    assert format_text(out) == out


# ---- whole models generated at random ------------------------------------------------------

SPACES = st.sampled_from([" ", "  ", "   ", "\t"])


@st.composite
def layouts(draw: st.DrawFn, words: list[str]) -> str:
    """Words joined by random spaces (the grammar ignores them)."""
    return "".join(w + draw(SPACES) for w in words).rstrip()


@st.composite
def gen_models(draw: st.DrawFn) -> str:
    """A small valid model as text: variables, constants, tables, controllers, comments."""
    lines: list[str] = []
    n_comment = 0

    def note() -> str:
        nonlocal n_comment
        if draw(st.booleans()):
            return ""
        n_comment += 1
        return f"{draw(SPACES)}# note {n_comment}"

    def blank() -> None:
        if draw(st.booleans()):
            lines.append("")

    sizes = {v: draw(st.integers(2, 4)) for v in ("x", "y", "z")}
    terms = {v: [f"{v.upper()}{k}" for k in range(n)] for v, n in sizes.items()}
    for v in ("x", "y", "z"):
        lo, hi = 0, draw(st.integers(1, 9)) * 10
        head = draw(layouts(["input", v, "[", f"{lo},", f"{hi}", "]", "{"]))
        lines.append(head + note())
        if draw(st.booleans()):
            lines.append(" ".join(terms[v]) + " = gauss_partition()" + note())
        else:
            step = hi / (len(terms[v]) - 1)
            for k, t in enumerate(terms[v]):
                if draw(st.booleans()):
                    args = f"{k * step:g}, {step * 0.6:g}"
                    shape = "gauss"
                else:
                    args = f"{k * step - step:g}, {k * step:g}, {k * step + step:g}"
                    shape = "tri"
                lines.append(draw(layouts([t, "=", f"{shape}({args})"])) + note())
        lines.append("}" + note())
        blank()
    lines.append("output o [0, 100]" + note())
    consts = [f"K{k}" for k in range(draw(st.integers(2, 4)))]
    lines.append("consts k {" + note())
    for c in consts:
        value = draw(st.integers(0, 100))
        tunable = " tunable [0, 100]" if draw(st.booleans()) else ""
        lines.append(draw(layouts([c, "=", f"{value}{tunable}"])) + note())
    lines.append("}")
    blank()

    def cell() -> str:
        label = draw(st.sampled_from(consts))
        return label + ("~" if draw(st.booleans()) else "")

    # A 2-input table, with or without pipes, ragged.
    pipe = draw(st.booleans())
    lines.append(f"table T(x, y) : k bounds [0, 100] {{{note()}")
    lines.append(draw(layouts(["x", "\\", "y", *(["|"] if pipe else []), *terms["y"]])))
    for r in terms["x"]:
        if draw(st.booleans()):
            lines.append(f"# row {r}")
        row = [r, *(["|"] if pipe else []), *(cell() for _ in terms["y"])]
        lines.append(draw(layouts(row)) + note())
    lines.append("}")
    blank()
    three = draw(st.booleans())
    if three:
        lines.append("table U(x, y, z) : k bounds [0, 100] {")
        lines.append(draw(layouts(["z", "\\", "x", "/", "y", "|",
                                   *(w for g in terms["x"] for w in (g, "|"))]))[:-1].rstrip())
        lines.append(draw(layouts(["|", *(w for _ in terms["x"]
                                          for w in (*terms["y"], "|"))]))[:-1].rstrip())
        for r in terms["z"]:
            groups = [w for _ in terms["x"] for w in (*(cell() for _ in terms["y"]), "|")]
            lines.append(draw(layouts([r, "|", *groups]))[:-1].rstrip() + note())
        lines.append("}")
        blank()
    and_op = draw(st.sampled_from(["product", "min"]))
    lines.append(draw(layouts(["controller", "c(x,", "y)", "->", "(o)", "{"])) + note())
    lines.append(f"and {and_op}" + note())
    lines.append(f"default {draw(st.integers(0, 9))}" + note())
    lines.append("o = table T" + note())
    lines.append("}")
    blank()
    if three:
        lines.append("controller c3(x, y, z) -> (o) { default 0 o = table U }")
    # A controller written rule by rule, with random conditions.
    lines.append("controller r(x, y) -> (o) {" + note())
    lines.append("default 0")
    lines.append("rules {")
    for _ in range(draw(st.integers(1, 4))):
        a = f"x is {draw(st.sampled_from(terms['x']))}"
        b = f"y is {'not ' if draw(st.booleans()) else ''}{draw(st.sampled_from(terms['y']))}"
        c = f"x is {draw(st.sampled_from(terms['x']))}"
        cond = draw(st.sampled_from([
            f"{a} and {b}", f"{a} or {b}", f"not ({a} or {b}) and {c}",
            f"({a} or {c}) and {b}", f"{a} or ({b} and {c})", f"(({a}))",
        ]))
        weight = f" weight {draw(st.sampled_from(['0.5', '1', '0.25']))}" if draw(
            st.booleans()) else ""
        then = draw(st.sampled_from([f"o = {draw(st.integers(0, 99))}",
                                     f"o = {draw(st.sampled_from(consts))}"]))
        lines.append(draw(layouts(["if", cond, "then", then + weight])) + note())
    lines.append("}")
    lines.append("}" + note())
    return "\n".join(lines) + "\n"


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(gen_models())
def test_generated_models_keep_meaning(tmp_path_factory: pytest.TempPathFactory,
                                       text: str) -> None:
    path = tmp_path_factory.getbasetemp() / "generated.fz"
    out = format_text(text)
    assert api.load(path, text=text).ir == api.load(path, text=out).ir
    assert format_text(out) == out
    assert comment_texts(out) == comment_texts(text)
    # Canonical: no trailing spaces, no tab, one newline at the end.
    assert not re.search(r"[ \t]\n", out)
    assert "\t" not in out
    assert out.endswith("}\n") or out.endswith("\n")


# ---- the command line ------------------------------------------------------------------------


MESSY = "input x [0,1] { A=gauss(0,0.5) }\n"
CLEAN = "input x [0, 1] {\n  A = gauss(0, 0.5)\n}\n"


def test_cli_prints_canonical_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "m.fz"
    p.write_text(MESSY)
    assert main(["fmt", str(p)]) == 0
    assert capsys.readouterr().out == CLEAN
    assert p.read_text() == MESSY


def test_cli_check_lists_files_that_would_change(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    messy, clean = tmp_path / "messy.fz", tmp_path / "clean.fz"
    messy.write_text(MESSY)
    clean.write_text(CLEAN)
    assert main(["fmt", "--check", str(messy), str(clean)]) == 1
    assert capsys.readouterr().out == f"would reformat {messy}\n"
    assert main(["fmt", "--check", str(clean)]) == 0
    assert messy.read_text() == MESSY


def test_cli_in_place_rewrites_and_keeps_the_mode(tmp_path: Path) -> None:
    p = tmp_path / "m.fz"
    p.write_text(MESSY)
    os.chmod(p, 0o640)
    assert main(["fmt", "--in-place", str(p)]) == 0
    assert p.read_text() == CLEAN
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o640
    assert [q.name for q in tmp_path.iterdir()] == ["m.fz"]  # no temporary file left


def test_cli_never_writes_a_file_with_syntax_errors(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    bad, good = tmp_path / "bad.fz", tmp_path / "good.fz"
    broken = "input x [0, 1 {\n  A=gauss(0,1)\n}\n"
    bad.write_text(broken)
    good.write_text(MESSY)
    assert main(["fmt", "--in-place", str(bad), str(good)]) == 2
    assert bad.read_text() == broken
    assert good.read_text() == CLEAN  # the good file is still formatted
    err = capsys.readouterr().err
    assert f"{bad}:1:15: error: unexpected" in err
    assert main(["fmt", "--check", str(bad)]) == 2


def test_cli_check_and_in_place_exclude_each_other(tmp_path: Path) -> None:
    p = tmp_path / "m.fz"
    p.write_text(MESSY)
    assert main(["fmt", "--check", "--in-place", str(p)]) == 2
    assert p.read_text() == MESSY


# A sign written against a number after a space, `(` or `|` stays on it: a table cell is
# one signed number (`-47.2`, never `- 47.2`), and an argument's sign may be either.
TOKEN = re.compile(r'"[^"\n]*"|(?<![\w)\].])[+-]?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?|\.\.|->|<=|>='
                   r'|[A-Za-z_]\w*|\S')


def _uncommented(text: str) -> str:
    """The code lines of a source, comments and blank lines dropped."""
    lines = [ln.split("#")[0].rstrip() for ln in text.splitlines()]
    return "\n".join(ln for ln in lines if ln.strip()) + "\n"


@settings(max_examples=20, deadline=None)
@given(st.sampled_from(MODELS), st.randoms(use_true_random=False))
def test_layout_does_not_matter(path: Path, rnd: object) -> None:
    import random

    assert isinstance(rnd, random.Random)
    code = _uncommented(path.read_text())
    respaced = "\n".join(
        rnd.choice(["", " ", "\t"]) + "".join(t + rnd.choice([" ", "  ", "\t "])
                                               for t in TOKEN.findall(line))
        for line in code.splitlines()) + "\n"
    assert format_text(respaced) == format_text(code)
