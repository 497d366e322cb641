"""The paper's Khepera II robot as a `Plant`: the built-in simulator behind the plant protocol.

`closed_loop.simulate` runs the robot as this plant under `run_plant` (as `PolicyPlant`, for
any policy); `KheperaPlant` fed to a model by its port names gives the same J, outcomes,
times, clearances, wheel-speed changes and paths to the bit, and so does the numba
simulator (tests/test_plant.py, tests/test_numba_backend.py). Each step's geometry is
computed once after the move (for the stop checks and the next step's sensing); the state
keeps what outlives a step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fuzzydsl.sim.kinematics import arc_step_and_advance, saturate
from fuzzydsl.sim.model_policy import RobotInterface, interface_of, model_inputs, robot_for
from fuzzydsl.sim.plant import PlantRun, PlantScenarios, State
from fuzzydsl.sim.results import Observation, SimResult, Trajectories, mean_change
from fuzzydsl.sim.robot import KHEPERA_II, RobotSpec
from fuzzydsl.sim.scenario_arrays import scenario_arrays
from fuzzydsl.sim.scenarios import Scenario, load_scenarios
from fuzzydsl.sim.sensing import (
    FieldArrays,
    Geometry,
    bearings,
    field_arrays,
    geometry,
    readings,
    sensor_arrays,
)

if TYPE_CHECKING:  # for annotations only
    from fuzzydsl.compiled import CompiledModel

F64 = NDArray[np.float64]


class KheperaPlant:
    """The differential-drive robot of the paper among its scenario file's obstacles.

    Episode cost: J, eq. (8), the distance covered (mm). Done: within reach of the target;
    failed: touching an obstacle; a robot still driving at t_max has missed.
    """

    # Typed as the protocol declares them, so that the robot is a `Plant` to the type checker.
    name: str = "khepera"
    inputs: Sequence[str]
    outputs: Sequence[str] = ("VR", "VL")
    recorded: Sequence[str] = ("x", "y", "alpha")
    must_finish: bool = True

    def __init__(self, iface: RobotInterface | None, robot: RobotSpec = KHEPERA_II,
                 items: tuple[Scenario, ...] | None = None) -> None:
        self.iface = iface
        self.robot = robot
        self.inputs = () if iface is None else tuple(
            n for n in (iface.d_t, iface.phi_t, iface.d_o, iface.phi_o) if n is not None)
        self._items = items  # the scenarios, when not read from the scenario file's path
        self._arrays: FieldArrays | None = None
        self._sensors = sensor_arrays(robot)
        self._geo: tuple[NDArray[Any], Geometry] | None = None  # (x it was computed at, geo)

    def _geometry(self, x: F64, y: F64) -> Geometry:
        assert self._arrays is not None, "initial_state starts a batch"
        geo = geometry(x, y, self._arrays, self.robot.body_radius)
        self._geo = (x, geo)
        return geo

    def _geometry_at(self, state: State) -> Geometry:
        # The geometry of the last step's move is the current one unless run_plant froze a
        # stopped robot since (the pose is then a new array): recompute it then.
        if self._geo is not None and self._geo[0] is state["x"]:
            return self._geo[1]
        return self._geometry(state["x"], state["y"])

    def initial_state(self, scenarios: PlantScenarios, n_variants: int
                      ) -> dict[str, NDArray[Any]]:
        """The robots at their scenarios' starts, the obstacles held for the batch."""
        items = self._items if self._items is not None else load_scenarios(
            scenarios.path).scenarios
        lay = scenario_arrays(items, n_variants)
        # Row 0 of the geometry is the target: d_t and phi_t come out of the obstacle arrays.
        self._arrays = field_arrays(lay.field, lay.target)
        x, y = lay.start[:, 0].copy(), lay.start[:, 1].copy()
        geo = self._geometry(x, y)
        batch = x.shape[0]
        zeros = np.zeros(batch)
        return {"x": x, "y": y, "alpha": lay.heading.copy(), "path": zeros,
                "change": zeros, "last_vr": zeros, "last_vl": zeros,
                "steps": np.zeros(batch, dtype=np.int64), "min_gap": geo.gap,
                "gap": geo.gap, "dist_t": geo.dist[0]}

    def observe(self, state: State) -> dict[str, Any]:
        """The target's distance and angle and the sensor readings, as the model's inputs."""
        assert self.iface is not None, "a robot fed to a model knows its ports"
        return model_inputs(self.iface, self.observation(state))

    def observation(self, state: State) -> Observation:
        """What the robots sense: the target's distance and angle, the sensor readings."""
        geo = self._geometry_at(state)
        bearing = bearings(geo.vx, geo.vy, state["alpha"])
        assert self._arrays is not None
        d_o, phi_o = readings(geo, bearing, self._arrays, self._sensors)
        return Observation(geo.dist[0], bearing[0], d_o, phi_o)

    def step(self, state: State, commands: Mapping[str, F64], dt: float
             ) -> dict[str, NDArray[Any]]:
        """The robots after one arc of dt under the saturated wheel speeds."""
        vmax = self.robot.max_wheel_speed
        vr, vl = saturate(commands["VR"], vmax), saturate(commands["VL"], vmax)
        # The first command has no predecessor: no change is counted for it.
        d_r, d_l = vr - state["last_vr"], vl - state["last_vl"]
        change = state["change"] + np.where(state["steps"] > 0, d_r * d_r + d_l * d_l, 0.0)
        nx, ny, na, advance = arc_step_and_advance(state["x"], state["y"], state["alpha"],
                                                   vr, vl, dt, self.robot.wheel_base)
        geo = self._geometry(nx, ny)
        return {"x": nx, "y": ny, "alpha": na, "path": state["path"] + np.abs(advance),
                "change": change, "last_vr": vr, "last_vl": vl, "steps": state["steps"] + 1,
                "min_gap": np.minimum(state["min_gap"], geo.gap), "gap": geo.gap,
                "dist_t": geo.dist[0]}

    def status(self, state: State) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """(reached the target, touching an obstacle)."""
        return state["dist_t"] <= self.robot.reach_tolerance, state["gap"] < 0.0

    def cost(self, state: State) -> F64:
        """J, eq. (8): the distance covered, mm."""
        return np.asarray(state["path"], dtype=np.float64)

    def cost_bound(self, t_max: float) -> float:
        """The farthest a robot can drive in t_max at full wheel speed, mm."""
        return self.robot.max_wheel_speed * t_max


class PolicyPlant(KheperaPlant):
    """The robot among given scenarios, observed whole: its one input, `observation`, is
    the `Observation` a policy reads (`closed_loop.simulate` drives it so)."""

    def __init__(self, items: tuple[Scenario, ...], robot: RobotSpec = KHEPERA_II) -> None:
        super().__init__(None, robot, items)
        self.inputs = ("observation",)

    def observe(self, state: State) -> dict[str, Any]:
        return {"observation": self.observation(state)}


def khepera_plant(compiled: CompiledModel, robot: RobotSpec = KHEPERA_II) -> KheperaPlant:
    """The robot fed as the model's port names say (see `model_policy`), its sensor range
    the model's obstacle-distance universe, as `run` and `tune` drive it."""
    iface = interface_of(compiled)
    return KheperaPlant(iface, robot_for(iface, robot))


def sim_result(run: PlantRun) -> SimResult:
    """A robot plant's run as the built-in simulator reports it."""
    shape = run.cost.shape
    trajectories = None
    if run.trace:
        trajectories = Trajectories(t=run.t, x=run.trace["x"], y=run.trace["y"],
                                    alpha=run.trace["alpha"])
    steps = run.steps.reshape(-1)
    return SimResult(
        names=run.names, reached=run.done, collided=run.failed, timed_out=run.timed_out,
        J=run.cost, time=(steps.astype(np.float64) * run.dt).reshape(shape),
        min_clearance=np.asarray(run.state["min_gap"]).reshape(shape),
        trajectories=trajectories, dt=run.dt, t_max=run.t_max,
        wheel_change=mean_change(run.state["change"], steps).reshape(shape))
