"""The convergence plot of a tune: best and mean cost per generation (and validation)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .ga import GAResult


def convergence_figure(result: GAResult, title: str,
                       validate: dict[int, float] | None = None,
                       ylabel: str = "cost (sum of J, mm; failures penalised)") -> Any:
    """Best and mean cost per generation, both lines whole, generations as whole numbers;
    with `validate`, the validation cost of each generation's best beside them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    gens = [h.generation for h in result.history]
    best = [h.best_cost if math.isfinite(h.best_cost) else np.nan for h in result.history]
    means = [h.mean_cost if math.isfinite(h.mean_cost) else np.nan for h in result.history]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(gens, best, label="best", color="#2563eb", marker="o" if len(gens) < 3 else None)
    ax.plot(gens, means, label="mean", color="#9ca3af", marker="o" if len(gens) < 3 else None)
    checked: list[float] = []
    if validate is not None:
        checked = [validate.get(g, np.nan) for g in gens]
        checked = [v if math.isfinite(v) else np.nan for v in checked]
        ax.plot(gens, checked, label="best, on validation", color="#dc2626", ls="--",
                marker="o" if len(gens) < 3 else None)
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    shown = np.array([v for v in [*best, *means, *checked] if v > 0 and math.isfinite(v)])
    if shown.size:
        lo, hi = float(shown.min()), float(shown.max())
        # Penalised failures put the mean decades above the best: a log axis shows both.
        if hi > 20 * lo:
            ax.set_yscale("log")
            ax.set_ylim(lo / 1.1, hi * 1.1)
        else:
            pad = 0.04 * (hi - lo) if hi > lo else 0.02 * hi
            ax.set_ylim(lo - pad, hi + pad)
    if len(gens) == 1:
        ax.set_xlim(gens[0] - 1, gens[0] + 1)
    ax.legend()
    ax.grid(True, lw=0.3)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_convergence(path: str, result: GAResult, title: str,
                     validate: dict[int, float] | None = None,
                     ylabel: str = "cost (sum of J, mm; failures penalised)") -> None:
    """`convergence_figure` written to a .png or .svg file (atomically)."""
    import io

    import matplotlib.pyplot as plt

    fig = convergence_figure(result, title, validate, ylabel)
    buf = io.BytesIO()
    fig.savefig(buf, format="svg" if path.lower().endswith(".svg") else "png", dpi=130)
    plt.close(fig)
    from ..files.atomic import write_bytes_atomic

    write_bytes_atomic(path, buf.getvalue())


def paths_plot_name(path: str) -> str:
    """The trajectories plot beside the convergence plot `path`: NAME-paths.EXT."""
    p = Path(path)
    return str(p.with_name(f"{p.stem}-paths{p.suffix}"))
