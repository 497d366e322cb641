"""Closed loop: stop conditions, batching, dt convergence, and the paper scenarios end to end.

`BatchedHierarchy` below is the reference hierarchy vectorised over robots; it is checked here
against the one-robot oracle in `reference_hierarchy.py` before being used as a policy.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import reference_hierarchy as ref
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from fuzzydsl.sim import KHEPERA_II, Observation, simulate
from fuzzydsl.sim.scenarios import Scenario, load_scenarios

FloatArray = NDArray[np.float64]
SCENARIOS = Path(__file__).resolve().parents[1] / "models" / "scenarios"
R = KHEPERA_II.body_radius
SENSOR_ANGLES = list(KHEPERA_II.sensor_angles)


def _memberships(x: FloatArray, variable: dict[str, Any]) -> FloatArray:
    lo, hi = variable["universe"]
    centres = np.asarray(variable["centres"], dtype=np.float64)
    sigmas = np.asarray(variable["sigmas"], dtype=np.float64)
    return np.exp(-(((np.clip(x, lo, hi)[..., None] - centres) / sigmas) ** 2))


def _average(
    firing: FloatArray, table: FloatArray, axes: tuple[int, ...], default: float
) -> FloatArray:
    total = firing.sum(axis=axes)
    num = (firing * table).sum(axis=axes)
    return np.where(total > 0, num / np.where(total > 0, total, 1.0), default)


def _sugeno2(m1: FloatArray, m2: FloatArray, table: FloatArray, default: float) -> FloatArray:
    return _average(m1[..., :, None] * m2[..., None, :], table, (-2, -1), default)


def _sugeno3(
    m1: FloatArray, m2: FloatArray, m3: FloatArray, table: FloatArray, default: float
) -> FloatArray:
    firing = m1[..., :, None, None] * m2[..., None, :, None] * m3[..., None, None, :]
    return _average(firing, table, (-3, -2, -1), default)


class BatchedHierarchy:
    """The reference hierarchy (or its target controller alone) as a `simulate` policy."""

    TABLES = ("target_vr", "target_vl", "obstacle_vr", "obstacle_vl", "i0", "left", "right",
              "back", "tl", "tr")  # fmt: skip

    def __init__(self, params: ref.Params, *, target_only: bool = False) -> None:
        self.p = params
        self.target_only = target_only
        self.t = {k: np.asarray(params[k], dtype=np.float64) for k in self.TABLES}

    def target(self, d: FloatArray, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(V_tR, V_tL) for every robot."""
        md, mp = _memberships(d, self.p["d_target"]), _memberships(phi, self.p["phi"])
        dflt = self.p["default"]
        return _sugeno2(md, mp, self.t["target_vr"], dflt), _sugeno2(
            md, mp, self.t["target_vl"], dflt
        )

    def evaluate(self, obs: Observation) -> dict[str, FloatArray]:
        """Every intermediate of Fig. 9, keyed like `reference_hierarchy.hierarchy`."""
        p, t, dflt = self.p, self.t, self.p["default"]
        v_tr, v_tl = self.target(obs.d_t, obs.phi_t)
        md, mp = _memberships(obs.d_o, p["d_obstacle"]), _memberships(obs.phi_o, p["phi"])
        i0 = _sugeno2(md, mp, t["i0"], dflt)
        v_ri = _sugeno2(md, mp, t["obstacle_vr"], dflt)
        v_li = _sugeno2(md, mp, t["obstacle_vl"], dflt)
        mi = _memberships(i0, p["index"])
        i_left = _sugeno3(mi[:, 0], mi[:, 1], mi[:, 2], t["left"], dflt)
        i_right = _sugeno3(mi[:, 3], mi[:, 4], mi[:, 5], t["right"], dflt)
        i_back = _sugeno2(mi[:, 6], mi[:, 7], t["back"], dflt)
        ml, mr, mb = (_memberships(v, p["index"]) for v in (i_left, i_right, i_back))
        i_tl = _sugeno3(ml, mr, mb, t["tl"], dflt)
        i_tr = _sugeno3(ml, mr, mb, t["tr"], dflt)
        return {
            "V_tR": v_tr, "V_tL": v_tl, "I0": i0, "V_Ri": v_ri, "V_Li": v_li,
            "I_left": i_left, "I_right": i_right, "I_back": i_back, "I_tL": i_tl, "I_tR": i_tr,
            "VR": i_tr * v_tr + p["k_rep"] * (i0 * v_li).sum(axis=1),
            "VL": i_tl * v_tl + p["k_rep"] * (i0 * v_ri).sum(axis=1),
        }  # fmt: skip

    def __call__(self, obs: Observation) -> tuple[FloatArray, FloatArray]:
        if self.target_only:
            return self.target(obs.d_t, obs.phi_t)
        out = self.evaluate(obs)
        return out["VR"], out["VL"]


def _constant(vr: float, vl: float) -> Any:
    def policy(obs: Observation) -> tuple[FloatArray, FloatArray]:
        return np.full(obs.d_t.shape, vr), np.full(obs.d_t.shape, vl)

    return policy


def _scenario(name: str = "s", **fields: Any) -> Scenario:
    return Scenario.model_validate({"name": name, **fields})


# --- the reference hierarchy -------------------------------------------------------------------


def test_batched_hierarchy_matches_the_one_robot_oracle() -> None:
    rng = np.random.default_rng(0)
    p = ref.paper_params()
    n = 40
    obs = Observation(
        rng.uniform(-10, 800, n), rng.uniform(-4, 4, n),
        rng.uniform(-5, 250, (n, 8)), rng.uniform(-4, 4, (n, 8)),
    )  # fmt: skip
    batched = BatchedHierarchy(p).evaluate(obs)
    for b in range(n):
        one = ref.hierarchy(obs.d_t[b], obs.phi_t[b], list(obs.d_o[b]), list(obs.phi_o[b]), p)
        for key, value in one.items():
            np.testing.assert_allclose(batched[key][b], value, rtol=1e-12, atol=1e-12)


def test_target_controller_by_hand_at_a_grid_point() -> None:
    # d = 350 sits on M, phi = 0 on Z: a term k steps away has membership 2^(-4 k^2).
    p = ref.paper_params()
    w_d = np.array([2.0**-16, 2.0**-4, 1.0, 2.0**-4, 2.0**-16])
    w_phi = np.array([2.0**-36, 2.0**-16, 2.0**-4, 1.0, 2.0**-4, 2.0**-16, 2.0**-36])
    table = np.asarray(p["target_vr"])
    expected = w_d @ table @ w_phi / (w_d.sum() * w_phi.sum())
    vr, vl = ref.target_controller(350.0, 0.0, p)
    assert vr == pytest.approx(expected, rel=1e-12)
    assert vr == pytest.approx(vl, rel=1e-14)  # Tables I and II mirror each other
    # Dominated by rule (M, Z) = M = 40 mm/s, pulled towards S and L by the 1/16 neighbours.
    assert 38.0 < vr < 42.0


@settings(deadline=None)  # no timing in tests: the CI machine is shared
@given(d=st.floats(-50.0, 800.0), phi=st.floats(-4.0, 4.0))
def test_target_controller_is_mirror_symmetric(d: float, phi: float) -> None:
    p = ref.paper_params()
    vr, vl = ref.target_controller(d, phi, p)
    mvr, mvl = ref.target_controller(d, -phi, p)
    assert vr == pytest.approx(mvl, rel=1e-12, abs=1e-12)
    assert vl == pytest.approx(mvr, rel=1e-12, abs=1e-12)


@settings(deadline=None)  # no timing in tests: the CI machine is shared
@given(d=st.floats(-10.0, 300.0), phi=st.floats(-4.0, 4.0))
def test_sensor_controller_is_mirror_symmetric(d: float, phi: float) -> None:
    p = ref.paper_params()
    i0, vr, vl = ref.sensor_controller(d, phi, p)
    mi0, mvr, mvl = ref.sensor_controller(d, -phi, p)
    assert i0 == pytest.approx(mi0, rel=1e-12, abs=1e-12)
    assert (vr, vl) == pytest.approx((mvl, mvr), rel=1e-12, abs=1e-12)


def test_near_obstacle_saturates_its_index_and_far_one_vanishes() -> None:
    p = ref.paper_params()
    assert ref.sensor_controller(0.0, 0.0, p)[0] > 1.8
    assert ref.sensor_controller(1000.0, math.pi / 2, p)[0] < 1e-3


def test_nothing_firing_gives_the_default() -> None:
    p = ref.paper_params()
    p["d_target"] = {"universe": [0.0, 700.0], "centres": [0.0, 700.0], "sigmas": [1e-3, 1e-3]}
    p["target_vr"] = [[50.0] * 7, [60.0] * 7]
    p["default"] = -7.0
    assert ref.target_controller(350.0, 0.0, p)[0] == -7.0


def test_free_path_gives_both_wheels_the_target_speeds_doubled() -> None:
    # No obstacle seen: FLC 12 reports "no obstacle" (index near 2) on both sides.
    p = ref.paper_params()
    far = [KHEPERA_II.no_detection_distance] * 8
    out = ref.hierarchy(600.0, 0.0, far, SENSOR_ANGLES, p)
    assert 1.8 < out["I_tL"] <= 2.0 and 1.8 < out["I_tR"] <= 2.0
    assert max(out["I0"]) < 0.1


# --- stop conditions and bookkeeping -----------------------------------------------------------


def test_reach_stops_the_robot_and_J_is_the_distance_covered() -> None:
    res = simulate(_constant(100.0, 100.0), [_scenario(target=(300, 0))], dt=0.01, t_max=10)
    assert res.reached[0, 0] and not res.collided[0, 0] and not res.timed_out[0, 0]
    tol = KHEPERA_II.reach_tolerance
    assert 300 - tol <= res.J[0, 0] <= 300 - tol + 1.0 + 1e-9  # one 1 mm step of slack
    assert res.time[0, 0] == pytest.approx(res.J[0, 0] / 100.0)
    assert res.min_clearance[0, 0] == math.inf


def test_collision_stops_the_robot_at_first_overlap() -> None:
    scen = _scenario(target=(500, 0), obstacles=[[200, 0, 15]])
    res = simulate(_constant(100.0, 100.0), [scen], dt=0.01, t_max=10)
    assert res.collided[0, 0] and not res.reached[0, 0]
    contact = 200 - 15 - R
    assert contact < res.J[0, 0] <= contact + 1.0 + 1e-9
    assert -1.0 <= res.min_clearance[0, 0] < 0.0


def test_driving_into_a_wall_is_a_collision() -> None:
    scen = _scenario(target=(500, 0), walls=[{"start": [150, -100], "end": [150, 100]}])
    res = simulate(_constant(100.0, 100.0), [scen], dt=0.01, t_max=10)
    assert res.collided[0, 0]
    assert 150 - R < res.J[0, 0] <= 150 - R + 1.0 + 1e-9


def test_start_inside_an_obstacle_is_a_collision_at_time_zero() -> None:
    res = simulate(
        _constant(50.0, 50.0), [_scenario(target=(300, 0), obstacles=[[30, 0]])], t_max=1
    )
    assert res.collided[0, 0] and res.time[0, 0] == 0.0 and res.J[0, 0] == 0.0


def test_timeout_when_the_robot_never_arrives() -> None:
    res = simulate(_constant(0.0, 0.0), [_scenario(target=(300, 0))], dt=0.1, t_max=2.0)
    assert res.timed_out[0, 0] and res.J[0, 0] == 0.0 and res.time[0, 0] == pytest.approx(2.0)


def test_wheels_saturate_at_the_declared_maximum() -> None:
    res = simulate(_constant(5e4, 5e4), [_scenario(target=(5e4, 0))], dt=0.01, t_max=1.0)
    assert res.J[0, 0] == pytest.approx(KHEPERA_II.max_wheel_speed * 1.0)


def test_stopped_robots_freeze_and_batch_is_variant_major() -> None:
    scenarios = [_scenario("near", target=(100, 0)), _scenario("far", target=(400, 0))]
    seen: list[int] = []

    def policy(obs: Observation) -> tuple[FloatArray, FloatArray]:
        seen.append(obs.d_t.shape[0])
        assert obs.d_o.shape == (6, 8) and obs.phi_o.shape == (6, 8)
        speed = np.repeat([50.0, 100.0, 200.0], 2)  # b = v * n_scen + s: v sets the speed
        return speed, speed

    calls: list[tuple[int, int]] = []
    res = simulate(
        policy,
        scenarios,
        n_variants=3,
        dt=0.01,
        t_max=10,
        progress=lambda i, n: calls.append((i, n)),
    )
    assert set(seen) == {6} and calls[0] == (1, 1000) and calls[-1][0] == len(seen)
    assert res.reached.all() and res.J.shape == (3, 2)
    assert res.time[:, 1] == pytest.approx((400 - 15) / np.array([50.0, 100.0, 200.0]), abs=0.011)
    tr = res.trajectories
    assert tr is not None and tr.x.shape == (3, 2, len(seen) + 1)
    stop = round(res.time[2, 0] / 0.01)
    assert (tr.x[2, 0, stop:] == tr.x[2, 0, stop]).all()  # frozen after reaching


def test_policy_with_wrong_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match="shaped"):
        simulate(lambda obs: (np.zeros(3), np.zeros(3)), [_scenario(target=(300, 0))], t_max=1)


# --- the paper ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_runs() -> tuple[Any, Any]:
    """The seven paper scenarios under the untuned hierarchy at dt and dt / 2."""
    paper = load_scenarios(SCENARIOS / "paper.yaml")
    policy = BatchedHierarchy(ref.paper_params())
    full = simulate(policy, paper, record=False)
    half = simulate(policy, paper, dt=full.dt / 2, record=False)
    return full, half


def test_paper_scenarios_all_succeed_with_the_untuned_hierarchy(
    paper_runs: tuple[Any, Any],
) -> None:
    full, _ = paper_runs
    assert full.success.all(), dict(zip(full.names, full.success[0], strict=True))
    assert (full.min_clearance > 0).all()


def test_halving_dt_changes_J_by_less_than_half_a_percent(paper_runs: tuple[Any, Any]) -> None:
    full, half = paper_runs
    assert half.success.all()
    assert np.max(np.abs(half.J - full.J) / full.J) < 0.005


def test_free_space_targets_are_reached_by_the_target_controller_alone() -> None:
    free = load_scenarios(SCENARIOS / "free_space.yaml")
    res = simulate(BatchedHierarchy(ref.paper_params(), target_only=True), free, record=False)
    assert res.reached.all(), dict(zip(res.names, res.reached[0], strict=True))
