"""A compiled model in closed loop on a set of scenarios: the batch behind `run` and `tune`.

One call simulates every (variant, scenario) pair together: variants are rows of slot
values (a GA population), scenarios the rows of a scenario file.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..backends.selection import choose
from .closed_loop import SimResult, simulate
from .model_policy import interface_of, make_policy, robot_for
from .robot import KHEPERA_II, RobotSpec
from .scenarios import ScenarioSet

if TYPE_CHECKING:  # for annotations only
    from ..compiled import CompiledModel

F64 = NDArray[np.float64]


def run_scenarios(
    compiled: CompiledModel,
    scenarios: ScenarioSet,
    *,
    slots: F64 | None = None,
    dt: float | None = None,
    t_max: float | None = None,
    record: bool = True,
    robot: RobotSpec = KHEPERA_II,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Simulate the model (or each row of `slots`, shaped (V, S)) on every scenario."""
    n_variants = 1
    if slots is not None:
        s = np.asarray(slots, dtype=np.float64)
        if s.ndim == 2:
            n_variants = s.shape[0]
    n_scen = len(scenarios.scenarios)
    policy = make_policy(compiled, slots, n_scen)
    return simulate(
        policy,
        scenarios,
        n_variants=n_variants,
        dt=dt,
        t_max=t_max,
        robot=robot_for(interface_of(compiled), robot),
        record=record,
        progress=progress,
    )


def closed_loop_for(backend: str) -> Callable[..., SimResult]:
    """`f(compiled, scenarios, *, slots, dt, t_max, record, robot, progress)` -> SimResult:
    `run_scenarios` on NumPy, the whole loop in one kernel on numba."""
    if choose(backend) == "numba":
        from .numba_closed_loop import run_scenarios_numba  # numba is optional

        return run_scenarios_numba
    return run_scenarios
