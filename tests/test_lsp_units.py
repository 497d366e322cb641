"""The language server's pure parts: positions under the line rule, the missing-extra
message, and what the index and features say, without a client."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from fuzzydsl.cli.main import main
from fuzzydsl.editor.lsp.positions import LineIndex, utf16_length
from fuzzydsl.lang.lines import split_lines

TEXT = st.lists(st.sampled_from(["a", "é", "\U0001f600", "\n", "\r", "\r\n", "\x0b",
                                  "\u2028", " "]), max_size=40).map("".join)


@given(TEXT)
def test_offsets_and_positions_round_trip(text: str) -> None:
    index = LineIndex(text)
    lines = split_lines(text)
    for offset in range(len(text) + 1):
        line, col = index.position(offset)
        if offset < len(text) and text[offset - 1:offset + 1] == "\r\n":
            continue  # between \r and \n: no position of its own
        assert index.offset(line, col) == offset
    # Every line the project counts is one LSP line, its length in UTF-16 units.
    for n, ln in enumerate(lines):
        start = index.offset(n, 0)
        assert index.offset(n, 10**6) == start + len(ln)
        assert index.position(start + len(ln)) == (n, utf16_length(ln))


@given(TEXT, st.integers(0, 40), st.integers(0, 5), TEXT)
@example("a\rb", 2, 0, "\n")  # an \n typed after a line's \r: one break, \r\n
@example("a\rx\nb", 2, 1, "")  # the x between \r and \n deleted: the two lines join
def test_an_edited_index_is_the_index_of_the_edited_text(text: str, at: int, cut: int,
                                                         inserted: str) -> None:
    """Rescanning only the edited lines gives the line starts a full scan gives, whatever
    breaks the edit splits, joins (\r then \n) or inserts."""
    start = min(at, len(text))
    end = min(start + cut, len(text))
    edited = LineIndex.edited(LineIndex(text), start, end, inserted)
    new = text[:start] + inserted + text[end:]
    assert edited.text == new
    starts, i = [0], 0  # the line rule walked by hand: \r\n, \r or \n ends a line
    while i < len(new):
        i += 2 if new.startswith("\r\n", i) else 1
        if new[i - 1] in "\r\n":
            starts.append(i)
    assert edited.starts == starts


def test_a_character_outside_the_bmp_is_two_units() -> None:
    index = LineIndex("a\U0001f600b\nc")
    assert index.position(2) == (0, 3)
    assert index.offset(0, 3) == 2
    assert index.offset(1, 1) == 5
    assert index.position(5) == (1, 1)


def test_lsp_without_pygls_says_how_to_install_it(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "pygls" else real(name, *a))
    assert main(["lsp"]) == 2
    assert capsys.readouterr().err == (
        "fuzzydsl: error: `fuzzydsl lsp` needs pygls and lsprotocol: pip install '.[lsp]'\n")


def test_a_half_typed_table_gives_a_view_and_no_exception() -> None:
    pytest.importorskip("lark")
    from fuzzydsl.editor.lsp.analysis import view
    from fuzzydsl.editor.lsp.features import Names, completions, hover, symbols

    text = "consts s { A = 1 }\ntable T(x) : s {\n  x | P Q\n    | A"
    v = view(Path("half.fz").resolve(), text)
    names = Names.of([v.decls])
    for offset in range(len(text) + 1):
        hover(v, names, offset)
        completions(v, names, offset)
    assert [s[0] for s in symbols(v)] == ["s"]


def test_hover_on_the_hierarchys_system_constant_and_instance() -> None:
    from fuzzydsl.editor.lsp.analysis import analyse, view
    from fuzzydsl.editor.lsp.features import Names, hover

    root = Path(__file__).resolve().parent.parent / "models" / "khepera_hierarchy.fz"
    tree = analyse(root, {})
    text = root.read_text(encoding="utf-8")
    v = view(root, text)
    names = Names.of(tree.decls.values(), tree.slots)
    found = hover(v, names, text.index("const k_rep") + 6)
    assert found is not None and found[0] == "constant `khepera.k_rep` = 1, tunable [0, 2]"
    found = hover(v, names, text.index("  back      = flc_back") + 2)
    assert found is not None
    assert found[0] == "instance `back` of controller `flc_back`(I7: index, I8: index) -> " \
                       "(I: index_out), sugeno"
