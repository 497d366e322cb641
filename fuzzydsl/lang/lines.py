"""The one rule for where a line of model source ends, shared by every stage.

A line ends at `\\n`, `\\r\\n` or a lone `\\r` (the Language Server Protocol's rule, so that
an editor and the compiler agree on every line number) and at nothing else: not at the
vertical tab, form feed, file/group/record separators, NEL or the Unicode line and
paragraph separators that `str.splitlines()` also breaks at. So source text is never split
with `str.splitlines()`: the lexer, the spans and the diagnostics printer all use this.
"""

from __future__ import annotations

import re
from bisect import bisect_right

LINE_BREAK = re.compile(r"\r\n|\r|\n")
# YAML (scenario and settings files) also breaks lines at NEL, LS and PS: PyYAML's marks,
# and so the positions of their diagnostics, count those.
YAML_LINE_BREAK = re.compile("\r\n|[\r\n\x85\u2028\u2029]")
_LONE_CR = re.compile(r"\r(?!\n)")


def split_lines(text: str, rule: re.Pattern[str] = LINE_BREAK) -> list[str]:
    """The lines of `text`, without their line breaks (a final break opens no extra line)."""
    lines = rule.split(text)
    if len(lines) > 1 and lines[-1] == "":
        lines.pop()
    return lines


def rule_for(file: str) -> re.Pattern[str]:
    """The line rule of a file, by its name: YAML's for .yaml/.yml, else ours."""
    return YAML_LINE_BREAK if file.lower().endswith((".yaml", ".yml")) else LINE_BREAK


def line_starts(text: str) -> list[int]:
    """The offset where each line begins (the first is 0)."""
    return [0, *(m.end() for m in LINE_BREAK.finditer(text))]


def position(text: str, offset: int, starts: list[int] | None = None) -> tuple[int, int]:
    """The 1-based (line, column) of character `offset` of `text`."""
    starts = line_starts(text) if starts is None else starts
    line = bisect_right(starts, offset)
    return line, offset - starts[line - 1] + 1


def lf_only(text: str) -> str:
    """`text` with every lone `\\r` turned into `\\n`: the same length, the same offsets.

    lark counts lines at `\\n` only; fed this text, its line numbers follow LINE_BREAK.
    """
    return _LONE_CR.sub("\n", text)
