"""Closed-loop simulation of a batch of robots driven by one policy: scenarios -> `SimResult`."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fuzzydsl.lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from fuzzydsl.sim.kinematics import FloatArray, arc_step_and_advance, saturate
from fuzzydsl.sim.robot import KHEPERA_II, RobotSpec
from fuzzydsl.sim.scenario_arrays import scenario_arrays
from fuzzydsl.sim.scenarios import DEFAULT_DT, DEFAULT_T_MAX, MAX_STEPS, Scenario, ScenarioSet
from fuzzydsl.sim.sensing import (
    bearings,
    field_arrays,
    geometry,
    readings,
    sensor_arrays,
)

# Recorded poses per robot at most: every k-th step, k = ceil(steps / RECORD_POINTS), and the
# last. 60 s at dt = 0.005 s keeps every 5th step (40 a second, 25 ms apart: under a pixel at
# the plots' scale), and 1000 timed-out robots take 58 MB instead of 3 GB (issue 12).
RECORD_POINTS = 2400



@dataclass(frozen=True)
class Observation:
    """What the policy sees at one step: target (d_t, phi_t) (B,), sensors (d_o, phi_o) (B, 8)."""

    d_t: FloatArray
    phi_t: FloatArray
    d_o: FloatArray
    phi_o: FloatArray


Policy = Callable[[Observation], tuple[FloatArray, FloatArray]]
Progress = Callable[[int, int], None]


def record_stride(n_steps: int, points: int | None = None) -> int:
    """Steps between recorded poses: at most `points` (default RECORD_POINTS) + 2 poses over
    `n_steps` steps, the last step always among them."""
    return max(1, math.ceil(n_steps / max(1, RECORD_POINTS if points is None else points)))


@dataclass(frozen=True)
class Trajectories:
    """Poses per robot at the recorded steps `t` (every k-th step and the last one),
    (n_variants, n_scen, n_recorded); frozen after a robot stops."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    alpha: FloatArray

    def path(self, variant: int, scenario: int, stop: float
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One robot's (t, x, y) from its start to its stop at time `stop`, the stop
        included: the recorded poses before it, then the frozen last one."""
        before = int(np.searchsorted(self.t, stop - 1e-9))
        x, y = self.x[variant, scenario], self.y[variant, scenario]
        return (np.append(self.t[:before], stop), np.append(x[:before], x[-1]),
                np.append(y[:before], y[-1]))


@dataclass(frozen=True)
class SimResult:
    """Outcome per robot, every array shaped (n_variants, n_scen); J is eq. (8) in mm."""

    names: tuple[str, ...]
    reached: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    timed_out: NDArray[np.bool_]
    J: FloatArray
    time: FloatArray
    min_clearance: FloatArray
    trajectories: Trajectories | None
    dt: float
    t_max: float
    # Mean over a robot's successive steps of dVR^2 + dVL^2 of the saturated wheel speeds,
    # (mm/s)^2 per step; 0 for a robot that moved one step or none (see `mean_change`).
    wheel_change: FloatArray

    @property
    def success(self) -> NDArray[np.bool_]:
        """Reached the target without touching an obstacle."""
        return self.reached & ~self.collided


def mean_change(total: FloatArray, steps: NDArray[np.int64]) -> FloatArray:
    """The summed squared wheel-speed changes of robots that took `steps` steps, per change:
    shared by both simulators so that they divide alike."""
    return total / np.maximum(steps - 1, 1).astype(np.float64)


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
    dt, t_max, n_steps = step_and_horizon(scenarios, dt, t_max)
    if n_variants < 1:
        raise ValueError("n_variants must be positive")
    n_scen = len(items)
    batch = n_variants * n_scen
    lay = scenario_arrays(items, n_variants)
    # Row 0 of the geometry is the target: d_t and phi_t come out of the obstacle arrays.
    arrays, sensors = field_arrays(lay.field, lay.target), sensor_arrays(robot)
    body, vmax, tol = robot.body_radius, robot.max_wheel_speed, robot.reach_tolerance

    x, y = lay.start[:, 0].copy(), lay.start[:, 1].copy()
    alpha = lay.heading.copy()
    path = np.zeros(batch)
    change = np.zeros(batch)
    last_vr = last_vl = np.zeros(batch)
    stop_step = np.zeros(batch, dtype=np.int64)
    # The geometry at the current pose serves both the stop checks after a step and the
    # sensing of the next one.
    geo = geometry(x, y, arrays, body)
    min_gap = geo.gap
    collided = min_gap < 0.0
    reached = ~collided & (geo.dist[0] <= tol)
    active = ~(collided | reached)
    n_active = int(np.count_nonzero(active))
    stride = record_stride(n_steps)
    poses: list[tuple[FloatArray, FloatArray, FloatArray]] = [(x, y, alpha)] if record else []
    posed = [0]

    step = 0
    while step < n_steps and n_active:
        bearing = bearings(geo.vx, geo.vy, alpha)
        d_o, phi_o = readings(geo, bearing, arrays, sensors)
        obs = Observation(geo.dist[0], bearing[0], d_o, phi_o)
        vr, vl = _check_command(*policy(obs), batch)
        vr = saturate(vr, vmax)
        vl = saturate(vl, vmax)
        if step:  # the first command has no predecessor; the active robots moved last step too
            d_r, d_l = vr - last_vr, vl - last_vl
            change += np.where(active, d_r * d_r + d_l * d_l, 0.0)
        last_vr, last_vl = vr, vl
        nx, ny, na, advance = arc_step_and_advance(x, y, alpha, vr, vl, dt, robot.wheel_base)
        # Stopped robots freeze: they keep their pose and stop accumulating J (eq. (8)).
        if n_active == batch:
            x, y, alpha = nx, ny, na
            path += np.abs(advance)
        else:
            x, y, alpha = (
                np.where(active, nx, x),
                np.where(active, ny, y),
                np.where(active, na, alpha),
            )
            path += np.where(active, np.abs(advance), 0.0)
        step += 1
        geo = geometry(x, y, arrays, body)
        gap = geo.gap
        if n_active == batch:
            min_gap = np.minimum(min_gap, gap)
        else:
            min_gap = np.where(active, np.minimum(min_gap, gap), min_gap)
        touching = gap < 0.0
        ended = touching | (geo.dist[0] <= tol)
        if n_active < batch:
            ended &= active
        if np.count_nonzero(ended):
            # A collision outranks reaching in the same step: the run is unsafe either way.
            collided |= ended & touching
            reached |= ended & ~touching
            stop_step[ended] = step
            active &= ~ended
            n_active = int(np.count_nonzero(active))
        if record and (step % stride == 0 or not n_active or step == n_steps):
            poses.append((x, y, alpha))
            posed.append(step)
        if progress is not None:
            progress(step, n_steps)

    timed_out = active.copy()
    stop_step = np.where(active, step, stop_step)
    shape = (n_variants, n_scen)
    trajectories = None
    if record:
        stacked = np.asarray(poses).reshape(len(poses), 3, n_variants, n_scen)
        trajectories = Trajectories(
            t=np.asarray(posed[: len(poses)], dtype=np.float64) * dt,
            x=np.moveaxis(stacked[:, 0], 0, -1),
            y=np.moveaxis(stacked[:, 1], 0, -1),
            alpha=np.moveaxis(stacked[:, 2], 0, -1),
        )
    return SimResult(
        names=tuple(s.name for s in items),
        reached=reached.reshape(shape),
        collided=collided.reshape(shape),
        timed_out=timed_out.reshape(shape),
        J=path.reshape(shape),
        time=(stop_step.astype(np.float64) * dt).reshape(shape),
        min_clearance=min_gap.reshape(shape),
        trajectories=trajectories,
        dt=dt,
        t_max=t_max,
        wheel_change=mean_change(change, stop_step).reshape(shape),
    )
