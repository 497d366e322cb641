"""Pictures of a controller graph: Graphviz DOT text, or a layered drawing by matplotlib.

Nodes are the system's inputs, its controller instances, its computed signals and its
outputs; an edge says which node reads which. An instance array (`sensor[i] ... for i in
1..8`) is one node when collapsed, one node per member when expanded.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..files.atomic import write_bytes_atomic
from ..lang import ir
from ..lang.visitor import NodeVisitor


@dataclass
class Picture:
    """Nodes (id -> (label, kind)) and labelled edges of a system's graph."""

    name: str
    nodes: dict[str, tuple[str, str]] = field(default_factory=dict)
    edges: list[tuple[str, str, str]] = field(default_factory=list)

    def add_edge(self, src: str, dst: str, label: str) -> None:
        if (src, dst, label) not in self.edges:
            self.edges.append((src, dst, label))


def _members(lo: int | None, hi: int | None) -> list[int]:
    return list(range(lo, hi + 1)) if lo is not None and hi is not None else []


Sources = list[tuple[str, str]]


def _union(parts: Iterable[Sources]) -> Sources:
    out: Sources = []
    for part in parts:
        for s in part:
            if s not in out:
                out.append(s)
    return out


@dataclass(frozen=True)
class _Sources(NodeVisitor[Sources]):
    """(node id, label) of everything an expression reads, loop variables bound in `env`."""

    system: ir.System
    expand: bool
    visits = ir.EXPRS

    def visit_NumExpr(self, e: ir.NumExpr, env: dict[str, int]) -> Sources:
        return []

    def visit_RefExpr(self, e: ir.RefExpr, env: dict[str, int]) -> Sources:
        if e.name in {p.name for p in self.system.inputs}:
            return [(f"in:{e.name}", e.name)]
        if e.name in {c.name for c in self.system.consts}:
            return [(f"const:{e.name}", e.name)]
        return [(f"sig:{e.name}", e.name)]

    def visit_IndexExpr(self, e: ir.IndexExpr, env: dict[str, int]) -> Sources:
        base, idx = e.args
        if not isinstance(base, ir.RefExpr):
            return self._args(e.args, env)
        i = _index_value(idx, env)
        if self.expand and i is not None:
            return [(f"in:{base.name}[{i}]", f"{base.name}[{i}]")]
        return [(f"in:{base.name}", base.name)]

    def visit_AttrExpr(self, e: ir.AttrExpr, env: dict[str, int]) -> Sources:
        base = e.args[0]
        if isinstance(base, ir.RefExpr):
            return [(f"inst:{base.name}", e.name)]
        if not isinstance(base, ir.IndexExpr) or not isinstance(base.args[0], ir.RefExpr):
            return []  # not a controller output: the checks report it
        inst = base.args[0].name
        i = _index_value(base.args[1], env)
        if self.expand and i is not None:
            return [(f"inst:{inst}[{i}]", e.name)]
        return [(f"inst:{inst}", e.name)]

    def visit_SumExpr(self, e: ir.SumExpr, env: dict[str, int]) -> Sources:
        return _union(self.visit(e.args[0], {**env, e.name: i}) for i in _members(e.lo, e.hi))

    def visit_CallExpr(self, e: ir.CallExpr, env: dict[str, int]) -> Sources:
        return self._args(e.args, env)

    def visit_NegExpr(self, e: ir.NegExpr, env: dict[str, int]) -> Sources:
        return self._args(e.args, env)

    def visit_BinaryExpr(self, e: ir.BinaryExpr, env: dict[str, int]) -> Sources:
        return self._args(e.args, env)

    def _args(self, args: Sequence[ir.Expr], env: dict[str, int]) -> Sources:
        return _union(self.visit(a, env) for a in args)


def _sources(e: ir.Expr, env: dict[str, int], expand: bool, system: ir.System) -> Sources:
    """(node id, label) of everything `e` reads, with loop variables bound in `env`."""
    return _Sources(system, expand).visit(e, env)


def _index_value(idx: ir.Expr, env: dict[str, int]) -> int | None:
    if isinstance(idx, ir.NumExpr):
        return int(idx.num.value)
    if isinstance(idx, ir.RefExpr) and idx.name in env:
        return env[idx.name]
    return None


def picture(model: ir.Model, system_name: str, expand: bool = False) -> Picture:
    """The nodes and edges of `system_name`."""
    system = model.systems[system_name]
    pic = Picture(system_name)
    for p in system.inputs:
        if expand and p.count:
            for i in _members(*p.count):
                pic.nodes[f"in:{p.name}[{i}]"] = (f"{p.name}[{i}]", "input")
        else:
            label = f"{p.name}[{p.count[0]}..{p.count[1]}]" if p.count else p.name
            pic.nodes[f"in:{p.name}"] = (label, "input")
    for c in system.consts:
        pic.nodes[f"const:{c.name}"] = (c.name, "const")
    for inst in system.instances:
        members = _members(inst.lo, inst.hi)
        if expand and members:
            for i in members:
                nid = f"inst:{inst.name}[{i}]"
                pic.nodes[nid] = (f"{inst.name}[{i}]\n{inst.controller}", "controller")
                env = {inst.index_var: i} if inst.index_var else {}
                for a in inst.args:
                    for src, label in _sources(a, env, expand, system):
                        pic.add_edge(src, nid, label)
        else:
            nid = f"inst:{inst.name}"
            count = f" x{len(members)}" if members else ""
            pic.nodes[nid] = (f"{inst.name}\n{inst.controller}{count}", "controller")
            for a in inst.args:
                for src, label in _sources(a, {}, expand, system):
                    pic.add_edge(src, nid, label)
    outputs = {p.name for p in system.outputs}
    for assign in system.assigns:
        nid = f"sig:{assign.name}"
        pic.nodes[nid] = (assign.name, "output" if assign.name in outputs else "signal")
        for src, label in _sources(assign.expr, {}, expand, system):
            pic.add_edge(src, nid, label)
    # Edges from nodes that do not exist (e.g. a loop index) are dropped, not drawn.
    pic.edges = [e for e in pic.edges if e[0] in pic.nodes and e[1] in pic.nodes]
    return pic


def to_dot(pic: Picture) -> str:
    """Graphviz DOT text for `pic`."""
    shapes = {"input": "ellipse", "const": "note", "controller": "box", "signal": "ellipse",
              "output": "doublecircle"}

    def q(s: str) -> str:
        return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'

    lines = [f"digraph {q(pic.name)} {{", "  rankdir=LR;", "  node [fontname=Helvetica];"]
    for nid, (label, kind) in pic.nodes.items():
        lines.append(f"  {q(nid)} [label={q(label)}, shape={shapes[kind]}];")
    for src, dst, label in pic.edges:
        lines.append(f"  {q(src)} -> {q(dst)} [label={q(label)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _layers(pic: Picture) -> dict[str, int]:
    depth = {n: 0 for n in pic.nodes}
    for _ in range(len(pic.nodes)):
        changed = False
        for src, dst, _label in pic.edges:
            if depth[dst] < depth[src] + 1:
                depth[dst] = depth[src] + 1
                changed = True
        if not changed:
            break
    return depth


@dataclass
class Layout:
    """Where each node sits, and the route of each drawn edge: (src, dst) -> points from
    src to dst, through one waypoint per layer the edge skips (so it passes between boxes)."""

    pos: dict[str, tuple[float, float]]
    routes: dict[tuple[str, str], list[tuple[float, float]]]
    layers: int
    tallest: int


LAYER_GAP = 3.0


def layout(pic: Picture) -> Layout:
    """A layered layout: depth per node, a waypoint for every skipped layer, and within each
    layer the order of the mean row of what feeds it (the barycentre heuristic), which keeps
    edges short and crossings few."""
    depth = _layers(pic)
    pairs = list(dict.fromkeys((src, dst) for src, dst, _label in pic.edges))
    columns: dict[int, list[str]] = {}
    for n, d in depth.items():
        columns.setdefault(d, []).append(n)
    feeds: dict[str, list[str]] = {n: [] for n in pic.nodes}
    chains: dict[tuple[str, str], list[str]] = {}
    for src, dst in pairs:
        chain = [src]
        for d in range(depth[src] + 1, depth[dst]):
            way = f"way:{src}->{dst}@{d}"
            columns[d].append(way)
            feeds[way] = [chain[-1]]
            chain.append(way)
        feeds[dst].append(chain[-1])
        chain.append(dst)
        chains[(src, dst)] = chain
    row: dict[str, float] = {}
    for d in sorted(columns):
        nodes = columns[d]
        if d > 0:
            nodes.sort(key=lambda n: (sum(row[f] for f in feeds[n]) / len(feeds[n])
                                      if feeds[n] else 0.0))
        for k, n in enumerate(nodes):
            row[n] = float(k)
    tallest = max((len(v) for v in columns.values()), default=1)
    pos: dict[str, tuple[float, float]] = {}
    for d, nodes in columns.items():
        for k, n in enumerate(nodes):
            pos[n] = (d * LAYER_GAP, (len(nodes) - 1) / 2.0 - k)
    routes = {pair: [pos[n] for n in chain] for pair, chain in chains.items()}
    return Layout({n: pos[n] for n in pic.nodes}, routes, len(columns), tallest)


def draw(pic: Picture, path: str) -> None:
    """Draw `pic` left to right in layers (like the paper's Fig. 9); PNG or SVG by name."""
    import io

    import matplotlib.pyplot as plt

    fig = figure(pic)
    buf = io.BytesIO()
    fmt = "svg" if path.lower().endswith(".svg") else "png"
    fig.savefig(buf, format=fmt, dpi=150, bbox_inches="tight")
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def figure(pic: Picture) -> Any:
    """The matplotlib figure of `pic`: boxes, and arrows that end on the boxes' edges."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lay = layout(pic)
    fig, ax = plt.subplots(figsize=(3.0 + 2.6 * lay.layers, 1.2 + 0.75 * lay.tallest))
    colours = {"input": "#dbeafe", "const": "#fef3c7", "controller": "#dcfce7",
               "signal": "#f3f4f6", "output": "#fee2e2"}
    boxes = {}
    for n, (label, kind) in pic.nodes.items():
        x, y = lay.pos[n]
        boxes[n] = ax.text(x, y, label, ha="center", va="center", fontsize=7, zorder=3,
                           bbox={"boxstyle": "round,pad=0.3", "fc": colours[kind],
                                 "ec": "#374151"})
    labels: dict[tuple[str, str], list[str]] = {}
    for src, dst, label in pic.edges:
        labels.setdefault((src, dst), []).append(label)
    style = {"color": "#6b7280", "lw": 0.8, "mutation_scale": 9}
    for (src, dst), names in labels.items():
        points = lay.routes[(src, dst)]
        # Each leg is clipped to the box it leaves or enters (patchA / patchB), so an
        # arrow starts and ends on a box's edge whatever the label's width.
        for k in range(len(points) - 1):
            last = k == len(points) - 2
            ax.annotate("", xy=points[k + 1], xytext=points[k], zorder=4, arrowprops={
                **style, "arrowstyle": "-|>" if last else "-",
                "shrinkA": 1 if k == 0 else 0, "shrinkB": 1 if last else 0,
                "patchA": boxes[src].get_bbox_patch() if k == 0 else None,
                "patchB": boxes[dst].get_bbox_patch() if last else None})
        if pic.nodes[src][1] == "controller":
            # The outputs the edge carries, on its first leg just past the box, on a white
            # ground so that no other edge strikes through the text.
            (x0, y0), (x1, y1) = points[0], points[1]
            ax.text(x0 + 0.4 * (x1 - x0), y0 + 0.4 * (y1 - y0), ", ".join(names),
                    fontsize=6, color="#374151", ha="center", va="center", zorder=5,
                    bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none"})
    ax.set_xlim(-1.2, LAYER_GAP * max(lay.layers - 1, 0) + 1.2)
    ax.set_ylim(-lay.tallest / 2.0 - 0.5, lay.tallest / 2.0 + 0.5)
    ax.axis("off")
    ax.set_title(f"system {pic.name}")
    return fig
