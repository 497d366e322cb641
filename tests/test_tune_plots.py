"""tune's convergence picture: whole generations on the x axis, both lines inside the axes."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzydsl.tune.ga import GAResult, HistoryEntry
from fuzzydsl.tune.plot import convergence_figure


def _result(best: list[float], mean: list[float]) -> GAResult:
    history = [HistoryEntry(g, b, m) for g, (b, m) in enumerate(zip(best, mean, strict=True))]
    return GAResult(np.zeros(2), best[-1], history, len(best) - 1, False, 10 * len(best))


@pytest.mark.parametrize(("best", "mean", "log"), [
    ([3600, 3500, 3450, 3440], [3900, 3800, 3700, 3600], False),
    ([3600, 3500, 3450, 3440, 3400], [9e5, 4e5, 1e5, 8000, 3900], True),
    ([3600], [4000], False),
])
def test_ticks_are_whole_generations_and_no_line_is_clipped(
        best: list[float], mean: list[float], log: bool) -> None:
    fig = convergence_figure(_result(best, mean), "t")
    (ax,) = fig.axes
    lo, hi = ax.get_ylim()
    assert lo < min(best) and max(mean) < hi
    assert (ax.get_yscale() == "log") == log
    x0, x1 = ax.get_xlim()
    ticks = [t for t in ax.get_xticks() if x0 <= t <= x1]
    assert ticks and all(float(t).is_integer() for t in ticks)
