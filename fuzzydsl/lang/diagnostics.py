"""Source spans, diagnostics, and the one error type every stage raises.

Every stage appends to a `DiagnosticSink`; the caller decides when to stop.
The CLI prints every diagnostic as ``file:line:col: severity: message`` followed
by the offending source line and a caret under the span, then exits with 2.
"""

from __future__ import annotations

import difflib
import os
import re
import stat
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Protocol

from pydantic import BaseModel, ConfigDict

from .lines import rule_for, split_lines


class Mark(Protocol):
    """A position as PyYAML's `Mark` gives it: 0-based line, column and offset."""

    line: int
    column: int
    index: int


class Span(BaseModel):
    """A region of one source file; 1-based line/column, 0-based character offsets."""

    model_config = ConfigDict(frozen=True)

    file: str
    line: int
    column: int
    end_line: int
    end_column: int
    start: int
    end: int

    @staticmethod
    def point(file: str, line: int = 1, column: int = 1, offset: int = 0) -> Span:
        """A zero-width span (used where only a position is known)."""
        return Span(
            file=file, line=line, column=column, end_line=line, end_column=column + 1,
            start=offset, end=offset + 1,
        )

    @staticmethod
    def from_marks(file: str, start: Mark, end: Mark) -> Span:
        """The span between two YAML marks, at least one character wide."""
        return Span(
            file=file, line=start.line + 1, column=start.column + 1, end_line=end.line + 1,
            end_column=end.column + 1, start=start.index, end=max(end.index, start.index + 1),
        )

    def to(self, other: Span) -> Span:
        """The span from the start of this one to the end of `other`."""
        return Span(
            file=self.file, line=self.line, column=self.column, end_line=other.end_line,
            end_column=other.end_column, start=self.start, end=other.end,
        )


class Severity(StrEnum):
    ERROR = "error"
    WARNING = "warning"
    NOTE = "note"


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in a model, with a stable code for tests and tools."""

    severity: Severity
    code: str
    message: str
    span: Span | None
    hint: str | None = None


class FuzzyDslError(Exception):
    """Raised at a stage boundary when the sink holds errors; carries all of them."""

    def __init__(self, diagnostics: Sequence[Diagnostic]) -> None:
        self.diagnostics = list(diagnostics)
        first = self.diagnostics[0] if self.diagnostics else None
        super().__init__(first.message if first else "fuzzydsl error")


@dataclass
class DiagnosticSink:
    """Collects diagnostics from every check; deduplicates identical reports."""

    items: list[Diagnostic] = field(default_factory=list)

    def error(self, code: str, message: str, span: Span | None, hint: str | None = None) -> None:
        self._add(Diagnostic(Severity.ERROR, code, message, span, hint))

    def warning(self, code: str, message: str, span: Span | None, hint: str | None = None) -> None:
        self._add(Diagnostic(Severity.WARNING, code, message, span, hint))

    def _add(self, diag: Diagnostic) -> None:
        diag = Diagnostic(diag.severity, diag.code, shorten_names(diag.message), diag.span,
                          shorten_names(diag.hint) if diag.hint else diag.hint)
        if diag not in self.items:
            self.items.append(diag)

    def extend(self, diags: Iterable[Diagnostic]) -> None:
        for d in diags:
            self._add(d)

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.items if d.severity is Severity.ERROR]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.items if d.severity is Severity.WARNING]

    def raise_if_errors(self) -> None:
        if self.errors:
            raise FuzzyDslError(self.sorted())

    def sorted(self) -> list[Diagnostic]:
        return sorted(self.items, key=_sort_key)


MAX_SHOWN_NAME = 80
_LONG_NAME = re.compile(f"[A-Za-z_0-9]{{{MAX_SHOWN_NAME + 1},}}")


def shorten_names(text: str) -> str:
    """`text` with every name longer than MAX_SHOWN_NAME cut: a 1 MB name is not echoed."""
    return _LONG_NAME.sub(lambda m: f"{m.group()[:40]}...({len(m.group())} characters)",
                          text)


def _sort_key(d: Diagnostic) -> tuple[str, int, int]:
    if d.span is None:
        return ("", 0, 0)
    return (d.span.file, d.span.line, d.span.column)


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """A 'did you mean X?' hint when a close name exists (never `name` itself)."""
    close = close_name(name, candidates)
    return f"did you mean '{close}'?" if close else None


def close_name(name: str, candidates: Iterable[str]) -> str | None:
    """The candidate closest to `name`, if close enough; `name` itself is no suggestion."""
    if len(name) > MAX_NAME_FOR_MATCHING:  # difflib is quadratic: a 1 MB name takes minutes
        return None
    others = [c for c in candidates if c != name]
    close = difflib.get_close_matches(name, others, n=1, cutoff=0.6)
    return close[0] if close else None


MAX_NAME_FOR_MATCHING = 200


MAX_SHOWN_LINE = 200
# Shown as a space under which the caret still lines up: a tab, or a control or separator
# character that a terminal would act on (a vertical tab moves the cursor down).
_UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")


class SourceCache:
    """Source texts by file name, so diagnostics can quote the offending line."""

    def __init__(self) -> None:
        self._texts: dict[str, str] = {}
        self._lines: dict[str, list[str]] = {}

    def add(self, file: str, text: str) -> None:
        self._texts[file] = text
        self._lines.pop(file, None)

    def text(self, file: str) -> str | None:
        """The whole text of `file`, if it was loaded."""
        return self._texts.get(file)

    def line(self, file: str, line: int) -> str | None:
        lines = self._lines.get(file)
        if lines is None:
            text = self._texts.get(file)
            if text is None:
                try:
                    # Never a pipe or device: quoting a line must not block or never end.
                    if not stat.S_ISREG(os.stat(file).st_mode):
                        return None
                    # Bytes, not read_text(): its newline translation is not our line rule.
                    text = Path(file).read_bytes().decode("utf-8", errors="replace")
                except (OSError, ValueError):
                    return None
                self._texts[file] = text
            lines = self._lines[file] = split_lines(text, rule_for(file))
        if 1 <= line <= len(lines):
            return lines[line - 1]
        return ""


def render(diag: Diagnostic, sources: SourceCache | None = None) -> str:
    """Format one diagnostic as ``file:line:col: severity: message`` plus source and caret."""
    if diag.span is None:
        head = f"fuzzydsl: {diag.severity.value}: {diag.message}"
        return head + (f"\n  hint: {diag.hint}" if diag.hint else "")
    s = diag.span
    out = [f"{s.file}:{s.line}:{s.column}: {diag.severity.value}: {diag.message}"]
    src = (sources or SourceCache()).line(s.file, s.line)
    if src is not None:
        src = _UNPRINTABLE.sub(" ", src)
        start = s.column - 1
        # A 10 MB line must not be printed whole: show a window around the caret.
        offset = 0
        if len(src) > MAX_SHOWN_LINE:
            offset = max(0, start - MAX_SHOWN_LINE // 2)
            src = src[offset : offset + MAX_SHOWN_LINE]
        width = 1
        if s.end_line == s.line:
            width = max(1, s.end_column - s.column)
        caret_col = max(0, min(start - offset, len(src)))
        width = max(1, min(width, len(src) - caret_col)) if src else 1
        out.append("    " + src)
        out.append("    " + " " * caret_col + "^" + "~" * (width - 1))
    if diag.hint:
        out.append(f"  hint: {diag.hint}")
    return "\n".join(out)


MAX_REPORTED = 50


def render_all(diags: Sequence[Diagnostic], sources: SourceCache | None = None) -> str:
    """Render every diagnostic (capped), errors and warnings in source order."""
    ordered = sorted(diags, key=_sort_key)
    shown = ordered[:MAX_REPORTED]
    text = "\n".join(render(d, sources) for d in shown)
    if len(ordered) > MAX_REPORTED:
        more = len(ordered) - MAX_REPORTED
        text += f"\nfuzzydsl: note: {more} more diagnostic{'' if more == 1 else 's'} not shown"
    return text
