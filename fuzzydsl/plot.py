"""Pictures of a model: membership functions per variable, a 2-input control surface.

matplotlib runs with the Agg backend (no display needed); a figure is rendered to bytes
and written atomically, PNG or SVG by the file's extension.
"""

from __future__ import annotations

import io
import math
import os
import stat
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import ir
from .atomic import write_bytes_atomic
from .membership import evaluate as membership
from .wording import plural

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .api import CompiledModel

FORMATS = {".png": "png", ".svg": "svg"}
MF_POINTS = 601
SURFACE_POINTS = 81


class PlotError(ValueError):
    """A picture that cannot be drawn (no such controller, wrong input count, bad file)."""


def _figure(width: float, height: float) -> Figure:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def format_of(path: str | os.PathLike[str]) -> str:
    """'png' or 'svg' from the file name."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in FORMATS:
        raise PlotError(f"'{os.fspath(path)}': the picture must be a .png or .svg file")
    return FORMATS[ext]


def save(fig: Figure, path: str | os.PathLike[str]) -> None:
    """Render `fig` and write it atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format=format_of(path), dpi=120)
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        mode = 0o666 & ~mask
    write_bytes_atomic(path, buf.getvalue())
    os.chmod(path, mode)  # the atomic write's temporary file is created 0600


Curves = tuple[np.ndarray, dict[str, np.ndarray]]


def term_curves(var: ir.Variable, points: int = MF_POINTS) -> Curves:
    """x over the universe and each term's membership degrees on it."""
    x = np.linspace(var.lo.value, var.hi.value, points)
    curves = {}
    for t in var.terms:
        params = np.array([[p.value for p in t.params]])
        curves[t.name] = membership(t.shape, x[:, None], params)[:, 0]
    return x, curves


def plot_memberships(model: ir.Model, names: Sequence[str] | None = None) -> Figure:
    """One panel per variable with terms (like the paper's Figs. 4, 5 and 10)."""
    chosen = [v for v in model.variables.values() if v.terms and (not names or v.name in names)]
    if names:
        unknown = [n for n in names if n not in model.variables]
        if unknown:
            raise PlotError(f"no variable {', '.join(unknown)} "
                            f"(variables: {', '.join(model.variables)})")
    if not chosen:
        raise PlotError("no variable with membership functions to draw")
    cols = 1 if len(chosen) == 1 else 2
    rows = math.ceil(len(chosen) / cols)
    fig = _figure(5.5 * cols, 2.6 * rows)
    for k, var in enumerate(chosen):
        ax = fig.add_subplot(rows, cols, k + 1)
        x, curves = term_curves(var)
        for name, mu in curves.items():
            (line,) = ax.plot(x, mu, label=name)
            peak = int(np.argmax(mu))
            ax.annotate(name, (x[peak], mu[peak]), textcoords="offset points", xytext=(0, 3),
                        ha="center", fontsize=8, color=line.get_color())
        ax.set_xlim(x[0], x[-1])
        ax.set_ylim(0, 1.1)
        ax.set_title(f"{var.role} {var.name}", fontsize=10)
        ax.set_xlabel(var.name + (f" [{var.unit}]" if var.unit else ""))
        ax.set_ylabel("membership")
        ax.grid(alpha=0.3)
    return fig


def surface_grid(compiled: CompiledModel, controller: str, output: str | None = None,
                 points: int = SURFACE_POINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(x1, x2, z, output name): the output over a grid of the controller's two inputs."""
    if controller not in compiled.controllers:
        raise PlotError(f"no controller '{controller}' "
                        f"(controllers: {', '.join(compiled.controllers) or 'none'})")
    c = compiled.controllers[controller]
    plan = c.plan
    if len(plan.inputs) != 2:
        raise PlotError(f"controller '{controller}' has {plural(len(plan.inputs), 'input')}; "
                        "a control surface needs exactly 2")
    out = output or plan.outputs[0]
    if out not in plan.outputs:
        raise PlotError(f"controller '{controller}' has no output '{out}' "
                        f"(outputs: {', '.join(plan.outputs)})")
    x1 = np.linspace(plan.input_lo[0], plan.input_hi[0], points)
    x2 = np.linspace(plan.input_lo[1], plan.input_hi[1], points)
    g1, g2 = np.meshgrid(x1, x2, indexing="ij")
    y = c.evaluate_array(np.stack([g1.ravel(), g2.ravel()], axis=1))
    z = y[:, plan.outputs.index(out)].reshape(g1.shape)
    return x1, x2, z, out


def plot_surface(compiled: CompiledModel, controller: str, output: str | None = None,
                 three_d: bool = False) -> Figure:
    """The control surface of a 2-input controller: a heat map with contours, or 3-D."""
    x1, x2, z, out = surface_grid(compiled, controller, output)
    plan = compiled.controllers[controller].plan
    fig = _figure(6.4, 4.8)
    if three_d:
        ax = fig.add_subplot(projection="3d")
        g1, g2 = np.meshgrid(x1, x2, indexing="ij")
        ax.plot_surface(g1, g2, z, cmap="viridis", linewidth=0, antialiased=True)
        ax.set_zlabel(out)
    else:
        ax = fig.add_subplot()
        mesh = ax.pcolormesh(x1, x2, z.T, shading="auto", cmap="viridis")
        lines = ax.contour(x1, x2, z.T, levels=10, colors="white", linewidths=0.6)
        ax.clabel(lines, fontsize=7, fmt="%.3g")
        fig.colorbar(mesh, ax=ax, label=out)
    ax.set_xlabel(plan.inputs[0])
    ax.set_ylabel(plan.inputs[1])
    ax.set_title(f"{controller}: {out}({plan.inputs[0]}, {plan.inputs[1]})", fontsize=10)
    return fig


def two_input_controllers(compiled: CompiledModel) -> list[str]:
    """Controllers a surface can be drawn for."""
    return [n for n, c in compiled.controllers.items() if len(c.plan.inputs) == 2]
