"""Character offsets to LSP positions and back.

LSP counts a line's characters in UTF-16 code units (a character outside the BMP is two)
and ends lines at \\n, \\r\\n or \\r: the project's own rule (`lines.LINE_BREAK`), so that
a line number is the same in the editor and in `fuzzydsl compile`.
"""

from __future__ import annotations

from bisect import bisect_right

from ...lang.lines import LINE_BREAK, line_starts


def utf16_length(text: str) -> int:
    """How many UTF-16 code units `text` takes."""
    if text.isascii():
        return len(text)
    return len(text) + sum(1 for ch in text if ord(ch) > 0xFFFF)


class LineIndex:
    """Where each line of one text starts; converts offsets and (line, UTF-16 column)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.starts = line_starts(text)

    @classmethod
    def edited(cls, old: LineIndex, start: int, end: int, inserted: str) -> LineIndex:
        """The index of `old`'s text with [start, end) replaced by `inserted`, rescanning
        only the lines the edit touches (a keystroke in a 10 MB text costs no full scan)."""
        text = old.text[:start] + inserted + old.text[end:]
        new = cls.__new__(cls)
        new.text = text
        # From the line before the edit's (an inserted \n may join that line's \r into a
        # \r\n); lines starting two characters past its end keep their breaks, shifted.
        first = max(0, bisect_right(old.starts, start) - 2)
        after = bisect_right(old.starts, end + 1)
        shift = len(inserted) - (end - start)
        tail = [s + shift for s in old.starts[after:]]
        stop = tail[0] if tail else len(text)
        mid = [m.end() for m in LINE_BREAK.finditer(text, old.starts[first], stop)]
        if tail and mid and mid[-1] == tail[0]:
            mid.pop()
        new.starts = [*old.starts[:first + 1], *mid, *tail]
        return new

    def line_end(self, line: int) -> int:
        """The offset just past the last character of `line` (its break excluded)."""
        if line + 1 >= len(self.starts):
            return len(self.text)
        end = self.starts[line + 1]
        if self.text[end - 1] == "\n" and end >= 2 and self.text[end - 2] == "\r":
            return end - 2
        return end - 1

    def offset(self, line: int, character: int) -> int:
        """The offset of a 0-based LSP position, clamped into the text."""
        if line < 0:
            return 0
        if line >= len(self.starts):
            return len(self.text)
        start, end = self.starts[line], self.line_end(line)
        chunk = self.text[start:end]
        if chunk.isascii():
            return start + max(0, min(character, len(chunk)))
        units = 0
        for i, ch in enumerate(chunk):
            if units >= character:
                return start + i
            units += 2 if ord(ch) > 0xFFFF else 1
        return end

    def position(self, offset: int) -> tuple[int, int]:
        """The 0-based (line, UTF-16 column) of `offset`, clamped into the text."""
        offset = max(0, min(offset, len(self.text)))
        line = bisect_right(self.starts, offset) - 1
        return line, utf16_length(self.text[self.starts[line]:offset])

    def end(self) -> tuple[int, int]:
        """The position just past the last character."""
        return self.position(len(self.text))
