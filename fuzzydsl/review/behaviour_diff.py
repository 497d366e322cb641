"""What a change does: two models' controllers and systems evaluated on the same inputs.

For every controller and system both models declare with the same inputs, the input box
(the old model's universes) is sampled as `fuzzydsl test` samples it (a grid plus seeded
random points, `input_space.sample`), both models are evaluated there, and each common
output reports its largest change, the input where it occurs, and the share of the points
where it changes by more than the tolerance. With scenarios, both models run in closed
loop and their figures stand side by side. `plot_changes` draws the change as heat maps.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.expectations import evaluator
from ..compiled import CompiledModel
from ..lang.input_space import Space, count, point_text, sample, space_of
from ..lang.wording import plural
from ..sim.runner import run_scenarios
from ..sim.scenarios import ScenarioSet

F64 = NDArray[np.float64]
TOLERANCE = 1e-9
HEAT_POINTS = 61
MAX_PANELS = 12


@dataclass(frozen=True)
class OutputChange:
    """One output's change over the sample (only outputs that change are kept)."""

    output: str
    largest: float
    at: str  # the input where the largest change occurs, as `d = 350, phi = 0`
    point: dict[str, Any]
    old: float
    new: float
    share: float  # of the points, where |new - old| > tolerance


@dataclass(frozen=True)
class DeclarationChange:
    kind: str
    name: str
    points: int
    outputs: list[OutputChange] = field(default_factory=list)
    note: str | None = None  # why it was not compared


@dataclass(frozen=True)
class ScenarioRow:
    name: str
    J: tuple[float, float]
    reached: tuple[bool, bool]
    collided: tuple[bool, bool]
    clearance: tuple[float | None, float | None]


@dataclass(frozen=True)
class BehaviourDiff:
    tolerance: float
    declarations: list[DeclarationChange]
    scenarios: list[ScenarioRow] | None = None

    @property
    def same(self) -> bool:
        """No output changed by more than the tolerance, no scenario's figures moved."""
        moved = any(r.J[0] != r.J[1] or r.reached[0] != r.reached[1]
                    or r.collided[0] != r.collided[1] for r in self.scenarios or [])
        return not moved and not any(d.outputs for d in self.declarations)


def _comparable(a: Space, b: Space) -> str | None:
    """Why two declarations cannot be evaluated on the same inputs, or None."""
    if [(i.name, i.width) for i in a.inputs] != [(i.name, i.width) for i in b.inputs]:
        return "its inputs differ"
    if not {o.name for o in a.outputs} & {o.name for o in b.outputs}:
        return "no output in common"
    return None


def _output_changes(old: F64, new: F64, name: str, points: dict[str, F64],
                    tolerance: float) -> OutputChange | None:
    with np.errstate(invalid="ignore"):
        delta = np.abs(new - old)
    # A NaN on one side only is a change as large as any; NaN on both is no change.
    one_nan = np.isnan(old) != np.isnan(new)
    delta = np.where(one_nan, np.inf, np.nan_to_num(delta, nan=0.0))
    if not len(delta) or float(delta.max()) <= tolerance:
        return None
    i = int(np.argmax(delta))
    point = {k: (float(v[i]) if np.ndim(v[i]) == 0 else [float(e) for e in v[i]])
             for k, v in points.items()}
    return OutputChange(name, float(delta[i]), point_text(points, i), point, float(old[i]),
                        float(new[i]), float(np.mean(delta > tolerance)))


def compare_declaration(old: CompiledModel, new: CompiledModel, name: str, *,
                        tolerance: float = TOLERANCE, seed: int = 0) -> DeclarationChange:
    """One controller or system of both models on one sample of the old one's input box."""
    a, b = space_of(old.model.ir, name), space_of(new.model.ir, name)
    assert a is not None and b is not None
    kind = a.kind
    why = _comparable(a, b)
    if why is not None:
        return DeclarationChange(kind, name, 0, note=why)
    points = sample(a.inputs, seed=seed)
    ya, yb = evaluator(old, a)(points), evaluator(new, b)(points)
    outputs = []
    for o in a.outputs:
        if b.output(o.name) is None:
            continue
        change = _output_changes(np.asarray(ya[o.name], dtype=np.float64),
                                 np.asarray(yb[o.name], dtype=np.float64), o.name, points,
                                 tolerance)
        if change is not None:
            outputs.append(change)
    return DeclarationChange(kind, name, count(points), outputs)


def _common(old: CompiledModel, new: CompiledModel) -> list[str]:
    names = [*old.controllers, *old.systems]
    return [n for n in names
            if (n in new.controllers and n in old.controllers)
            or (n in new.systems and n in old.systems)]


def _scenarios(old: CompiledModel, new: CompiledModel, scenarios: ScenarioSet
               ) -> list[ScenarioRow]:
    ra = run_scenarios(old, scenarios, record=False)
    rb = run_scenarios(new, scenarios, record=False)

    def clear(v: float) -> float | None:
        return v if math.isfinite(v) else None

    return [ScenarioRow(sc.name, (float(ra.J[0, k]), float(rb.J[0, k])),
                        (bool(ra.reached[0, k]), bool(rb.reached[0, k])),
                        (bool(ra.collided[0, k]), bool(rb.collided[0, k])),
                        (clear(float(ra.min_clearance[0, k])),
                         clear(float(rb.min_clearance[0, k]))))
            for k, sc in enumerate(scenarios.scenarios)]


def behaviour_diff(old: CompiledModel, new: CompiledModel, *, tolerance: float = TOLERANCE,
                   seed: int = 0, scenarios: ScenarioSet | None = None) -> BehaviourDiff:
    """The change of every common controller and system (and of the runs, with scenarios)."""
    decls = [compare_declaration(old, new, n, tolerance=tolerance, seed=seed)
             for n in _common(old, new)]
    rows = _scenarios(old, new, scenarios) if scenarios is not None else None
    return BehaviourDiff(tolerance, decls, rows)


# ---- renderers ----------------------------------------------------------------------------


def _g(v: float | None) -> str:
    return "-" if v is None else f"{v:.4g}"


def _yes(v: bool) -> str:
    return "yes" if v else "no"


def render_text(d: BehaviourDiff) -> str:
    """The largest change of each output that moved, then the runs side by side."""
    lines = [f"behaviour (changes above {d.tolerance:g}):"]
    for decl in d.declarations:
        head = f"  {decl.kind} {decl.name}"
        if decl.note:
            lines.append(f"{head}: not compared ({decl.note})")
        elif not decl.outputs:
            lines.append(f"{head}: same on {plural(decl.points, 'point')}")
        for o in decl.outputs:
            lines.append(f"{head} {o.output}: largest change {o.largest:.4g} at {o.at} "
                         f"({_g(o.old)} -> {_g(o.new)}); changes on {o.share:.1%} of "
                         f"{plural(decl.points, 'point')}")
    if d.scenarios is not None:
        lines.append(f"  {'scenario':<16} {'J old':>9} {'J new':>9} {'reached':>9} "
                     f"{'collided':>9} {'clearance':>15}")
        for r in d.scenarios:
            lines.append(f"  {r.name:<16} {r.J[0]:>9.2f} {r.J[1]:>9.2f} "
                         f"{_yes(r.reached[0]) + '/' + _yes(r.reached[1]):>9} "
                         f"{_yes(r.collided[0]) + '/' + _yes(r.collided[1]):>9} "
                         f"{_g(r.clearance[0]) + ' -> ' + _g(r.clearance[1]):>15}")
    return "\n".join(lines) + "\n"


def render_markdown(d: BehaviourDiff) -> str:
    """A table of the outputs that changed, and one of the runs."""
    out = [f"#### behaviour (changes above {d.tolerance:g})", ""]
    changed = [(decl, o) for decl in d.declarations for o in decl.outputs]
    if changed:
        out += ["| declaration | output | largest change | at | old -> new | share |",
                "|---|---|---|---|---|---|"]
        out += [f"| {decl.kind} `{decl.name}` | `{o.output}` | {o.largest:.4g} | {o.at} | "
                f"{_g(o.old)} -> {_g(o.new)} | {o.share:.1%} |" for decl, o in changed]
    else:
        out.append("no output changes on the sampled inputs")
    out += [f"- {decl.kind} `{decl.name}`: not compared ({decl.note})"
            for decl in d.declarations if decl.note]
    if d.scenarios is not None:
        out += ["", "| scenario | J old | J new | reached | collided | clearance |",
                "|---|---|---|---|---|---|"]
        out += [f"| {r.name} | {r.J[0]:.2f} | {r.J[1]:.2f} | {_yes(r.reached[0])} -> "
                f"{_yes(r.reached[1])} | {_yes(r.collided[0])} -> {_yes(r.collided[1])} | "
                f"{_g(r.clearance[0])} -> {_g(r.clearance[1])} |" for r in d.scenarios]
    return "\n".join(out) + "\n"


def as_json(d: BehaviourDiff) -> dict[str, Any]:
    """Plain data for `diff --format json`."""
    doc: dict[str, Any] = {"tolerance": d.tolerance, "same": d.same,
                           "declarations": [asdict(x) for x in d.declarations]}
    if d.scenarios is not None:
        doc["scenarios"] = [asdict(r) for r in d.scenarios]
    return doc


# ---- heat maps ----------------------------------------------------------------------------


def _panels(space: Space) -> list[tuple[int, int]]:
    """The input pairs drawn (the others at mid-universe), at most MAX_PANELS."""
    return list(itertools.combinations(range(len(space.inputs)), 2))[:MAX_PANELS]


def change_grid(old: CompiledModel, new: CompiledModel, name: str, output: str,
                pair: tuple[int, int], points: int = HEAT_POINTS) -> tuple[F64, F64, F64]:
    """x, y and |new - old| over the pair of inputs, the others at mid-universe."""
    a, b = space_of(old.model.ir, name), space_of(new.model.ir, name)
    assert a is not None and b is not None
    i, j = pair
    xs = np.linspace(a.inputs[i].lo, a.inputs[i].hi, points)
    ys = np.linspace(a.inputs[j].lo, a.inputs[j].hi, points)
    gx, gy = np.meshgrid(xs, ys)
    inputs = {ax.name: np.full(gx.size, ax.mid) for ax in a.inputs}
    inputs[a.inputs[i].name] = gx.reshape(-1)
    inputs[a.inputs[j].name] = gy.reshape(-1)
    with np.errstate(invalid="ignore"):
        delta = np.abs(evaluator(new, b)(inputs)[output] - evaluator(old, a)(inputs)[output])
    return xs, ys, delta.reshape(gx.shape)


def plot_changes(path: str | os.PathLike[str], old: CompiledModel, new: CompiledModel,
                 d: BehaviourDiff) -> int:
    """Heat maps of |new - old| for each changed output of a declaration with two or more
    scalar inputs (a panel per input pair); gives back how many panels were drawn."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from .plot import save

    panels = []
    for decl in d.declarations:
        space = space_of(old.model.ir, decl.name)
        if space is None or any(a.width > 1 for a in space.inputs):
            continue
        for o in decl.outputs:
            panels += [(decl.name, o.output, space, pair) for pair in _panels(space)]
    panels = panels[:MAX_PANELS]
    cols = min(3, max(1, len(panels)))
    rows = max(1, math.ceil(len(panels) / cols))
    fig = Figure(figsize=(4.2 * cols, 3.4 * rows), layout="constrained")
    if not panels:
        ax = fig.add_subplot(1, 1, 1)
        ax.text(0.5, 0.5, "no two-input change to draw", ha="center", va="center")
        ax.set_axis_off()
    for k, (name, output, space, (i, j)) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, k + 1)
        xs, ys, delta = change_grid(old, new, name, output, (i, j))
        image = ax.pcolormesh(xs, ys, delta, shading="auto", cmap="magma")
        fig.colorbar(image, ax=ax, label=f"|change of {output}|")
        ax.set_xlabel(space.inputs[i].name)
        ax.set_ylabel(space.inputs[j].name)
        others = [a.name for n, a in enumerate(space.inputs) if n not in (i, j)]
        ax.set_title(f"{name}.{output}" + (f" ({', '.join(others)} at mid)" if others else ""),
                     fontsize=9)
    save(fig, path)
    return len(panels)
