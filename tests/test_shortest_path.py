"""The shortest-path yardstick against hand-solved cases and geometric invariants."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fuzzydsl.sim.robot import KHEPERA_II
from fuzzydsl.sim.scenarios import Scenario, load_scenarios
from fuzzydsl.sim.shortest_path import SAGITTA, scenario_shortest_path, shortest_path

BODY = KHEPERA_II.body_radius


def detour_over(a: float, h: float, big_r: float) -> float:
    """Start (-a, 0) to target (a, 0) over the top of a disc of radius big_r centred (0, h).

    Two tangents of length sqrt(d^2 - R^2) (d = centre distance of the ends) and the arc
    between their tangent points: the upper tangent point from the start lies at angle
    pi + alpha - acos(R/d) (alpha = atan(h/a)) and, by mirror symmetry, the target's at
    -alpha + acos(R/d), so the arc spans pi + 2 alpha - 2 acos(R/d).
    """
    d = math.hypot(a, h)
    alpha = math.atan2(h, a)
    return 2 * math.sqrt(d * d - big_r * big_r) + big_r * (
        math.pi + 2 * alpha - 2 * math.acos(big_r / d))


def min_gap(points: np.ndarray, discs: list[tuple[float, float, float]]) -> float:
    """Least distance from the densely resampled polyline to any disc surface (r grown by BODY)."""
    dense = [points[:1]]
    for p, q in itertools.pairwise(points):
        n = max(2, int(math.hypot(*(q - p)) / 0.25) + 2)
        dense.append(p + np.linspace(0.0, 1.0, n)[1:, None] * (q - p))
    pts = np.concatenate(dense)
    return min((float(np.min(np.hypot(pts[:, 0] - x, pts[:, 1] - y))) - r - BODY
                for x, y, r in discs), default=math.inf)


def polyline_length(points: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def test_no_obstacle_is_the_straight_line() -> None:
    p = shortest_path((0, 0), (300, 400), [], BODY)
    assert p.feasible and p.reason is None
    assert math.isclose(p.length, 500.0, rel_tol=1e-12)
    assert np.allclose(p.points, [[0, 0], [300, 400]])


def test_one_obstacle_on_the_line_is_two_tangents_and_an_arc() -> None:
    # Paper scenario ix-2: the obstacle (r 15) sits at the middle of the diagonal.
    p = shortest_path((0, 0), (300, 300), [(150, 150, 15)], BODY)
    d, big_r = math.hypot(150, 150), 15 + BODY
    expected = 2 * math.sqrt(d * d - big_r**2) + big_r * (math.pi - 2 * math.acos(big_r / d))
    assert math.isclose(p.length, expected, rel_tol=1e-12)
    assert math.isclose(p.length, 436.104675, abs_tol=1e-6)
    assert math.isclose(detour_over(d, 0.0, big_r), expected, rel_tol=1e-12)
    assert min_gap(p.points, [(150, 150, 15)]) >= -SAGITTA
    assert expected - 0.01 <= polyline_length(p.points) <= expected + 1e-9


def test_an_obstacle_beside_the_line_leaves_it_straight() -> None:
    # The grown disc (radius 50) reaches y = 49, short of the line y = 0.
    p = shortest_path((0, 0), (400, 0), [(200, 99, 15)], BODY)
    assert math.isclose(p.length, 400.0, rel_tol=1e-12)
    assert len(p.points) == 2


def test_a_gap_narrower_than_the_robot_forces_the_detour_around_the_pair() -> None:
    # Surfaces 50 mm apart, the robot 70 mm wide: the grown discs overlap across the line,
    # so the path goes over the upper disc (or, the same length, under the lower one).
    discs = [(0.0, 40.0, 15.0), (0.0, -40.0, 15.0)]
    p = shortest_path((-200, 0), (200, 0), discs, BODY)
    expected = detour_over(200.0, 40.0, 50.0)
    assert math.isclose(p.length, expected, rel_tol=1e-12)
    assert min_gap(p.points, discs) >= -SAGITTA
    # Wider than the robot (surfaces 80 mm apart): straight through the gap.
    wide = shortest_path((-200, 0), (200, 0), [(0.0, 55.0, 15.0), (0.0, -55.0, 15.0)], BODY)
    assert math.isclose(wide.length, 400.0, rel_tol=1e-12)


def test_discs_that_just_touch_leave_a_zero_width_way_through() -> None:
    # Paper scenario x-2: surfaces 70 mm apart, the robot 70 mm wide, so the grown discs
    # (R = 50) touch at (150, 150). The point reflection about it swaps start and target and
    # the two discs, so the path is twice start -> tangent to disc 1 -> arc to the touch
    # point (angle 0 on disc 1). The lower tangent point lies at atan2(-150, -100) +
    # acos(R / d), d = |(100, 150)|.
    d, big_r = math.hypot(100, 150), 50.0
    sweep = -(math.atan2(-150, -100) + math.acos(big_r / d))
    expected = 2 * (math.sqrt(d * d - big_r**2) + big_r * sweep)
    discs = [(100.0, 150.0, 15.0), (200.0, 150.0, 15.0)]
    p = shortest_path((0, 0), (300, 300), discs, BODY)
    assert math.isclose(p.length, expected, rel_tol=1e-12)
    assert math.isclose(p.length, 433.313912, abs_tol=1e-6)
    assert min(np.hypot(*(p.points - [150, 150]).T)) < 1e-9  # through the touch point
    # Any margin closes the gap: around both discs, no longer through the middle.
    assert shortest_path((0, 0), (300, 300), discs, BODY + 1e-6).length > expected + 20


def test_a_closed_ring_makes_the_target_unreachable() -> None:
    ring = [(200 + 90 * math.cos(k * math.pi / 4), 90 * math.sin(k * math.pi / 4), 20.0)
            for k in range(8)]
    p = shortest_path((0, 0), (200, 0), ring, BODY)
    assert not p.feasible and p.length == math.inf and len(p.points) == 0
    assert p.reason == "no collision-free path: the obstacles close every way to the target"


def test_a_start_inside_a_grown_disc_is_infeasible() -> None:
    p = shortest_path((0, 0), (300, 0), [(40, 0, 15)], BODY)
    assert not p.feasible and p.length == math.inf
    assert p.reason == ("the start is within 50 mm of obstacle 1's centre: the robot would "
                        "overlap it")
    q = shortest_path((0, 0), (300, 0), [(300, 45, 15)], BODY)
    assert q.reason is not None and q.reason.startswith("the target is within 50 mm")


def test_a_margin_widens_the_detour() -> None:
    sc = Scenario(name="m", target=(300, 300), obstacles=({"x": 150, "y": 150, "r": 15},))
    plain, wide = scenario_shortest_path(sc), scenario_shortest_path(sc, margin=10.0)
    d = math.hypot(150, 150)
    assert math.isclose(wide.length, detour_over(d, 0.0, 60.0), rel_tol=1e-12)
    assert wide.length > plain.length


def test_walls_are_refused_with_a_reason() -> None:
    sc = Scenario(name="w", target=(300, 0), walls=({"start": (0, 100), "end": (300, 100)},))
    p = scenario_shortest_path(sc)
    assert not p.feasible and "walls" in (p.reason or "")


def test_paper_scenarios_have_feasible_yardsticks_below_the_papers_tuned_J() -> None:
    for sc in load_scenarios("models/scenarios/paper.yaml").scenarios:
        p = scenario_shortest_path(sc)
        discs = [(o.x, o.y, o.r or 15.0) for o in sc.obstacles]
        assert p.feasible
        assert math.hypot(*np.subtract(sc.target, sc.start)) <= p.length
        assert sc.paper is not None and p.length < sc.paper.J_after
        assert min_gap(p.points, discs) >= -SAGITTA


def _segment_gap(p: np.ndarray, q: np.ndarray, discs: list[tuple[float, float, float]]
                 ) -> float:
    return min_gap(np.array([p, q]), discs)


disc_st = st.tuples(st.floats(20, 380), st.floats(-120, 120), st.floats(5, 40))


@given(st.lists(disc_st, min_size=1, max_size=3))
def test_shortest_lies_between_the_line_and_any_hand_built_detour(
        discs: list[tuple[float, float, float]]) -> None:
    start, target = np.array([0.0, 0.0]), np.array([400.0, 0.0])
    p = shortest_path(start, target, discs, BODY)
    ends_free = all(math.hypot(x - e[0], y - e[1]) >= r + BODY
                    for x, y, r in discs for e in (start, target))
    # Detours through one waypoint above or below the obstacles: S -> W -> T, checked free.
    detours = []
    for wy in (-400.0, -250.0, -180.0, -130.0, 130.0, 180.0, 250.0, 400.0):
        for wx in (100.0, 200.0, 300.0):
            w = np.array([wx, wy])
            if ends_free and min(_segment_gap(start, w, discs), _segment_gap(w, target, discs)
                                 ) >= 0:
                detours.append(float(np.hypot(*w) + np.hypot(*(target - w))))
    if not ends_free:
        assert not p.feasible
        return
    if detours:
        assert p.feasible
    if not p.feasible:
        assert not detours
        return
    assert p.length >= 400.0 - 1e-9
    assert all(p.length <= d + 1e-9 for d in detours)
    assert min_gap(p.points, discs) >= -SAGITTA
    # The polyline's chords are shorter than the arcs they stand for, never longer.
    assert p.length - 0.5 <= polyline_length(p.points) <= p.length + 1e-9
    assert np.allclose(p.points[0], start) and np.allclose(p.points[-1], target)
