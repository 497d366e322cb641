"""The shortest collision-free path of the robot's disc among disc obstacles: the yardstick for J.

In configuration space the robot is its centre point and every obstacle a disc grown by the
body radius (plus an optional margin). A shortest path among discs is made of straight pieces
tangent to the discs (or ending at start and target) and arcs along the disc boundaries, so
it lies in the tangent graph: nodes are start, target and the tangent points of every
point-circle and circle-circle tangent, edges are tangent segments that enter no grown disc
and boundary arcs between neighbouring tangent points that no other grown disc covers.
Dijkstra on that graph gives the exact length (docs/simulation.md, "Shortest path").

Walls are not handled: a scenario with walls gets no yardstick (an infeasible result saying so).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fuzzydsl.sim.robot import KHEPERA_II, RobotSpec
from fuzzydsl.sim.scenarios import DEFAULT_OBSTACLE_RADIUS, Scenario

F64 = NDArray[np.float64]
TAU = 2.0 * math.pi
# Tangent points sit on their circle up to rounding; a segment may touch a disc, not enter it.
EPS = 1e-7
# Arcs are drawn as chords that cut into the disc by at most this much (mm).
SAGITTA = 0.01


@dataclass(frozen=True)
class ShortestPath:
    """Length (mm, inf when infeasible), the path as an (n, 2) polyline, and why not, if not."""

    length: float
    points: F64 = field(repr=False)
    reason: str | None = None

    @property
    def feasible(self) -> bool:
        """Whether a collision-free path exists."""
        return self.reason is None


def _infeasible(reason: str) -> ShortestPath:
    return ShortestPath(math.inf, np.zeros((0, 2)), reason)


@dataclass
class _Graph:
    """Nodes (points, and for tangent points their circle and angle) and undirected edges."""

    points: list[tuple[float, float]] = field(default_factory=list)
    on_circle: dict[int, list[tuple[float, int]]] = field(default_factory=dict)
    # node -> [(neighbour, length, arc) ...]; arc = (circle, start angle, sweep) or None.
    edges: dict[int, list[tuple[int, float, tuple[int, float, float] | None]]] = field(
        default_factory=dict)

    def node(self, p: tuple[float, float], circle: int | None = None,
             angle: float = 0.0) -> int:
        self.points.append(p)
        k = len(self.points) - 1
        self.edges[k] = []
        if circle is not None:
            self.on_circle.setdefault(circle, []).append((angle % TAU, k))
        return k

    def link(self, a: int, b: int, length: float,
             arc: tuple[int, float, float] | None = None) -> None:
        self.edges[a].append((b, length, arc))
        self.edges[b].append((a, length, arc))


def _segment_clear(a: F64, b: F64, centres: F64, radii: F64) -> bool:
    """Whether the segment a-b stays out of every open disc (touching is allowed)."""
    if centres.size == 0:
        return True
    d = b - a
    dd = float(d @ d)
    t = np.zeros(len(centres)) if dd == 0 else np.clip((centres - a) @ d / dd, 0.0, 1.0)
    nearest = a + t[:, None] * d
    gap = np.hypot(*(centres - nearest).T) - radii
    return bool(np.all(gap >= -EPS * np.maximum(1.0, radii)))


def _covered(i: int, centres: F64, radii: F64) -> list[tuple[float, float]]:
    """Angular intervals (start, width) of circle i lying inside another open disc."""
    out = []
    ci, ri = centres[i], radii[i]
    for j in range(len(radii)):
        if j == i:
            continue
        dx, dy = centres[j] - ci
        d = math.hypot(dx, dy)
        rj = radii[j]
        if d >= ri + rj or d + rj <= ri:
            continue  # apart, or disc j inside circle i without reaching its boundary
        if d + ri <= rj:
            out.append((0.0, TAU))  # circle i lies wholly inside disc j
            continue
        half = math.acos(max(-1.0, min(1.0, (ri * ri + d * d - rj * rj) / (2.0 * ri * d))))
        out.append(((math.atan2(dy, dx) - half) % TAU, 2.0 * half))
    return out


def _arc_clear(a: float, sweep: float, covered: list[tuple[float, float]]) -> bool:
    """Whether the arc from angle a counter-clockwise over `sweep` avoids every interval."""
    for start, width in covered:
        if width >= TAU:
            return False
        s = (start - a) % TAU  # where the interval begins, measured from the arc's start
        if s < sweep - EPS or s + width > TAU + EPS:
            return False
    return True


def _point_tangents(p: F64, c: F64, r: float) -> list[tuple[F64, float]]:
    """Tangent points (and their angles on the circle) seen from p outside the circle."""
    dx, dy = p - c
    d = math.hypot(dx, dy)
    base = math.atan2(dy, dx)
    if d <= r * (1.0 + EPS):
        return [(c + r * np.array([math.cos(base), math.sin(base)]), base)]
    spread = math.acos(r / d)
    return [(c + r * np.array([math.cos(t), math.sin(t)]), t) for t in (base - spread,
                                                                       base + spread)]


def _bitangents(ci: F64, ri: float, cj: F64, rj: float
                ) -> list[tuple[F64, float, F64, float]]:
    """The common tangents of two circles: (point on i, its angle, point on j, its angle)."""
    dx, dy = cj - ci
    d = math.hypot(dx, dy)
    out: list[tuple[F64, float, F64, float]] = []
    if d == 0:
        return out
    base = math.atan2(dy, dx)
    # A tangent with unit normal n touches i at ci + ri n and j at cj + s rj n, with s = +1
    # (outer tangents) or -1 (inner ones); perpendicularity gives (cj - ci) . n = ri - s rj.
    for s in (1.0, -1.0):
        k = ri - s * rj
        if abs(k) > d:
            continue
        spread = math.acos(k / d)
        for t in (base - spread, base + spread):
            n = np.array([math.cos(t), math.sin(t)])
            tj = t if s > 0 else t + math.pi
            out.append((ci + ri * n, t, cj + s * rj * n, tj))
    return out


def shortest_path(start: Sequence[float] | F64, target: Sequence[float] | F64,
                  discs: Sequence[tuple[float, float, float]], clearance: float
                  ) -> ShortestPath:
    """Shortest path of a disc of radius `clearance` from start to target among `discs`.

    `discs` are (x, y, r) obstacles; each grows by `clearance` (the robot's radius plus any
    margin). Infeasible when start or target lies inside a grown disc or no way leads through.
    """
    s = np.asarray(start, dtype=np.float64)
    t = np.asarray(target, dtype=np.float64)
    arr = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
    centres, radii = arr[:, :2], arr[:, 2] + clearance
    for name, p in (("start", s), ("target", t)):
        inside = np.hypot(*(centres - p).T) < radii * (1.0 - EPS)
        if inside.any():
            k = int(np.argmax(inside))
            return _infeasible(f"the {name} is within {radii[k]:g} mm of obstacle {k + 1}'s "
                               "centre: the robot would overlap it")
    g = _Graph()
    a, b = g.node((float(s[0]), float(s[1]))), g.node((float(t[0]), float(t[1])))
    if _segment_clear(s, t, centres, radii):
        g.link(a, b, float(np.hypot(*(t - s))))
    for i in range(len(radii)):
        for end, p in ((a, s), (b, t)):
            for q, angle in _point_tangents(p, centres[i], radii[i]):
                if _segment_clear(p, q, centres, radii):
                    g.link(end, g.node((float(q[0]), float(q[1])), i, angle),
                           float(np.hypot(*(q - p))))
        for j in range(i + 1, len(radii)):
            for p, ti, q, tj in _bitangents(centres[i], radii[i], centres[j], radii[j]):
                if _segment_clear(p, q, centres, radii):
                    u = g.node((float(p[0]), float(p[1])), i, ti)
                    v = g.node((float(q[0]), float(q[1])), j, tj)
                    g.link(u, v, float(np.hypot(*(q - p))))
    for i, nodes in g.on_circle.items():
        covered = _covered(i, centres, radii)
        nodes.sort()
        for k in range(len(nodes) if len(nodes) > 1 else 0):
            (t0, u), (t1, v) = nodes[k], nodes[(k + 1) % len(nodes)]
            sweep = (t1 - t0) % TAU
            if _arc_clear(t0, sweep, covered):
                g.link(u, v, float(radii[i]) * sweep, (i, t0, sweep))
    return _dijkstra(g, a, b, centres, radii)


def _dijkstra(g: _Graph, a: int, b: int, centres: F64, radii: F64) -> ShortestPath:
    dist = {a: 0.0}
    back: dict[int, tuple[int, tuple[int, float, float] | None]] = {}
    heap = [(0.0, a)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == b:
            break
        for v, w, arc in g.edges[u]:
            if d + w < dist.get(v, math.inf):
                dist[v] = d + w
                back[v] = (u, arc)
                heapq.heappush(heap, (d + w, v))
    if b not in done:
        return _infeasible("no collision-free path: the obstacles close every way to the target")
    chain = [b]
    arcs: list[tuple[int, float, float] | None] = []
    while chain[-1] != a:
        u, arc = back[chain[-1]]
        chain.append(u)
        arcs.append(arc)
    chain.reverse()
    arcs.reverse()
    pts = [np.array(g.points[a])]
    for u, v, arc in zip(chain[:-1], chain[1:], arcs, strict=True):
        if arc is not None:
            pts += _arc_points(g.points[u], arc, centres, radii)
        pts.append(np.array(g.points[v]))
    return ShortestPath(dist[b], np.array(pts))


def _arc_points(frm: tuple[float, float], arc: tuple[int, float, float], centres: F64,
                radii: F64) -> list[F64]:
    """Interior points of an arc edge, in travel order from `frm`, chords within SAGITTA."""
    i, t0, sweep = arc
    r = float(radii[i])
    step = 2.0 * math.acos(max(-1.0, 1.0 - SAGITTA / r))
    n = max(1, math.ceil(sweep / step))
    angles = t0 + sweep * np.arange(1, n) / n
    c = centres[i]
    start = c + r * np.array([math.cos(t0), math.sin(t0)])
    if math.hypot(frm[0] - start[0], frm[1] - start[1]) > 1e-6 * max(1.0, r):
        angles = angles[::-1]  # walked clockwise: from the arc's far end back
    return [c + r * np.array([math.cos(x), math.sin(x)]) for x in angles]


def scenario_shortest_path(scenario: Scenario, robot: RobotSpec = KHEPERA_II,
                           margin: float = 0.0) -> ShortestPath:
    """The yardstick of one scenario: the robot's shortest path (keeping `margin` mm more)."""
    if scenario.walls:
        return _infeasible("the scenario has walls, which the shortest path does not handle")
    discs = [(o.x, o.y, o.r if o.r is not None else DEFAULT_OBSTACLE_RADIUS)
             for o in scenario.obstacles]
    return shortest_path(scenario.start, scenario.target, discs, robot.body_radius + margin)


def shortest_lengths(scenarios: Sequence[Scenario], robot: RobotSpec = KHEPERA_II
                     ) -> list[float | None]:
    """Each scenario's shortest path length (mm), None where none exists or walls stand."""
    out: list[float | None] = []
    for sc in scenarios:
        p = scenario_shortest_path(sc, robot)
        out.append(p.length if p.feasible else None)
    return out


def ratio(j: float, shortest: float | None) -> float | None:
    """J / shortest, None without a yardstick (or a zero-length one: start on the target)."""
    return j / shortest if shortest else None
