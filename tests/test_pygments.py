"""The Pygments lexer: no error token on any bundled model or valid fixture, every
character covered, the grammar's keywords known, and registered by name."""

from __future__ import annotations

import re
import tomllib
from importlib import import_module
from pathlib import Path

import pytest

pytest.importorskip("pygments", reason="the lexer needs pygments")

from pygments.token import Error, Keyword

from fuzzydsl.editor.pygments_lexer import FzLexer

ROOT = Path(__file__).resolve().parent.parent
FILES = sorted([*(ROOT / "models").rglob("*.fz"), *(ROOT / "tests/fixtures/valid").rglob("*.fz")])


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_error_token_and_every_character_covered(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    tokens = list(FzLexer().get_tokens_unprocessed(text))
    assert [v for _, t, v in tokens if t is Error] == []
    assert "".join(v for _, _, v in tokens) == text


def test_the_grammars_keywords_are_keywords() -> None:
    grammar = (ROOT / "fuzzydsl" / "lang" / "fz.lark").read_text(encoding="utf-8")
    words = set(re.findall(r'"([a-z]+)"', grammar))
    for word in words:
        kinds = [t for _, t, _ in FzLexer().get_tokens_unprocessed(word)]
        assert kinds and kinds[0] in Keyword, word


def test_a_stray_character_is_an_error_token() -> None:
    kinds = [(t, v) for _, t, v in FzLexer().get_tokens_unprocessed("input x @ [0, 1]")]
    assert (Error, "@") in kinds


def test_registered_through_the_entry_point() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    target = meta["project"]["entry-points"]["pygments.lexers"]["fz"]
    module, _, name = target.partition(":")
    assert getattr(import_module(module), name) is FzLexer
