"""A one-line progress bar on a terminal, for `run` and `tune`; silent when not on a TTY.

    with Progress(40, "gen") as bar:
        for g in range(1, 41):
            ...
            bar.update(g, best=best, mean=mean)

draws ``gen 12/40 [######..............] best 3412.5 mean 3620.1  eta 00:04`` in place. The
drawing, throttling and rate estimate are tqdm's; this wrapper adds what tqdm lacks for us:
an absolute count (a resumed tune starts at gen 12), named fields in a short number format,
and a bar that never stops the work it reports on: odd values are drawn as 0 or as short
text, and any error of the stream (a pipe whose reader left) stops the drawing, not the run.
"""

from __future__ import annotations

import math
import sys
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

BAR_WIDTH = 20
# Redraw at most this often: a simulator may report every step, a terminal needs far fewer.
MIN_REDRAW_SECONDS = 0.1


def bar_format(total: float, fields: dict[str, object], done: bool = False) -> str:
    """tqdm's template for one line: the fields are literal text in it (tqdm's own postfix
    would print them after a comma); with no total (0: not known yet) there is nothing to
    fill and no time left to estimate; once done, the time it took."""
    text = "".join(f" {k} {format_value(v)}" for k, v in fields.items())
    text = text.replace("{", "{{").replace("}", "}}")
    if total > 0:
        tail = "  in {elapsed}" if done else "  eta {remaining}"
        return "{desc}{n_fmt}/{total_fmt} [{bar:" + str(BAR_WIDTH) + "}]" + text + tail
    return "{desc}{n_fmt}" + text


class _GuardedStream:
    """The stream tqdm writes to; the first failing write or flush silences it for good."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.broken = False

    def write(self, text: str) -> None:
        self._call(lambda: self.stream.write(text))

    def flush(self) -> None:
        self._call(self.stream.flush)

    def _call(self, action: object) -> None:
        if self.broken:
            return
        try:
            action()  # type: ignore[operator]
        except Exception:
            self.broken = True


class Progress:
    """A progress bar for `total` steps named `label`; a context manager that ends its line."""

    def __init__(
        self,
        total: float,
        label: str = "",
        stream: TextIO | None = None,
        enabled: bool | None = None,
        *,
        width: int | None = None,
    ) -> None:
        self.label = str(label)
        out = stream if stream is not None else sys.stderr
        self.enabled = _is_tty(out) if enabled is None else bool(enabled)
        self._out = _GuardedStream(out)
        self._bar: tqdm[None] | None = None
        self._fields: dict[str, object] = {}
        self._total = _as_count(total)
        self._width = width

    @property
    def total(self) -> float:
        return self._total

    @total.setter
    def total(self, value: float) -> None:
        self._total = _as_count(value)
        if self._bar is not None:
            self._bar.total = self._total if self._total > 0 else None
            self._bar.bar_format = bar_format(self._total, self._fields)

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def update(self, n: float, **fields: object) -> None:
        """Show that `n` of `total` steps are done, with `fields` shown as ``name value``."""
        if not self._live():
            return
        count = _as_count(n)
        self._fields = fields
        bar = self._bar
        if bar is None:
            # Started at the first update, so that the rate counts from the first count.
            bar = self._bar = self._start(count)
        done = self._total > 0 and count >= self._total
        bar.bar_format = bar_format(self._total, fields, done)
        if done or count < bar.n:
            bar.n = count
            bar.refresh()
        else:
            bar.update(count - bar.n)  # tqdm throttles these to MIN_REDRAW_SECONDS
        if self._out.broken:
            self.enabled = False

    def close(self, *, keep: bool = True) -> None:
        """End the bar: leave its last line on screen (`keep`) or wipe it; idempotent."""
        bar, self._bar = self._bar, None
        if bar is None:
            return
        bar.leave = keep
        if self._live():
            bar.close()
        if self._out.broken:
            self.enabled = False

    def _live(self) -> bool:
        if self._out.broken:
            self.enabled = False
        return self.enabled

    def _start(self, count: float) -> tqdm[None]:
        total = self._total if self._total > 0 else None
        return tqdm(
            total=total,
            initial=count,
            desc=f"{self.label} " if self.label else "",
            file=self._out,
            ncols=self._width if self._width is not None else None,
            dynamic_ncols=self._width is None,
            mininterval=MIN_REDRAW_SECONDS,
            miniters=1,
            smoothing=0,  # the mean rate since the first update: generations cost alike
            ascii=".#",
            bar_format=bar_format(self._total, self._fields),
        )


def format_value(value: object) -> str:
    """A short display form: integers as is, floats to about five significant digits."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, int):
        return str(value)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return _short_text(value)
    if not math.isfinite(x):
        return str(x)
    if abs(x) < 1e6 and x == int(x):
        return str(int(x))
    if abs(x) >= 1e6 or abs(x) < 1e-3:
        return f"{x:.3e}"
    return f"{x:.1f}" if abs(x) >= 100 else f"{x:.4g}"


def _as_count(n: object) -> float:
    """A number of steps, with nonsense (None, NaN, inf, text) read as 0; whole counts as
    int, which tqdm shows without a decimal point."""
    try:
        x = float(n)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return 0
    if not math.isfinite(x):
        return 0
    return int(x) if x == int(x) and abs(x) < 2**53 else x


def _short_text(value: object) -> str:
    try:
        text = str(value)
    except Exception:
        text = "?"
    return text if len(text) <= 20 else text[:17] + "..."


def _is_tty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except Exception:
        return False
