"""Trajectory plots like the paper's Figs. 7, 11 and 12: one panel per scenario."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..files.atomic import write_bytes_atomic
from .closed_loop import SimResult
from .robot import KHEPERA_II, RobotSpec
from .scenarios import ScenarioSet
from .shortest_path import scenario_shortest_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# Panels drawn at most: past this a figure is too large to read (and to render: 1000 panels
# took 2.7 GB); the run's table lists every scenario.
MAX_PANELS = 48
COLOURS = ["#2563eb", "#dc2626", "#16a34a", "#9333ea"]
SHORTEST_COLOUR = "#6b7280"


def _footprint_indices(t: np.ndarray) -> list[int]:
    """The recorded poses nearest each whole second of travel, and the last one."""
    seconds = np.arange(0.0, float(t[-1]), 1.0)
    marks = np.searchsorted(t, seconds - 1e-9).clip(0, t.size - 1)
    return sorted({*marks.tolist(), t.size - 1})


def trajectory_figure(
    scenarios: ScenarioSet,
    results: Sequence[SimResult],
    labels: Sequence[str],
    robot: RobotSpec = KHEPERA_II,
    title: str | None = None,
) -> Figure:
    """Every scenario (up to MAX_PANELS) with each result's path (e.g. before and after)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    items = scenarios.scenarios[:MAX_PANELS]
    cols = min(4, len(items))
    rows = math.ceil(len(items) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * rows + 0.6),
                             squeeze=False)
    for k, sc in enumerate(items):
        ax = axes[k // cols][k % cols]
        for o in sc.obstacles:
            ax.add_patch(Circle((o.x, o.y), o.r or 15.0, color="#6b7280", alpha=0.7))
        for w in sc.walls:
            ax.plot([w.start[0], w.end[0]], [w.start[1], w.end[1]], color="#374151", lw=2)
        # The yardstick, faint and under the robot's paths: J / shortest reads off the legend.
        best = scenario_shortest_path(sc, robot)
        if best.feasible:
            ax.plot(best.points[:, 0], best.points[:, 1], color=SHORTEST_COLOUR, lw=1.0,
                    ls="--", alpha=0.6, zorder=1, label=f"shortest: {best.length:.1f}")
        for r_i, (res, label) in enumerate(zip(results, labels, strict=True)):
            tr = res.trajectories
            if tr is None:
                continue
            colour = COLOURS[r_i % len(COLOURS)]
            t, x, y = tr.path(0, k, float(res.time[0, k]))
            state = (
                "reached" if res.reached[0, k] else "collided" if res.collided[0, k] else "timeout"
            )
            ax.plot(x, y, color=colour, lw=1.4, label=f"{label}: J={res.J[0, k]:.1f} ({state})")
            # The robot's body to scale, every second of travel and at the end.
            for i in _footprint_indices(t):
                ax.add_patch(Circle((x[i], y[i]), robot.body_radius, fill=False, lw=0.5,
                                    color=colour, alpha=0.35))
        sx, sy = sc.start
        ax.add_patch(Circle((sx, sy), robot.body_radius, fill=False, color="black", lw=0.8))
        ax.annotate(
            "",
            xy=(sx + 45 * np.cos(sc.heading), sy + 45 * np.sin(sc.heading)),
            xytext=(sx, sy),
            arrowprops={"arrowstyle": "->", "color": "black"},
        )
        ax.plot(*sc.target, marker="*", color="#f59e0b", markersize=12, zorder=5)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(sc.name, fontsize=9)
        ax.set_xlabel("x (mm)", fontsize=7)
        ax.set_ylabel("y (mm)", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=6, loc="best")
    for k in range(len(items), rows * cols):
        axes[k // cols][k % cols].axis("off")
    key = [
        Line2D([], [], ls="none", marker="o", mfc="none", mec="black", ms=9,
               label=f"start (body, r = {robot.body_radius:g} mm) and heading"),
        Line2D([], [], ls="none", marker="o", mfc="none", mec=COLOURS[0], alpha=0.5, ms=9,
               label="body along the path, every 1 s and at the stop"),
        Line2D([], [], ls="--", color=SHORTEST_COLOUR, alpha=0.6,
               label="shortest collision-free path (robot centre)"),
        Line2D([], [], ls="none", marker="*", color="#f59e0b", ms=11, label="target"),
        Line2D([], [], ls="none", marker="o", color="#6b7280", alpha=0.7, ms=8,
               label="obstacle"),
    ]
    fig.legend(handles=key, loc="lower center", ncol=min(4, 2 * cols), fontsize=7,
               frameon=False)
    shown = len(items)
    total = len(scenarios.scenarios)
    heading = title or ""
    if shown < total:
        heading = f"{heading}: first {shown} of {total} scenarios" if heading else (
            f"first {shown} of {total} scenarios")
    if heading:
        fig.suptitle(heading)
    # Room at the bottom for the key, whose height does not grow with the rows.
    fig.tight_layout(rect=(0, 0.5 / (3.6 * rows + 0.6), 1, 1))
    return fig


def plot_trajectories(
    path: str,
    scenarios: ScenarioSet,
    results: Sequence[SimResult],
    labels: Sequence[str],
    robot: RobotSpec = KHEPERA_II,
    title: str | None = None,
) -> None:
    """Draw `trajectory_figure` into a .png or .svg file (atomically)."""
    import matplotlib.pyplot as plt

    fig = trajectory_figure(scenarios, results, labels, robot, title)
    buf = io.BytesIO()
    fig.savefig(buf, format="svg" if path.lower().endswith(".svg") else "png", dpi=130)
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())
