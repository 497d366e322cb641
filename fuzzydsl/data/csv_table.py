"""Data files: CSV tables of a model's inputs (and observed outputs), read in chunks.

A data file has a header row naming its columns. The columns a model reads are parsed as
numbers; every other column is carried through as it was written. Rows are read
`chunk_rows` at a time, so a file larger than memory streams through in bounded memory.
Bad cells are reported at the file, line and column of the cell, every one in the file
(the printer caps them), never as a traceback.

    with DataReader.open("data.csv", ["d", "phi"]) as reader:
        for chunk in reader.chunks():
            chunk.columns   # (rows, 2) float array of d and phi
            chunk.lines     # each row's text as read (without its line end)

Lines end at "\\n" or "\\r\\n". Quoted fields (with commas or line ends inside) are read as
CSV quotes them; a row of unquoted numbers takes NumPy's C parser, cell by cell reading is
kept for the rows that need a message.
"""

from __future__ import annotations

import codecs
import csv
import math
import os
import stat
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from itertools import islice
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from ..lang.diagnostics import Diagnostic, Severity, SourceCache, Span, did_you_mean

F64 = NDArray[np.float64]

CHUNK_ROWS = 1 << 16
# Cells the numeric columns read as a missing value (NaN, which then follows the model's
# NaN policy). "nan" itself is a number to NumPy and to float().
MISSING = frozenset({"", "na", "NA", "n/a", "N/A"})
# A name or cell longer than this is shortened in messages (a 1 MB cell must not be echoed).
MAX_SHOWN = 60


@dataclass(frozen=True)
class Chunk:
    """Up to `chunk_rows` rows: their text as read and the model's columns as floats."""

    lines: list[str]  # each row's text, without its line end
    columns: F64  # (len(lines), len(names))
    first_line: int  # the file line of the chunk's first line
    # each row's file line, where rows are not one a line from first_line on
    line_numbers: tuple[int, ...] | None = None

    def line_of(self, row: int) -> int:
        """The file line where row `row` of the chunk starts."""
        return self.line_numbers[row] if self.line_numbers else self.first_line + row


class DataError(Exception):
    """Problems found in a data file, as positioned diagnostics."""

    def __init__(self, diagnostics: list[Diagnostic], lines: dict[int, str] | None = None
                 ) -> None:
        super().__init__(diagnostics)
        self.diagnostics = diagnostics
        self.lines = lines or {}  # the text of the lines the diagnostics point at


def _short(text: str) -> str:
    return text if len(text) <= MAX_SHOWN else text[: MAX_SHOWN - 3] + "..."


def _error(file: str, line: int, column: int, message: str, width: int = 1,
           hint: str | None = None) -> Diagnostic:
    span = Span(file=file, line=line, column=column, end_line=line,
                end_column=column + max(1, width), start=0, end=0)
    return Diagnostic(Severity.ERROR, "data", message, span, hint)


def _one(message: str) -> DataError:
    return DataError([Diagnostic(Severity.ERROR, "data", message, None)])


def field_columns(line: str, delimiter: str = ",") -> list[int]:
    """The 1-based character column where each field of a CSV line starts."""
    starts = [1]
    quoted = False
    for i, ch in enumerate(line):
        if ch == '"':
            quoted = not quoted
        elif ch == delimiter and not quoted:
            starts.append(i + 2)
    return starts


class DataReader:
    """A CSV data file opened for chunked reading of the named numeric columns."""

    def __init__(self, stream: BinaryIO, file: str, names: Sequence[str], *,
                 chunk_rows: int = CHUNK_ROWS, size: int | None = None,
                 optional: Sequence[str] = ()) -> None:
        self.file = file
        self.names = tuple(names)
        self._optional = tuple(n for n in optional if n not in self.names)
        self.chunk_rows = chunk_rows
        self.size = size  # bytes, when known: for a progress bar
        self.bytes_read = 0
        self.rows_read = 0
        self.errors: list[Diagnostic] = []
        # The text of each line an error points at, for the caret under it (the file may
        # be standard input, or too large to read again).
        self.error_lines: dict[int, str] = {}
        self._stream = stream
        self._next_line = 1
        self.header_line, self.header, self.index = self._read_header()

    @classmethod
    def open(cls, path: str, names: Sequence[str], *, chunk_rows: int = CHUNK_ROWS,
             optional: Sequence[str] = ()) -> DataReader:
        """Open `path` ('-' for standard input) to read the columns `names` and those of
        `optional` that the header has (they follow `names` in `self.names`); a missing or
        unreadable file, or a missing column of `names`, is an error."""
        if path == "-":
            return cls(sys.stdin.buffer, "<stdin>", names, chunk_rows=chunk_rows,
                       optional=optional)
        try:
            mode = os.stat(path).st_mode
            # A named pipe is a stream like stdin; a folder or a device is not data.
            if not (stat.S_ISREG(mode) or stat.S_ISFIFO(mode)):
                raise _one(f"cannot read '{path}': not a file")
            raw = open(path, "rb")  # noqa: SIM115 (closed by close())
        except FileNotFoundError:
            raise _one(f"cannot read '{path}': no such file") from None
        except OSError as exc:
            raise _one(f"cannot read '{path}': {exc.strerror or exc}") from None
        try:
            return cls(raw, path, names, chunk_rows=chunk_rows, optional=optional,
                       size=os.fstat(raw.fileno()).st_size if stat.S_ISREG(mode) else None)
        except BaseException:
            raw.close()
            raise

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> DataReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- reading lines --------------------------------------------------------------

    def _read_lines(self, n: int) -> tuple[int, list[str]]:
        """(first line number, up to n more lines as text without line ends)."""
        first = self._next_line
        raw = list(islice(self._stream, n))
        if first == 1 and raw and raw[0].startswith(codecs.BOM_UTF8):
            raw[0] = raw[0][len(codecs.BOM_UTF8):]
        # A quoted field may hold line ends: read on until the quotes are balanced.
        while raw and b'"' in raw[-1] and b"".join(raw).count(b'"') % 2:
            more = self._stream.readline()
            if not more:
                break
            raw.append(more)
        self._next_line += len(raw)
        self.bytes_read += sum(map(len, raw))
        block = b"".join(raw)
        try:
            text = block.decode("utf-8")
        except UnicodeDecodeError:
            raise DataError([_bad_utf8(self.file, first, raw)]) from None
        if "\r" in text:
            text = text.replace("\r\n", "\n")
        lines = text.split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        return first, lines

    def _read_header(self) -> tuple[str, list[str], list[int]]:
        _first, lines = self._read_lines(1)
        if not lines or not lines[0].strip():
            raise DataError([_error(self.file, 1, 1, "the data file has no header row "
                                    "naming its columns")])
        text = lines[0]
        self.error_lines[1] = text
        try:
            names = [h.strip() for h in next(csv.reader([text], strict=True))]
        except csv.Error as exc:
            raise DataError([self._not_csv(1, text, "header", str(exc))],
                            self.error_lines) from None
        problems: list[Diagnostic] = []
        where: dict[str, int] = {}
        starts = field_columns(text)
        for j, n in enumerate(names):
            if n in where:
                problems.append(_error(self.file, 1, starts[j] if j < len(starts) else 1,
                                       f"column '{_short(n)}' appears twice in the header",
                                       len(n)))
            where.setdefault(n, j)
        missing = [n for n in self.names if n not in where]
        if missing:
            problems.append(self._missing(missing, [c for c in names if c not in self.names]))
        if problems:
            raise DataError(problems, self.error_lines)
        self.names += tuple(n for n in self._optional if n in where)
        return text, names, [where[n] for n in self.names]

    def _not_csv(self, line_no: int, text: str, what: str, reason: str) -> Diagnostic:
        """The error for a header or row the CSV reader refused (`reason`), kept for printing.

        A carriage return that ends no line (lines end at \\n or \\r\\n) is named at its
        column, and the line quoted up to it: to an editor, and to str.splitlines, it ends
        the line there (the CSV reader's own words ask for a "universal-newline mode")."""
        at = _lone_carriage_return(text)
        if at is None:
            self.error_lines[line_no] = text
            return _error(self.file, line_no, 1, f"not a valid CSV {what} ({reason})")
        self.error_lines[line_no] = text[:at]
        return _error(self.file, line_no, at + 1, "a carriage return (\\r) not followed by "
                      "\\n: lines end at \\n or \\r\\n")

    def _missing(self, missing: list[str], others: list[str]) -> Diagnostic:
        guesses = [f"'{_short(c)}' for '{_short(n)}'" for n in missing
                   for c in [_close(n, others)] if c is not None]
        if len(missing) < len(self.names):
            message = (f"the header has no column {_names(missing)}; the model reads "
                       f"{_names(self.names)}")
        else:
            message = f"the header names none of the model's inputs {_names(self.names)}"
        return _error(self.file, 1, 1, message,
                      hint=f"did you mean {', '.join(guesses)}?" if guesses else None)

    # ---- chunks ---------------------------------------------------------------------

    def chunks(self) -> Iterator[Chunk]:
        """The data rows in chunks; a bad chunk's problems go to `errors`, not out."""
        while True:
            try:
                first, lines = self._read_lines(self.chunk_rows)
            except DataError as exc:
                self.errors.extend(exc.diagnostics)
                return
            if not lines:
                return
            rows, cols, numbers = lines, self._fast(lines), None
            if cols is None:
                records = self._slow(first, lines)
                if records is None:
                    continue
                rows, cols, numbers = records
            if rows:
                self.rows_read += len(rows)
                yield Chunk(rows, cols, first, numbers)

    def _fast(self, lines: list[str]) -> F64 | None:
        """NumPy's C parser on rows of plain numbers, each with the header's width; None
        when a row needs a closer look (quotes, a blank line, a missing or bad cell)."""
        text = "\n".join(lines)
        if '"' in text:
            return None
        try:
            cols = np.loadtxt(lines, delimiter=",", usecols=self.index, dtype=np.float64,
                              ndmin=2, comments=None, quotechar=None)
        except ValueError:
            return None
        # loadtxt skips blank lines and reads only the columns asked for, so a row with
        # extra fields passes it: count each line's commas, at C speed.
        b = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
        ends = np.flatnonzero(b == 10)
        commas = np.cumsum(b == 44)
        per_line = np.diff(commas[ends], prepend=0) if len(ends) else np.empty(0, np.int64)
        last = commas[-1] - (commas[ends[-1]] if len(ends) else 0)
        if len(cols) != len(lines) or not (np.all(per_line == len(self.header) - 1)
                                           and last == len(self.header) - 1):
            return None
        return cols

    def _slow(self, first: int, lines: list[str]
              ) -> tuple[list[str], F64, tuple[int, ...]] | None:
        """The same, record by record, each bad cell reported at its line and column;
        (texts, values, line numbers) of the rows."""
        width = len(self.header)
        texts: list[str] = []
        numbers: list[int] = []
        values: list[list[float]] = []
        ok = True
        for line_no, text, fields in _records(lines, first):
            if isinstance(fields, str):
                self.errors.append(self._not_csv(line_no, text, "row", fields))
                return None
            if len(fields) != width:
                ok = False
                self.error_lines[line_no] = text.split("\n", 1)[0]
                self.errors.append(_error(self.file, line_no, 1, f"this row has "
                                          f"{len(fields)} fields; the header has {width}"))
                continue
            row = [self._cell(fields, j, k, line_no, text) for k, j in enumerate(self.index)]
            if any(v is None for v in row):
                ok = False
                continue
            texts.append(text)
            numbers.append(line_no)
            values.append([v for v in row if v is not None])
        if not ok:
            return None
        return (texts, np.array(values, dtype=np.float64).reshape(-1, len(self.index)),
                tuple(numbers))

    def _cell(self, fields: list[str], j: int, k: int, line_no: int, text: str
              ) -> float | None:
        cell = fields[j].strip()
        if cell in MISSING:
            return math.nan
        try:
            return float(cell)
        except ValueError:
            first = text.split("\n", 1)[0]
            self.error_lines[line_no] = first
            starts = field_columns(first)
            self.errors.append(_error(
                self.file, line_no, starts[j] if j < len(starts) else 1,
                f"'{_short(fields[j])}' is not a number in column '{_short(self.names[k])}'",
                len(fields[j])))
            return None


def _records(lines: list[str], first: int
             ) -> Iterator[tuple[int, str, list[str] | str]]:
    """(line number, text, fields) of each non-empty CSV record of `lines`; where the CSV
    reader gives up, (line number, text, the reason) and nothing after it."""
    reader = csv.reader(lines, strict=True)  # an unclosed quote is an error, not a field
    done = 0  # lines consumed before the current record
    while True:
        try:
            fields = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            yield first + done, lines[min(done, len(lines) - 1)], str(exc)
            return
        start, done = done, reader.line_num
        if fields and not (len(fields) == 1 and not fields[0].strip()):  # a blank line
            yield first + start, "\n".join(lines[start:done]), fields


def _lone_carriage_return(text: str) -> int | None:
    """The index of the first "\\r" of `text` outside quotes, or None."""
    quoted = False
    for i, ch in enumerate(text):
        if ch == '"':
            quoted = not quoted
        elif ch == "\r" and not quoted:
            return i
    return None


def _bad_utf8(file: str, first: int, raw: list[bytes]) -> Diagnostic:
    """The error for the first line of `raw` that is not UTF-8, at its first bad byte."""
    for i, line in enumerate(raw):
        try:
            line.decode("utf-8")
        except UnicodeDecodeError as exc:
            column = len(line[:exc.start].decode("utf-8", errors="replace")) + 1
            return _error(file, first + i, column, "not valid UTF-8 text")
    return _error(file, first, 1, "not valid UTF-8 text")  # a character split across lines


class _ErrorLines(SourceCache):
    """The lines that errors point at, kept while streaming (the file may be stdin)."""

    def __init__(self, file: str, lines: dict[int, str]) -> None:
        super().__init__()
        self._data_file = file
        self._data_lines = lines

    def line(self, file: str, line: int) -> str | None:
        if file == self._data_file:
            return self._data_lines.get(line)
        return super().line(file, line)


def error_sources(file: str, lines: dict[int, str]) -> SourceCache:
    """Sources for printing a data file's errors: `lines` (number -> text) of `file`."""
    return _ErrorLines(file, lines)


def read_all(path: str, names: Sequence[str], optional: Sequence[str] = ()
             ) -> tuple[tuple[str, ...], F64]:
    """(the columns read, their values (N, columns)) of a whole data file: `names` and the
    `optional` columns it has. Every problem of the file raises one DataError."""
    with DataReader.open(path, names, optional=optional) as reader:
        parts = [c.columns for c in reader.chunks()]
        if reader.errors:
            raise DataError(reader.errors, reader.error_lines)
        if not parts:
            raise DataError([_error(reader.file, 2, 1, "the data file has no data rows")])
        return reader.names, np.concatenate(parts)


def _names(names: Sequence[str]) -> str:
    return ", ".join(f"'{_short(n)}'" for n in names)


def _close(name: str, candidates: Sequence[str]) -> str | None:
    """The candidate `did_you_mean` would suggest for `name`, if any."""
    hint = did_you_mean(name, candidates)
    return hint.split("'")[1] if hint else None
