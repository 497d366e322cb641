"""The simulator's fast paths agree bit for bit with the straightforward formulas they replace.

`_reference_*` below are the simulator as first written ((B, K) geometry recomputed for clearance,
argmin and take_along_axis, np.clip, np.sinc, three np.where freezes per step); the fast code
must give the same bits, not merely close numbers, so that results never move.
"""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import fuzzydsl
from fuzzydsl.sim import KHEPERA_II, Observation, RobotSpec, SimResult, closed_loop, simulate
from fuzzydsl.sim.kinematics import _sinc, arc_step, arc_step_and_advance, saturate, wrap_angle
from fuzzydsl.sim.model_policy import make_policy
from fuzzydsl.sim.scenario_arrays import scenario_arrays
from fuzzydsl.sim.scenarios import Scenario, ScenarioSet, load_scenarios, parse_scenarios
from fuzzydsl.sim.sensing import (
    ObstacleField,
    _wrap_large,
    bearings,
    clearance,
    field_arrays,
    geometry,
    proximity_readings,
    target_polar,
)

FloatArray = NDArray[np.float64]
ROOT = Path(__file__).resolve().parents[1]
WALLS = """
defaults: {dt: 0.01, t_max: 4}
scenarios:
  - {name: w1, heading: 0, target: [400, 0], obstacles: [[150, 60]],
     walls: [{start: [250, -100], end: [250, 30]}, {start: [-50, 120], end: [450, 120]}]}
  - {name: w2, heading: pi/2, target: [0, 400],
     walls: [{start: [-80, 200], end: [30, 200]}, {start: [60, 60], end: [60, 60]}]}
  - {name: w3, heading: pi, target: [300, 100], obstacles: [[100, 50, 20], [200, 0], [-60, 0, 10]]}
  - {name: w4, heading: 0, target: [10, 0]}
  - {name: w5, heading: 0, target: [300, 0], obstacles: [[40, 0]]}
"""


def _same(a: NDArray[Any], b: NDArray[Any]) -> bool:
    """Equal shapes and bits (signed zeros included; nan equals nan)."""
    a, b = np.asarray(a), np.asarray(b)
    return bool(
        a.shape == b.shape
        and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
        and np.array_equal(np.signbit(a), np.signbit(b))
    )


# ---- the reference: the simulator's original formulas ----------------------------------------


def _reference_geometry(
    x: FloatArray, y: FloatArray, alpha: FloatArray, field: ObstacleField, body_radius: float
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    dx = field.discs[:, :, 0] - x[:, None]
    dy = field.discs[:, :, 1] - y[:, None]
    radius = field.discs[:, :, 2]
    centre_dist = np.hypot(dx, dy)
    ds = centre_dist - body_radius - radius
    db = wrap_angle(np.arctan2(dy, dx) - alpha[:, None])
    ratio = np.divide(radius, centre_dist, out=np.ones_like(radius), where=centre_dist > radius)
    dw = np.arcsin(np.clip(ratio, 0.0, 1.0))
    x0, y0 = field.walls[:, :, 0], field.walls[:, :, 1]
    ex, ey = field.walls[:, :, 2] - x0, field.walls[:, :, 3] - y0
    px, py = x[:, None] - x0, y[:, None] - y0
    length_sq = ex * ex + ey * ey
    t = np.divide(px * ex + py * ey, length_sq, out=np.zeros_like(ex), where=length_sq > 0)
    t = np.clip(t, 0.0, 1.0)
    qx, qy = x0 + t * ex - x[:, None], y0 + t * ey - y[:, None]
    ws = np.hypot(qx, qy) - body_radius
    wb = wrap_angle(np.arctan2(qy, qx) - alpha[:, None])
    mask = np.concatenate([field.disc_mask, field.wall_mask], axis=1)
    return (
        np.concatenate([ds, ws], axis=1),
        np.concatenate([db, wb], axis=1),
        np.concatenate([dw, np.zeros_like(ws)], axis=1),
        mask,
    )


def _reference_clearance(
    x: FloatArray, y: FloatArray, field: ObstacleField, body_radius: float
) -> FloatArray:
    surface, _, _, mask = _reference_geometry(x, y, np.zeros_like(x), field, body_radius)
    return np.min(np.where(mask, surface, np.inf), axis=1, initial=np.inf)


def _reference_readings(
    x: FloatArray, y: FloatArray, alpha: FloatArray, field: ObstacleField, robot: RobotSpec
) -> tuple[FloatArray, FloatArray]:
    surface, bearing, half_width, mask = _reference_geometry(x, y, alpha, field, robot.body_radius)
    axes = robot.sensor_angle_array()
    off_axis = np.abs(wrap_angle(bearing[:, None, :] - axes[None, :, None]))
    visible = (
        mask[:, None, :]
        & (surface[:, None, :] <= robot.sensor_range)
        & (off_axis <= robot.sensor_half_fov + half_width[:, None, :])
    )
    seen = np.where(visible, np.maximum(surface[:, None, :], 0.0), np.inf)
    batch = x.shape[0]
    if not seen.shape[2]:
        return (
            np.full((batch, axes.size), robot.no_detection_distance),
            np.broadcast_to(wrap_angle(axes), (batch, axes.size)).copy(),
        )
    nearest = np.argmin(seen, axis=2)
    any_seen = np.isfinite(seen).any(axis=2)
    d_near = np.take_along_axis(seen, nearest[:, :, None], axis=2)[:, :, 0]
    phi_near = np.take_along_axis(
        np.broadcast_to(bearing[:, None, :], seen.shape), nearest[:, :, None], axis=2
    )[:, :, 0]
    d = np.where(any_seen, d_near, robot.no_detection_distance)
    phi = np.where(any_seen, phi_near, np.broadcast_to(wrap_angle(axes), (batch, axes.size)))
    return d, phi


def _reference_arc_step(
    x: FloatArray, y: FloatArray, alpha: FloatArray, vr: FloatArray, vl: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    v, omega = 0.5 * (vr + vl), (vr - vl) / KHEPERA_II.wheel_base
    half_turn = 0.5 * omega * dt
    chord = v * dt * np.sinc(half_turn / np.pi)
    mid = alpha + half_turn
    return x + chord * np.cos(mid), y + chord * np.sin(mid), wrap_angle(alpha + 2.0 * half_turn)


def _reference_simulate(
    policy: object, scenarios: ScenarioSet, n_variants: int, dt: float, t_max: float
) -> tuple[FloatArray, ...]:
    """The original loop: (J, min_clearance, stop time, reached, collided, timed_out, x, y, a)."""
    robot = KHEPERA_II
    items = scenarios.scenarios
    batch = n_variants * len(items)
    n_steps = math.ceil(t_max / dt - 1e-9)
    lay = scenario_arrays(items, n_variants)
    x, y, alpha = lay.start[:, 0].copy(), lay.start[:, 1].copy(), lay.heading.copy()
    tx, ty = lay.target[:, 0], lay.target[:, 1]
    path, stop_step = np.zeros(batch), np.zeros(batch, dtype=np.int64)
    min_gap = _reference_clearance(x, y, lay.field, robot.body_radius)
    collided = min_gap < 0.0
    reached = ~collided & (np.hypot(tx - x, ty - y) <= robot.reach_tolerance)
    active = ~(collided | reached)
    poses = [(x, y, alpha)]
    step = 0
    while step < n_steps and active.any():
        d_t, phi_t = target_polar(x, y, alpha, tx, ty)
        d_o, phi_o = _reference_readings(x, y, alpha, lay.field, robot)
        vr, vl = policy(Observation(d_t, phi_t, d_o, phi_o))  # type: ignore[operator]
        vr = np.clip(vr, -robot.max_wheel_speed, robot.max_wheel_speed)
        vl = np.clip(vl, -robot.max_wheel_speed, robot.max_wheel_speed)
        nx, ny, na = _reference_arc_step(x, y, alpha, vr, vl, dt)
        x, y, alpha = np.where(active, nx, x), np.where(active, ny, y), np.where(active, na, alpha)
        path += np.where(active, np.abs(0.5 * (vr + vl)) * dt, 0.0)
        step += 1
        gap = _reference_clearance(x, y, lay.field, robot.body_radius)
        min_gap = np.where(active, np.minimum(min_gap, gap), min_gap)
        hit = active & (gap < 0.0)
        arrived = active & ~hit & (np.hypot(tx - x, ty - y) <= robot.reach_tolerance)
        collided |= hit
        reached |= arrived
        stop_step = np.where(hit | arrived, step, stop_step)
        active &= ~(hit | arrived)
        poses.append((x, y, alpha))
    stop_step = np.where(active, step, stop_step)
    stacked = np.asarray(poses)
    return (path, min_gap, stop_step * dt, reached, collided, active, *stacked.transpose(1, 2, 0))


# ---- kernels ----------------------------------------------------------------------------------

coords = st.floats(-400.0, 400.0, allow_nan=False)
headings = st.floats(-10.0, 10.0, allow_nan=False)


@st.composite
def fields_and_poses(draw: st.DrawFn) -> tuple[ObstacleField, FloatArray, FloatArray, FloatArray]:
    """A padded batch of discs (radius 0 allowed) and walls (zero length allowed), and poses."""
    batch = draw(st.integers(1, 4))
    k, w = draw(st.integers(0, 3)), draw(st.integers(0, 2))
    discs = np.array(
        [
            [
                [draw(coords), draw(coords), draw(st.sampled_from([0.0, 5.0, 15.0, 60.0]))]
                for _ in range(k)
            ]
            for _ in range(batch)
        ]
    ).reshape(batch, k, 3)
    walls = np.array(
        [
            [[draw(coords), draw(coords), draw(coords), draw(coords)] for _ in range(w)]
            for _ in range(batch)
        ]
    ).reshape(batch, w, 4)
    if w and draw(st.booleans()):
        walls[0, 0, 2:] = walls[0, 0, :2]  # a zero-length wall
    disc_mask = np.array([[draw(st.booleans()) for _ in range(k)] for _ in range(batch)], bool)
    wall_mask = np.array([[draw(st.booleans()) for _ in range(w)] for _ in range(batch)], bool)
    x = np.array([draw(coords) for _ in range(batch)])
    y = np.array([draw(coords) for _ in range(batch)])
    if k and draw(st.booleans()):
        x[0], y[0] = discs[0, 0, 0], discs[0, 0, 1]  # centred on a disc: distance 0
    alpha = np.array([draw(headings) for _ in range(batch)])
    return (
        ObstacleField(discs, disc_mask.reshape(batch, k), walls, wall_mask.reshape(batch, w)),
        x,
        y,
        alpha,
    )


@settings(deadline=None, max_examples=300)  # no timing in tests: the CI machine is shared
@given(case=fields_and_poses(), half_fov_deg=st.sampled_from([5.0, 20.0, 60.0]))
def test_sensing_matches_the_reference_bit_for_bit(
    case: tuple[ObstacleField, FloatArray, FloatArray, FloatArray], half_fov_deg: float
) -> None:
    field, x, y, alpha = case
    robot = RobotSpec(sensor_half_fov=math.radians(half_fov_deg), sensor_range=300.0)
    d, phi = proximity_readings(x, y, alpha, field, robot)
    d_ref, phi_ref = _reference_readings(x, y, alpha, field, robot)
    assert _same(d, d_ref) and _same(phi, phi_ref)
    gap = clearance(x, y, field, robot.body_radius)
    assert _same(gap, _reference_clearance(x, y, field, robot.body_radius))


@settings(deadline=None, max_examples=100)  # no timing in tests: the CI machine is shared
@given(case=fields_and_poses(), targets=st.lists(coords, min_size=8, max_size=8))
def test_target_row_of_the_geometry_is_target_polar(
    case: tuple[ObstacleField, FloatArray, FloatArray, FloatArray], targets: list[float]
) -> None:
    field, x, y, alpha = case
    target = np.asarray(targets).reshape(4, 2)[: x.size]  # the batch has 1 to 4 robots
    arrays = field_arrays(field, target)
    geo = geometry(x, y, arrays, KHEPERA_II.body_radius)
    d_t, phi_t = target_polar(x, y, alpha, target[:, 0], target[:, 1])
    assert _same(geo.dist[0], d_t)
    assert _same(bearings(geo.vx, geo.vy, alpha)[0], phi_t)
    assert _same(geo.gap, _reference_clearance(x, y, field, KHEPERA_II.body_radius))


@pytest.mark.parametrize("gap", [60.0, -5.0], ids=["equal-distance", "both-touching"])
def test_ties_go_to_the_first_obstacle_like_argmin(gap: float) -> None:
    # Mirror images about the heading: the same distance, bit for bit, in C3's and C4's cones.
    centre = KHEPERA_II.body_radius + 15.0 + gap
    a = math.radians(8.0)
    discs = np.array(
        [
            [
                [centre * math.cos(a), centre * math.sin(a), 15.0],
                [centre * math.cos(a), -centre * math.sin(a), 15.0],
            ]
        ]
    )
    field = ObstacleField(discs, np.ones((1, 2), bool), np.zeros((1, 0, 4)), np.zeros((1, 0), bool))
    x, y, alpha = np.zeros(1), np.zeros(1), np.zeros(1)
    d, phi = proximity_readings(x, y, alpha, field, KHEPERA_II)
    d_ref, phi_ref = _reference_readings(x, y, alpha, field, KHEPERA_II)
    assert _same(d, d_ref) and _same(phi, phi_ref)
    assert d[0, 2] == d[0, 3] == pytest.approx(max(gap, 0.0), abs=1e-9)
    assert phi[0, 2] == phi[0, 3] == pytest.approx(a)  # the first disc, for both sensors


def test_wrap_large_is_wrap_angle_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    special = [
        0.0,
        -0.0,
        math.pi,
        -math.pi,
        2 * math.pi,
        -2 * math.pi,
        3 * math.pi,
        1e-300,
        -1e-300,
        5e-324,
        -5e-324,
        1e17,
        -1e17,
        math.nextafter(math.pi, 0.0),
        math.nan,
    ]
    angles = np.concatenate([special, rng.uniform(-20.0, 20.0, 20000), rng.normal(0, 1e6, 2000)])
    assert _same(_wrap_large(angles), wrap_angle(angles))


def test_sinc_saturate_and_arc_step_match_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    u = np.concatenate([[0.0, -0.0, 1e-300, 0.5, -1.0], rng.normal(0, 1, 5000)])
    assert _same(_sinc(u), np.sinc(u))
    v = np.concatenate([[-0.0, 0.0, 1000.0, -1000.0, np.nan, np.inf], rng.normal(0, 900, 5000)])
    assert _same(saturate(v, 1000.0), np.clip(v, -1000.0, 1000.0))
    n = 5000
    x, y, a = rng.normal(0, 300, n), rng.normal(0, 300, n), rng.uniform(-4, 4, n)
    vr, vl = rng.normal(0, 200, n), rng.normal(0, 200, n)
    vl[:100] = vr[:100]  # straight runs: half_turn == 0 exactly
    for dt in (0.005, 0.01):
        *pose, advance = arc_step_and_advance(x, y, a, vr, vl, dt, KHEPERA_II.wheel_base)
        reference = _reference_arc_step(x, y, a, vr, vl, dt)
        assert all(_same(p, q) for p, q in zip(pose, reference, strict=True))
        assert all(
            _same(p, q) for p, q in zip(arc_step(x, y, a, vr, vl, dt, 53.0), pose, strict=True)
        )
        assert _same(np.abs(advance), np.abs(0.5 * (vr + vl)) * dt)


# ---- whole runs -------------------------------------------------------------------------------


class SteerAndAvoid:
    """A cheap policy that steers at the target and veers from the nearest reading.

    Variant v drives at its own speed, so robots reach, collide and time out at different steps.
    """

    def __init__(self, n_scen: int) -> None:
        self.n_scen = n_scen

    def __call__(self, obs: Observation) -> tuple[FloatArray, FloatArray]:
        variant = np.arange(obs.d_t.shape[0]) // self.n_scen
        speed = 40.0 + 25.0 * variant
        near = np.argmin(obs.d_o, axis=1)
        rows = np.arange(obs.d_o.shape[0])
        push = np.clip(1.0 - obs.d_o[rows, near] / 150.0, 0.0, 1.0) * np.sign(obs.phi_o[rows, near])
        turn = 60.0 * np.clip(obs.phi_t, -1.0, 1.0) - 50.0 * push * (variant % 2)
        return speed + turn, speed - turn


def _scenario_sets() -> list[ScenarioSet]:
    paper = load_scenarios(ROOT / "models" / "scenarios" / "paper.yaml")
    walls = parse_scenarios(WALLS, "walls.yaml")
    return [paper, walls]


@pytest.mark.parametrize("which", [0, 1], ids=["paper", "walls"])
def test_simulate_matches_the_original_loop_bit_for_bit(which: int) -> None:
    scenarios = _scenario_sets()[which]
    policy = SteerAndAvoid(len(scenarios.scenarios))
    result = simulate(policy, scenarios, n_variants=4, dt=0.02, t_max=12.0)
    path, gap, time, reached, collided, timed_out, x, y, a = _reference_simulate(
        policy, scenarios, 4, 0.02, 12.0
    )
    shape = result.J.shape
    flags = result.reached, result.collided, result.timed_out
    assert all(
        _same(f, r.reshape(shape))
        for f, r in zip(flags, (reached, collided, timed_out), strict=True)
    )
    # The policy must stop robots at different steps, or the freeze paths go untested.
    assert reached.any() and collided.any() and len(set(time.tolist())) > 3
    assert _same(result.J, path.reshape(shape))
    assert _same(result.min_clearance, gap.reshape(shape))
    assert _same(result.time, time.reshape(shape))
    traj = result.trajectories
    assert traj is not None
    for got, want in ((traj.x, x), (traj.y, y), (traj.alpha, a)):
        assert _same(got, want.reshape(*shape, -1))


def test_record_false_changes_nothing_but_the_trajectories() -> None:
    scenarios = _scenario_sets()[1]
    policy = SteerAndAvoid(len(scenarios.scenarios))
    full = simulate(policy, scenarios, n_variants=2, record=True)
    bare = simulate(policy, scenarios, n_variants=2, record=False)
    assert bare.trajectories is None and full.trajectories is not None
    for f in fields(SimResult):
        if f.name != "trajectories":
            got, want = getattr(bare, f.name), getattr(full, f.name)
            assert _same(got, want) if isinstance(got, np.ndarray) else got == want


def test_nearest_reading_policy_input_is_the_argmin_column() -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load(str(ROOT / "models" / "khepera_flat.fz")))
    rng = np.random.default_rng(5)
    n = 9
    obs = Observation(
        rng.uniform(10, 500, n),
        rng.uniform(-3, 3, n),
        rng.uniform(0, 200, (n, 8)),
        rng.uniform(-3, 3, (n, 8)),
    )
    obs.d_o[0, :] = 200.0  # a tie: argmin takes the first sensor
    vr, vl = make_policy(compiled, None, n)(obs)
    rows, near = np.arange(n), np.argmin(obs.d_o, axis=1)
    out = compiled.evaluate(
        d_t=obs.d_t, phi_t=obs.phi_t, d_o=obs.d_o[rows, near], phi_o=obs.phi_o[rows, near]
    )
    assert _same(vr, out["VR"]) and _same(vl, out["VL"])


def test_layout_scenarios_stay_variant_major() -> None:
    items = (
        Scenario(name="a", target=(100.0, 0.0), obstacles=[(50.0, 0.0)]),
        Scenario(name="b", target=(0.0, 100.0)),
    )
    arrays = field_arrays(scenario_arrays(items, 3).field)
    # Robot b runs scenario b % 2: only the even robots have the disc.
    assert arrays.mask[0].tolist() == [True, False] * 3


@pytest.mark.parametrize("points", [7, 50])
def test_decimated_recording_is_bounded_and_keeps_the_last_pose(
        points: int, monkeypatch: pytest.MonkeyPatch) -> None:
    scenarios = _scenario_sets()[1]
    policy = SteerAndAvoid(len(scenarios.scenarios))
    full = simulate(policy, scenarios, n_variants=4, dt=0.02, t_max=12.0)
    monkeypatch.setattr(closed_loop, "RECORD_POINTS", points)
    part = simulate(policy, scenarios, n_variants=4, dt=0.02, t_max=12.0)
    ft, pt = full.trajectories, part.trajectories
    assert ft is not None and pt is not None
    stride = math.ceil(600 / points)
    n_full = ft.t.size
    # Every stride-th step and the last recorded step, nothing else.
    kept = sorted({*range(0, n_full, stride), n_full - 1})
    assert pt.t.size == len(kept) <= points + 2
    assert _same(pt.t, ft.t[kept])
    for got, want in ((pt.x, ft.x), (pt.y, ft.y), (pt.alpha, ft.alpha)):
        assert _same(got, want[..., kept])
    # Each robot's drawn path ends at the pose where it stopped.
    for v in range(4):
        for s in range(len(scenarios.scenarios)):
            stop = float(part.time[v, s])
            t, x, y = pt.path(v, s, stop)
            last = round(stop / 0.02)
            assert t[-1] == stop and x[-1] == ft.x[v, s, last] and y[-1] == ft.y[v, s, last]
            assert (np.diff(t) > 0).all() and t.size <= points + 2
