"""A plant's recorded state over time: one panel per recorded name, one line per scenario,
each run (before and after tuning) in its own line style."""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..files.atomic import write_bytes_atomic
from .plant import PlantRun

if TYPE_CHECKING:
    from matplotlib.figure import Figure

COLOURS = ["#2563eb", "#dc2626", "#16a34a", "#9333ea", "#ea580c", "#0891b2"]
STYLES = ["--", "-", ":", "-."]
MAX_LINES = 12  # scenarios drawn at most: more lines than this are not readable


def trace_figure(runs: Sequence[PlantRun], labels: Sequence[str], title: str | None = None
                 ) -> Figure:
    """Each recorded scalar state against time, variant 0 of each run, until its stop."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k for k, v in runs[0].trace.items() if v.ndim == 3]
    fig, axes = plt.subplots(len(names) or 1, 1, figsize=(6.4, 2.4 * max(len(names), 1) + 0.6),
                             sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=False):
        for r, (run, label) in enumerate(zip(runs, labels, strict=True)):
            for s, scenario in enumerate(run.names[:MAX_LINES]):
                # Past its stop an episode is frozen: draw it up to the stop only.
                stop = int(np.searchsorted(run.t, run.steps[0, s] * run.dt + 1e-9))
                ax.plot(run.t[:stop], run.trace[name][0, s, :stop],
                        color=COLOURS[s % len(COLOURS)], ls=STYLES[r % len(STYLES)], lw=1.2,
                        label=f"{scenario}, {label}")
        ax.set_ylabel(name)
        ax.grid(True, lw=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7, ncol=2)
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    return fig


def plot_traces(path: str, runs: Sequence[PlantRun], labels: Sequence[str],
                title: str | None = None) -> None:
    """Draw `trace_figure` into a .png or .svg file (atomically)."""
    import matplotlib.pyplot as plt

    fig = trace_figure(runs, labels, title)
    buf = io.BytesIO()
    fig.savefig(buf, format="svg" if path.lower().endswith(".svg") else "png", dpi=130)
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())
