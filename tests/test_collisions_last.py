"""`failures: collisions_last`: a collision ranks below any number of misses, and otherwise
the order is `ranked`'s. Checked on random outcome grids against the order written out here."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzydsl.sim.closed_loop import SimResult
from fuzzydsl.tune.objectives import Objective, cost_bound, objective_cost

# One robot's outcome: reached (ok), timed out (miss) or collided, with its J in mm.
OUTCOME = st.tuples(st.sampled_from(["ok", "miss", "collide"]),
                    st.floats(1.0, 600.0, allow_nan=False))


def _result(grid: list[list[tuple[str, float]]]) -> SimResult:
    kind = np.array([[k for k, _ in row] for row in grid])
    j = np.array([[v for _, v in row] for row in grid])
    zeros = np.zeros(j.shape)
    return SimResult(names=tuple(f"s{k}" for k in range(j.shape[1])),
                     reached=kind == "ok", collided=kind == "collide",
                     timed_out=kind == "miss", J=j, time=zeros, min_clearance=zeros + 50.0,
                     trajectories=None, dt=0.01, t_max=60.0, wheel_change=zeros)


def _expected_key(row: list[tuple[str, float]]) -> tuple[int, int, int, float]:
    """The order the mode promises: collisions, then failures, then (all ok) the sum of J."""
    kinds = [k for k, _ in row]
    n_collide = kinds.count("collide")
    n_fail = n_collide + kinds.count("miss")
    return (n_collide, n_fail, 0, sum(v for _, v in row) if n_fail == 0 else 0.0)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 4).flatmap(
    lambda s: st.lists(st.lists(OUTCOME, min_size=s, max_size=s), min_size=2, max_size=8)))
def test_collisions_rank_below_every_miss(grid: list[list[tuple[str, float]]]) -> None:
    res = _result(grid)
    obj = Objective(J=1.0, failures="collisions_last")
    targets = np.full(res.J.shape[1], np.nan)
    bound = cost_bound(obj, res.J.shape[1], 1000.0, 60.0, targets)
    cost = objective_cost(obj, res, targets, bound)
    ranked = objective_cost(Objective(J=1.0), res, targets, bound)
    keys = [_expected_key(row) for row in grid]
    for a in range(len(grid)):
        for b in range(len(grid)):
            if keys[a][:2] < keys[b][:2] or (keys[a][1] == keys[b][1] == 0
                                             and keys[a][3] < keys[b][3]):
                assert cost[a] < cost[b]
            if keys[a][0] == keys[b][0] and ranked[a] < ranked[b]:
                assert cost[a] < cost[b]  # same collisions: ranked's order is kept
    without = [k[0] == 0 for k in keys]
    np.testing.assert_array_equal(cost[without], ranked[without])
