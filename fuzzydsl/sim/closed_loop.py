"""Closed-loop simulation of a batch of robots driven by one policy: scenarios -> `SimResult`.

The robot runs as the built-in plant (`khepera_plant.PolicyPlant`) under the plant
protocol's clock (`plant.run_plant`), which stops and freezes each robot's episode; this
module checks the clock and the policy's commands and reads the run back as a `SimResult`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from fuzzydsl.lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from fuzzydsl.sim.khepera_plant import PolicyPlant, sim_result
from fuzzydsl.sim.kinematics import FloatArray
from fuzzydsl.sim.plant import PlantScenarios, run_plant
from fuzzydsl.sim.plant import record_stride as plant_record_stride
from fuzzydsl.sim.results import Observation, SimResult, Trajectories, mean_change
from fuzzydsl.sim.robot import KHEPERA_II, RobotSpec
from fuzzydsl.sim.scenarios import DEFAULT_DT, DEFAULT_T_MAX, MAX_STEPS, Scenario, ScenarioSet

# The results live in `results` (the plant modules need them below this one); named here
# too, where the simulator's users and the numba simulator have always imported them.
__all__ = ["RECORD_POINTS", "Observation", "Policy", "Progress", "SimResult", "Trajectories",
           "mean_change", "record_stride", "simulate", "step_and_horizon"]

# Recorded poses per robot at most: every k-th step, k = ceil(steps / RECORD_POINTS), and the
# last. 60 s at dt = 0.005 s keeps every 5th step (40 a second, 25 ms apart: under a pixel at
# the plots' scale), and 1000 timed-out robots take 58 MB instead of 3 GB (issue 12).
RECORD_POINTS = 2400


Policy = Callable[[Observation], tuple[FloatArray, FloatArray]]
Progress = Callable[[int, int], None]


def record_stride(n_steps: int, points: int | None = None) -> int:
    """Steps between recorded poses: at most `points` (default RECORD_POINTS) + 2 poses over
    `n_steps` steps, the last step always among them."""
    return plant_record_stride(n_steps, RECORD_POINTS if points is None else points)


def _scenario_list(scenarios: Sequence[Scenario] | ScenarioSet) -> tuple[Scenario, ...]:
    items = scenarios.scenarios if isinstance(scenarios, ScenarioSet) else tuple(scenarios)
    if not items:
        raise ValueError("simulate needs at least one scenario")
    return items


def _check_command(vr: FloatArray, vl: FloatArray, batch: int) -> tuple[FloatArray, FloatArray]:
    vr = np.asarray(vr, dtype=np.float64)
    vl = np.asarray(vl, dtype=np.float64)
    if vr.shape != (batch,) or vl.shape != (batch,):
        raise ValueError(
            f"policy must return (VR, VL) shaped ({batch},), got {vr.shape} and {vl.shape}"
        )
    if not (np.isfinite(vr).all() and np.isfinite(vl).all()):
        raise ValueError("policy returned a non-finite wheel speed")
    return vr, vl


def step_and_horizon(
    scenarios: Sequence[Scenario] | ScenarioSet, dt: float | None, t_max: float | None
) -> tuple[float, float, int]:
    """dt, t_max (the caller's, else the scenario file's, else the module's) and the step count.

    Raises FuzzyDslError when they are not finite and positive or need more than MAX_STEPS.
    """
    defaults = scenarios.defaults if isinstance(scenarios, ScenarioSet) else None
    file_dt = defaults.dt if defaults is not None else None
    file_t_max = defaults.t_max if defaults is not None else None
    dt = dt if dt is not None else file_dt or DEFAULT_DT
    t_max = t_max if t_max is not None else file_t_max or DEFAULT_T_MAX
    for name, value in (("dt", dt), ("t_max", t_max)):
        if not (math.isfinite(value) and value > 0):
            raise _error(f"{name} must be a finite number of seconds greater than 0, "
                         f"got {value!r}")
    steps = t_max / dt
    if not steps <= MAX_STEPS:
        raise _error(f"t_max {t_max:g} s at dt {dt:g} s needs {steps:.3g} steps; the limit is "
                     f"{MAX_STEPS:,} steps (t_max / dt): raise dt or lower t_max")
    return dt, t_max, math.ceil(steps - 1e-9)


def _error(message: str) -> FuzzyDslError:
    return FuzzyDslError([Diagnostic(Severity.ERROR, "sim-steps", message, None)])


def simulate(
    policy: Policy,
    scenarios: Sequence[Scenario] | ScenarioSet,
    *,
    n_variants: int = 1,
    dt: float | None = None,
    t_max: float | None = None,
    robot: RobotSpec = KHEPERA_II,
    record: bool = True,
    progress: Progress | None = None,
) -> SimResult:
    """Run every (variant, scenario) robot until it reaches, collides or times out.

    The policy sees the whole batch at every step; commands for stopped robots are ignored.
    """
    items = _scenario_list(scenarios)
    dt, t_max, _ = step_and_horizon(scenarios, dt, t_max)
    if n_variants < 1:
        raise ValueError("n_variants must be positive")
    batch = n_variants * len(items)

    def controller(observed: Mapping[str, Any]) -> dict[str, FloatArray]:
        vr, vl = _check_command(*policy(observed["observation"]), batch)
        return {"VR": vr, "VL": vl}

    episodes = PlantScenarios("", tuple(s.name for s in items), tuple({} for _ in items),
                              dt, t_max)
    run = run_plant(PolicyPlant(items, robot), controller, episodes, n_variants=n_variants,
                    dt=dt, t_max=t_max, record=record, progress=progress,
                    record_points=RECORD_POINTS)
    return sim_result(run)
