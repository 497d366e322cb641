"""The scenarios of a batch as arrays, one row per robot: what both simulators (NumPy in
`sim.closed_loop`, numba in `numba_backend.closed_loop`) start from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fuzzydsl.sim.kinematics import FloatArray
from fuzzydsl.sim.scenarios import DEFAULT_OBSTACLE_RADIUS, Scenario
from fuzzydsl.sim.sensing import ObstacleField


@dataclass(frozen=True)
class ScenarioArrays:
    """The scenarios of a batch as arrays, one row per robot (variant-major)."""

    start: FloatArray
    heading: FloatArray
    target: FloatArray
    field: ObstacleField


def pad_rows(rows: list[list[tuple[float, ...]]], width: int
             ) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Ragged per-scenario rows padded to one array, with a mask of the real entries."""
    most = max((len(r) for r in rows), default=0)
    values = np.zeros((len(rows), most, width))
    mask = np.zeros((len(rows), most), dtype=bool)
    for s, row in enumerate(rows):
        if row:
            values[s, : len(row)] = np.asarray(row, dtype=np.float64)
            mask[s, : len(row)] = True
    return values, mask


def scenario_arrays(scenarios: tuple[Scenario, ...], n_variants: int) -> ScenarioArrays:
    """Scenario arrays tiled so that robot b runs scenario b % n_scen (b = v * n_scen + s)."""
    discs, disc_mask = pad_rows(
        [
            [(o.x, o.y, o.r if o.r is not None else DEFAULT_OBSTACLE_RADIUS) for o in s.obstacles]
            for s in scenarios
        ],
        3,
    )
    walls, wall_mask = pad_rows([[(*w.start, *w.end) for w in s.walls] for s in scenarios], 4)

    def tile(a: NDArray[Any]) -> NDArray[Any]:
        return np.tile(a, (n_variants,) + (1,) * (a.ndim - 1))

    field = ObstacleField(tile(discs), tile(disc_mask), tile(walls), tile(wall_mask))
    return ScenarioArrays(
        start=tile(np.array([s.start for s in scenarios], dtype=np.float64)),
        heading=tile(np.array([s.heading for s in scenarios], dtype=np.float64)),
        target=tile(np.array([s.target for s in scenarios], dtype=np.float64)),
        field=field,
    )
