"""Semantic tokens: every word, number, comment and operator of a file, classified.

The text is scanned as the grammar's lexer scans it (comments, strings, numbers, words,
operators); a word the parse tree holds as a name is classified by what it names
(`index.target_at`: a term in a table header, a constant in a cell...), a keyword by the
keyword list. A text that does not parse still gets its keywords, numbers and comments.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from lark import Token

from ...lang.membership import PARTITIONS, SHAPES
from .analysis import FileView
from .features import KEYWORDS, Names
from .index import target_at
from .positions import LineIndex, utf16_length

# The legend, in the order the server announces it: a token's type is its index here.
TOKEN_TYPES = ("keyword", "variable", "term", "constant", "table", "controller", "number",
               "comment", "operator", "string", "function", "parameter")
TYPE_INDEX = {name: i for i, name in enumerate(TOKEN_TYPES)}

# What each target kind of `index.Target` is shown as.
KIND_TYPES = {"variable": "variable", "term": "term", "const": "constant",
              "const_set": "constant", "sys_const": "constant", "table": "table",
              "controller": "controller", "system": "controller", "shape": "function",
              "port": "parameter", "sys_port": "parameter", "instance": "parameter"}

_SCAN = re.compile(r"""
    (?P<comment>\#[^\r\n]*)
  | (?P<string>"[^"\r\n]*")
  | (?P<number>(?<![A-Za-z_0-9])\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)
  | (?P<word>[A-Za-z_][A-Za-z_0-9]*)
  | (?P<operator>->|\.\.|[\\|~=+\-*/^%.])
""", re.VERBOSE)
_WORDS = frozenset(KEYWORDS)
_SHAPES = frozenset([*SHAPES, *PARTITIONS])


def _names_in_tree(view: FileView, names: Names) -> dict[int, str]:
    """Token type of each name the parse tree holds, by start offset."""
    out: dict[int, str] = {}
    if view.tree is None:
        return out
    for tok in view.tree.scan_values(lambda t: isinstance(t, Token) and t.type == "NAME"):
        at = tok.start_pos or 0
        target = target_at(view.tree, view.decls, at, view.extents)
        if target is None:
            continue
        kind = KIND_TYPES.get(target.kind)
        if target.kind == "cell" and target.table is not None:
            value_set = target.table.value_set or ""
            kind = "constant" if value_set in names.const_sets or not value_set else "term"
        if kind is not None:
            out[at] = kind
    return out


def classify(view: FileView, names: Names) -> Iterator[tuple[int, int, str]]:
    """(start, end, token type) of each token of the view's text, in order."""
    text = view.text
    bom = 1 if text.startswith("\ufeff") else 0  # tree offsets skip it
    named = _names_in_tree(view, names)
    for m in _SCAN.finditer(text):
        group = m.lastgroup or ""
        if group != "word":
            yield m.start(), m.end(), group
            continue
        word = m.group()
        kind = named.get(m.start() - bom)
        if kind is None:
            if word in _WORDS:
                kind = "keyword"
            elif word in _SHAPES and text[m.end():m.end() + 1] == "(":
                kind = "function"
        if kind is not None:
            yield m.start(), m.end(), kind


def encode(text: str, tokens: Iterator[tuple[int, int, str]]) -> list[int]:
    """LSP's relative encoding: (line delta, start delta, length, type, modifiers) each."""
    lines = LineIndex(text)
    data: list[int] = []
    last_line = last_col = 0
    for start, end, kind in tokens:
        line, col = lines.position(start)
        length = utf16_length(text[start:end])
        data += [line - last_line, col - last_col if line == last_line else col, length,
                 TYPE_INDEX[kind], 0]
        last_line, last_col = line, col
    return data
