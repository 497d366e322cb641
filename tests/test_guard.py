"""The guard of models/khepera_guarded.fz (docs/reproduction.md, section 8).

The guarded system is the paper's hierarchy with the same tables, so its wheel speeds are a
function of the hierarchy's own (models/khepera_hierarchy.fz, evaluated separately) and the
sensor readings. The tests write that function again here in NumPy from the model's comments,
check the compiled system against it and the properties it is meant to have, and run the
robust model on the two unseen layouts where the model it replaced collided.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import fuzzydsl
from fuzzydsl.sim.runner import run_scenarios
from fuzzydsl.sim.scenarios import load_scenarios

MODELS = Path(__file__).resolve().parents[1] / "models"
F64 = NDArray[np.float64]
SENSOR_DEG = np.array([90.0, 45.0, 10.0, -10.0, -45.0, -90.0, -170.0, 170.0])
# The hand-set values of models/khepera_guarded.fz.
GUARD = {"d_stop": 10.0, "w_stop": 40.0, "d_diag": 25.0, "d_side": 20.0, "w_side": 15.0,
         "k_turn": 150.0, "k_spin": 80.0, "k_side": 0.02, "k_phi": 0.3, "k_slow": 0.7}


def _compiled(rel: str) -> fuzzydsl.CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(MODELS / rel))


def _observations(n: int, seed: int) -> dict[str, F64]:
    """Readings as the robot sees them: each sensor sees nothing (200 mm) or an obstacle
    within 0-60 mm, at a bearing inside its +-20 degree field; the target anywhere ahead."""
    rng = np.random.default_rng(seed)
    near = rng.random((n, 8)) < 0.5
    d_o = np.where(near, rng.uniform(0.0, 60.0, (n, 8)), 200.0)
    phi_o = np.radians(SENSOR_DEG + rng.uniform(-20.0, 20.0, (n, 8)))
    phi_o = np.clip(phi_o, -np.pi / 2, np.pi / 2)
    return {"d_t": rng.uniform(0.0, 700.0, n), "phi_t": rng.uniform(-np.pi / 2, np.pi / 2, n),
            "d_o": d_o, "phi_o": phi_o}


def _ramp(x: F64) -> F64:
    return np.clip(x, 0.0, 1.0)


def guard(vr_h: F64, vl_h: F64, d_o: F64, phi_t: F64, g: dict[str, float]) -> tuple[F64, F64]:
    """The guard as its comments in models/khepera_guarded.fz state it."""
    d = d_o.T  # d[0] is C1
    diag_l = _ramp((g["d_diag"] - d[1]) / g["w_side"])
    diag_r = _ramp((g["d_diag"] - d[4]) / g["w_side"])
    near_l = np.maximum(diag_l, _ramp((g["d_side"] - d[0]) / g["w_side"]))
    near_r = np.maximum(diag_r, _ramp((g["d_side"] - d[5]) / g["w_side"]))
    go = _ramp((np.minimum(d[2], d[3]) - g["d_stop"]) / g["w_stop"])
    blocked = np.maximum(1 - go, np.minimum(diag_l, diag_r))
    freer = g["k_side"] * (d[0:3].min(axis=0) - d[3:6].min(axis=0))
    side = np.clip(freer + g["k_phi"] * phi_t + 0.1, -1.0, 1.0)
    away = g["k_turn"] * (near_r - near_l)
    turn = np.minimum(np.maximum(vr_h - vl_h, away - 400 * (1 - near_r)), away + 400 * (1 - near_l))
    turn = turn + blocked * g["k_spin"] * side
    ahead = (1 - blocked) * (1 - g["k_slow"] * np.maximum(near_l, near_r)) * (vr_h + vl_h) / 2
    return ahead + turn / 2, ahead - turn / 2


Speeds = tuple[dict[str, F64], dict[str, F64], dict[str, F64]]


@pytest.fixture(scope="module")
def speeds() -> Speeds:
    """Observations, the hierarchy's wheel speeds and the guarded system's."""
    obs = _observations(4000, seed=11)
    hierarchy = _compiled("khepera_hierarchy.fz").evaluate(None, "numpy", **obs)
    guarded = _compiled("khepera_guarded.fz").evaluate(None, "numpy", **obs)
    return obs, hierarchy, guarded


def test_the_guarded_speeds_are_the_guard_of_the_hierarchys(speeds: Speeds) -> None:
    obs, hierarchy, guarded = speeds
    vr, vl = guard(hierarchy["VR"], hierarchy["VL"], obs["d_o"], obs["phi_t"], GUARD)
    assert np.allclose(guarded["VR"], vr, rtol=0, atol=1e-9)
    assert np.allclose(guarded["VL"], vl, rtol=0, atol=1e-9)
    # The sample reaches every branch: blocked, closed gaps, near flanks, free.
    d = obs["d_o"].T
    assert (np.minimum(d[2], d[3]) <= GUARD["d_stop"]).sum() > 100
    assert (np.minimum(d[1], d[4]) >= GUARD["d_diag"]).sum() > 100


def test_blocked_ahead_or_by_a_closed_gap_the_robot_only_turns_on_the_spot(speeds: Speeds) -> None:
    obs, _, guarded = speeds
    d = obs["d_o"].T
    closed = GUARD["d_diag"] - GUARD["w_side"]
    blocked = (np.minimum(d[2], d[3]) <= GUARD["d_stop"]) | ((d[1] <= closed) & (d[4] <= closed))
    assert blocked.sum() > 100
    forward = (guarded["VR"] + guarded["VL"]) / 2
    assert np.abs(forward[blocked]).max() < 1e-9
    assert np.median(np.abs(guarded["VR"] - guarded["VL"])[blocked]) > 1.0  # it turns


def test_a_near_flank_is_never_turned_towards(speeds: Speeds) -> None:
    obs, _, guarded = speeds
    d = obs["d_o"].T
    full = GUARD["d_diag"] - GUARD["w_side"]
    free_ahead = np.minimum(d[2], d[3]) >= GUARD["d_stop"] + GUARD["w_stop"]
    right_only = (d[4] <= full) & (d[1] >= GUARD["d_diag"]) & (d[0] >= GUARD["d_side"]) & free_ahead
    left_only = (d[1] <= full) & (d[4] >= GUARD["d_diag"]) & (d[5] >= GUARD["d_side"]) & free_ahead
    assert right_only.sum() > 20 and left_only.sum() > 20
    turn = guarded["VR"] - guarded["VL"]  # > 0: left
    assert turn[right_only].min() >= GUARD["k_turn"] - 1e-9
    assert turn[left_only].max() <= -GUARD["k_turn"] + 1e-9


@pytest.mark.parametrize("rel", ["khepera_guarded.fz", "variants/robust/khepera_guarded.fz"])
def test_the_guard_is_hand_set_and_no_search_can_reach_it(rel: str) -> None:
    """Plain constants, not slots: a tune of the model (with or without --slots) leaves the
    guard as set, so no saving in length can buy a weaker guard."""
    model = fuzzydsl.load(MODELS / rel)
    consts = {c.name: c.value for c in model.ir.systems["khepera"].consts}
    assert {name: consts[name].value for name in GUARD} == GUARD
    assert all(consts[name].tunable is None for name in GUARD)
    assert not [s for s in model.slots.names if s.split(".")[-1] in GUARD]


def test_the_robust_model_passes_where_the_unguarded_one_collided() -> None:
    """Seed 303's random-81 and seed 305's random-133: unseen by both models' searches."""
    layouts = load_scenarios(MODELS / "scenarios" / "unguarded_collisions.yaml")
    before = run_scenarios(_compiled("variants/robust_unguarded/khepera_hierarchy.fz"), layouts,
                           record=False)
    after = run_scenarios(_compiled("variants/robust/khepera_guarded.fz"), layouts,
                          record=False)
    assert bool(before.collided.all())
    assert bool(after.reached.all()) and not bool(after.collided.any())
