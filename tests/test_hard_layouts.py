"""`--hard` random layouts: obstacles on the line, headings far off, always passable."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzydsl.sim.layouts import HARD_RULES, generate_layouts, main
from fuzzydsl.sim.robot import KHEPERA_II
from fuzzydsl.sim.scenarios import Scenario, load_scenarios
from fuzzydsl.sim.shortest_path import scenario_shortest_path, shortest_path

ROOT_MODELS = Path(__file__).resolve().parents[1] / "models"

BODY = KHEPERA_II.body_radius


def grid_passable(sc: Scenario, step: float = 4.0) -> bool:
    """Independent check: 8-connected flood fill of the free grid cells (body clearance)."""
    pts = np.array([sc.start, sc.target, *[(o.x, o.y) for o in sc.obstacles]])
    lo, hi = pts.min(axis=0) - 200.0, pts.max(axis=0) + 200.0
    xs, ys = np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = np.ones(gx.shape, dtype=bool)
    for o in sc.obstacles:
        free &= np.hypot(gx - o.x, gy - o.y) >= (o.r or 15.0) + BODY

    def cell(p: tuple[float, float]) -> tuple[int, int]:
        return round(float(p[0] - lo[0]) / step), round(float(p[1] - lo[1]) / step)

    a, b = cell(sc.start), cell(sc.target)
    seen, todo = {a}, deque([a])
    while todo:
        i, j = todo.popleft()
        if (i, j) == b:
            return True
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                n = (i + di, j + dj)
                if (0 <= n[0] < free.shape[0] and 0 <= n[1] < free.shape[1] and free[n]
                        and n not in seen):
                    seen.add(n)
                    todo.append(n)
    return False


def test_hard_layouts_obey_their_rules_and_are_passable() -> None:
    layouts = generate_layouts(40, 11, rules=HARD_RULES)
    assert len(layouts) == 40
    offsets = []
    for sc in layouts:
        assert 1 <= len(sc.obstacles) <= 3 and "hard" in sc.tags
        target = np.array(sc.target)
        bearing = math.atan2(target[1], target[0])
        off = math.remainder(sc.heading - bearing, 2 * math.pi)
        assert abs(off) <= math.radians(135.0) + 1e-3
        offsets.append(abs(off))
        unit = target / np.hypot(*target)
        for o in sc.obstacles:
            c = np.array([o.x, o.y])
            across = abs(float(unit[0] * c[1] - unit[1] * c[0]))
            assert across <= HARD_RULES.lateral + 0.2  # centres are rounded to 0.1 mm
            assert 0 < float(c @ unit) < float(np.hypot(*target))
        p = scenario_shortest_path(sc, margin=HARD_RULES.feasible_margin or 0.0)
        assert p.feasible, sc.name
        assert grid_passable(sc), sc.name
    # The offsets fill the range: some layouts start facing well away from the target.
    assert max(offsets) > math.radians(100.0)
    # Some obstacle pairs leave no room for the robot between them: the hard part.
    assert any(
        math.hypot(p.x - q.x, p.y - q.y) < 2 * (15 + BODY)
        for sc in layouts for i, p in enumerate(sc.obstacles) for q in sc.obstacles[i + 1:])


def test_hard_layouts_are_seeded_and_read_back_from_the_file(tmp_path: Path) -> None:
    out = tmp_path / "hard.yaml"
    assert main([str(out), "--count", "8", "--seed", "3", "--hard"]) == 0
    text = out.read_text()
    assert "--seed 3 --hard" in text.splitlines()[1]
    read = load_scenarios(out).scenarios
    assert read == tuple(generate_layouts(8, 3, rules=HARD_RULES))
    assert generate_layouts(8, 4, rules=HARD_RULES) != list(read)


def test_the_grid_check_sees_a_closed_ring() -> None:
    ring = tuple({"x": 200 + 90 * math.cos(k * math.pi / 4), "y": 90 * math.sin(k * math.pi / 4),
                  "r": 20.0} for k in range(8))
    sc = Scenario(name="ring", target=(200, 0), obstacles=ring)
    assert not grid_passable(sc)
    assert not scenario_shortest_path(sc).feasible


def grid_connected(discs: list[tuple[float, float, float]], start: tuple[float, float],
                   target: tuple[float, float], clearance: float, step: float) -> bool:
    """Independent check: the free cells (centres at least `clearance` from every disc) of a
    grid with a free border, flooded 8-connected from the start's cell by array dilation."""
    pts = np.array([start, target, *[(x, y) for x, y, _ in discs]])
    border = max((r for *_, r in discs), default=0.0) + clearance + 3 * step
    lo, hi = pts.min(axis=0) - border, pts.max(axis=0) + border
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step),
                         indexing="ij")
    free = np.ones(gx.shape, dtype=bool)
    for x, y, r in discs:
        free &= np.hypot(gx - x, gy - y) >= r + clearance
    a, b = (tuple(round(float(v)) for v in (np.asarray(p) - lo) / step)
            for p in (start, target))
    if not (free[a] and free[b]):
        return False
    reach = np.zeros_like(free)
    reach[a] = True
    while True:
        grown = reach.copy()
        grown[1:] |= grown[:-1].copy()
        grown[:-1] |= grown[1:].copy()
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        grown &= free
        if grown[b]:
            return True
        if np.array_equal(grown, reach):
            return False
        reach = grown


def test_random_81_of_the_test_set_is_passable_with_the_margin_around_its_closed_gaps() -> None:
    """The layout the unguarded robust model collided on (docs/reproduction.md, 8.3), drawn again
    from its seed: two closed gaps in a wall of three obstacles, with a way round its end."""
    drawn = generate_layouts(81, 303, rules=HARD_RULES)[80]
    kept = load_scenarios(ROOT_MODELS / "scenarios" / "hard_test.yaml").scenarios[80]
    assert drawn == kept and drawn.name == "random-81"
    c = [np.array([o.x, o.y]) for o in drawn.obstacles]
    # Surfaces 39.7 and 68.3 mm apart: neither gap lets the 70 mm body through.
    assert float(np.hypot(*(c[0] - c[2]))) - 30 < 2 * BODY
    assert float(np.hypot(*(c[1] - c[2]))) - 30 < 2 * BODY
    margin = HARD_RULES.feasible_margin or 0.0
    path = scenario_shortest_path(drawn, margin=margin)
    assert path.feasible
    # The path itself keeps body + margin from every obstacle (arcs drawn as chords cut in
    # by at most 0.01 mm) and goes round the wall's far end, past (58.7, 163.9).
    for o in drawn.obstacles:
        assert np.hypot(*(path.points - [o.x, o.y]).T).min() >= 15 + BODY + margin - 0.02
    assert path.points[:, 1].max() > 163.9 + 15 + BODY
    assert grid_connected([(o.x, o.y, 15.0) for o in drawn.obstacles], drawn.start,
                          drawn.target, BODY + margin + 2.0, 2.0)


@st.composite
def ring_layouts(draw: st.DrawFn) -> tuple[list[tuple[float, float, float]], float]:
    """Discs on a ring round the target (closed or not, by their sizes and jitter), a few
    more between start and target, and a clearance: passable and closed cases both."""
    k = draw(st.integers(3, 9))
    ring = draw(st.floats(60.0, 130.0))
    discs = []
    for i in range(k):
        angle = 2 * math.pi * (i + draw(st.floats(-0.3, 0.3))) / k
        discs.append((300 + ring * math.cos(angle), ring * math.sin(angle),
                      draw(st.floats(8.0, 30.0))))
    for _ in range(draw(st.integers(0, 2))):
        discs.append((draw(st.floats(60.0, 160.0)), draw(st.floats(-80.0, 80.0)),
                      draw(st.floats(8.0, 30.0))))
    return discs, BODY + draw(st.floats(0.0, 15.0))


@settings(max_examples=15)
@given(ring_layouts())
def test_the_feasibility_check_agrees_with_a_grid_flood_fill(
        case: tuple[list[tuple[float, float, float]], float]) -> None:
    discs, clearance = case
    step = 4.0
    feasible = shortest_path((0.0, 0.0), (300.0, 0.0), discs, clearance).feasible
    # A grid path a step clear of the wider discs is a path; none a step within them, none.
    if grid_connected(discs, (0.0, 0.0), (300.0, 0.0), clearance + step, step):
        assert feasible
    if not grid_connected(discs, (0.0, 0.0), (300.0, 0.0), clearance - step, step):
        assert not feasible


def test_prepend_puts_another_files_scenarios_first(tmp_path: Path) -> None:
    paper = ROOT_MODELS / "scenarios" / "paper.yaml"
    out = tmp_path / "train.yaml"
    assert main([str(out), "--count", "3", "--seed", "7", "--hard", "--prepend", str(paper)]) == 0
    got = load_scenarios(out).scenarios
    fixed = load_scenarios(paper).scenarios
    assert [s.name for s in got[:len(fixed)]] == [s.name for s in fixed]
    for g, f in zip(got, fixed, strict=False):
        assert (g.start, g.heading, g.target, g.obstacles) == (f.start, f.heading, f.target,
                                                                f.obstacles)
        assert g.paper is None  # a layout file holds no paper values
    assert got[len(fixed):] == tuple(generate_layouts(3, 7, rules=HARD_RULES))


def test_prepend_refuses_obstacles_of_another_radius(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    other = tmp_path / "big.yaml"
    other.write_text("scenarios:\n  - {name: a, target: [300, 0], obstacles: [[150, 0, 40]]}\n")
    assert main([str(tmp_path / "o.yaml"), "--count", "2", "--seed", "1",
                 "--prepend", str(other)]) == 2
    err = capsys.readouterr().err
    assert "only disc obstacles of radius 15 mm" in err and "(a)" in err
    assert not (tmp_path / "o.yaml").exists()
