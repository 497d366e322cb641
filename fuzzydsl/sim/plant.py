"""A user's plant in closed loop with a controller: the `Plant` protocol and its batched run.

A plant is any object with the attributes and methods of `Plant` (docs/plants.md). Its state
is a mapping of names to arrays whose first axis is the batch: every (variant, scenario)
episode of one call, variant-major, as the robot simulator orders them. One call per time
step advances the whole batch. `run_plant` owns the clock: it stops an episode when the
plant says it is done or failed, freezes its state from then on (so a plant never has to
mask stopped episodes itself), and records the state names the plant lists for plots.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import yaml
from numpy.typing import NDArray

from fuzzydsl.files import yaml_source
from fuzzydsl.lang.diagnostics import Diagnostic, FuzzyDslError, Severity, Span
from fuzzydsl.sim.scenarios import DEFAULT_DT, DEFAULT_T_MAX, MAX_STEPS

F64 = NDArray[np.float64]
State = Mapping[str, NDArray[Any]]
Controller = Callable[[Mapping[str, F64]], Mapping[str, F64]]

# Recorded states per episode at most, as the robot simulator keeps poses.
RECORD_POINTS = 2400


@dataclass(frozen=True)
class PlantScenarios:
    """The episodes' starting conditions: one raw mapping per scenario, and the clock."""

    path: str
    names: tuple[str, ...]
    rows: tuple[Mapping[str, Any], ...]
    dt: float | None
    t_max: float | None


@runtime_checkable
class Plant(Protocol):
    """A vectorised plant: B episodes advanced together, one call per time step.

    `inputs` are the controller inputs `observe` gives (by name), `outputs` the controller
    outputs `step` takes. `recorded` names the state arrays kept for plots; `must_finish`
    says whether an episode still running at t_max is a miss (True: the robot must reach
    its target) or a success (False: a regulator only has to hold out).
    """

    name: str
    inputs: Sequence[str]
    outputs: Sequence[str]
    recorded: Sequence[str]
    must_finish: bool

    def initial_state(self, scenarios: PlantScenarios, n_variants: int
                      ) -> dict[str, NDArray[Any]]:
        """The state of n_variants x len(scenarios.rows) episodes, first axis the batch:
        episode b starts from scenario b % len(scenarios.rows)."""
        ...

    def observe(self, state: State) -> Mapping[str, F64]:
        """The controller's inputs, each shaped (B,) (or (B, n) for an indexed input)."""
        ...

    def step(self, state: State, commands: Mapping[str, F64], dt: float
             ) -> dict[str, NDArray[Any]]:
        """The state dt seconds later under the controller's outputs (each (B,))."""
        ...

    def status(self, state: State) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """(done, failed) per episode, each (B,): either one stops the episode."""
        ...

    def cost(self, state: State) -> F64:
        """The episode cost so far, (B,): lower is better."""
        ...

    def cost_bound(self, t_max: float) -> float:
        """An upper bound on one successful episode's cost over t_max seconds."""
        ...


PROTOCOL_ATTRIBUTES = ("name", "inputs", "outputs", "recorded", "must_finish")
PROTOCOL_METHODS = ("initial_state", "observe", "step", "status", "cost", "cost_bound")


def protocol_problem(obj: object) -> str | None:
    """What keeps `obj` from being a `Plant` (the first missing or wrong member), or None."""
    for attr in PROTOCOL_ATTRIBUTES:
        if not hasattr(obj, attr):
            return f"it has no attribute '{attr}'"
    for method in PROTOCOL_METHODS:
        if not callable(getattr(obj, method, None)):
            return f"it has no method '{method}'"
    for attr in ("inputs", "outputs", "recorded"):
        value = getattr(obj, attr)
        if isinstance(value, str) or not isinstance(value, Sequence) or not all(
                isinstance(v, str) for v in value):
            return f"'{attr}' is not a sequence of names"
    if not isinstance(getattr(obj, "must_finish"), bool):  # noqa: B009 (obj: object)
        return "'must_finish' is not True or False"
    return None


def _scenario_error(path: str, node: yaml.Node | None, message: str) -> FuzzyDslError:
    span = Span.from_marks(path, node.start_mark, node.end_mark) if node is not None else None
    return FuzzyDslError([Diagnostic(Severity.ERROR, "plant-scenarios", message, span)])


def read_plant_scenarios(path: str | Path) -> PlantScenarios:
    """A plant's scenario file: `scenarios:` (mappings with a `name`), optional `defaults:`
    with `dt` and `t_max` in seconds. Raises FuzzyDslError with the position of a problem."""
    file = str(path)
    text = yaml_source.read_text(path, "P101", "plant scenario file")
    data, root = yaml_source.parse(text, file, "P102")
    if not isinstance(data, dict) or not isinstance(root, yaml.MappingNode):
        raise _scenario_error(file, root, "a plant scenario file is a mapping with "
                              "'scenarios:' (a list of mappings, each with a name)")
    nodes = {k.value: v for k, v in root.value if isinstance(k, yaml.ScalarNode)}
    rows = data.get("scenarios")
    if not isinstance(rows, list) or not rows:
        raise _scenario_error(file, nodes.get("scenarios", root),
                              "'scenarios' must be a non-empty list of mappings")
    item_nodes = getattr(nodes.get("scenarios"), "value", [])
    names: list[str] = []
    for k, row in enumerate(rows):
        node = item_nodes[k] if k < len(item_nodes) else None
        if not isinstance(row, dict) or not isinstance(row.get("name"), str):
            raise _scenario_error(file, node, f"scenario {k + 1} must be a mapping with a "
                                  "'name'")
        if row["name"] in names:
            raise _scenario_error(file, node, f"scenario name '{row['name']}' given twice")
        names.append(row["name"])
    defaults = data.get("defaults") or {}
    clock: dict[str, float | None] = {"dt": None, "t_max": None}
    for key in clock:
        value = defaults.get(key) if isinstance(defaults, dict) else None
        if value is not None and not (isinstance(value, int | float)
                                      and not isinstance(value, bool)
                                      and math.isfinite(value) and value > 0):
            raise _scenario_error(file, nodes.get("defaults", root),
                                  f"defaults.{key} must be a number of seconds above 0")
        clock[key] = float(value) if value is not None else None
    return PlantScenarios(file, tuple(names), tuple(rows), clock["dt"], clock["t_max"])


@dataclass(frozen=True)
class PlantRun:
    """The episodes' outcomes, each array (n_variants, n_scen); `trace` maps each recorded
    state name to its values at the times `t`, (n_variants, n_scen, n_recorded, ...)."""

    names: tuple[str, ...]
    done: NDArray[np.bool_]
    failed: NDArray[np.bool_]
    timed_out: NDArray[np.bool_]
    cost: F64
    steps: NDArray[np.int64]
    t: F64
    trace: dict[str, NDArray[Any]]
    state: dict[str, NDArray[Any]]  # the final state, batch first (B = V x S)
    dt: float
    t_max: float

    @property
    def success(self) -> NDArray[np.bool_]:
        """Done, or (for a plant that need not finish) still running at t_max, never failed."""
        return self.done & ~self.failed


class PlantError(Exception):
    """A plant (or the controller's commands) broke during a run: the one-line message."""


def clock(scenarios: PlantScenarios, dt: float | None, t_max: float | None
          ) -> tuple[float, float, int]:
    """dt, t_max (the caller's, else the file's, else the robot's defaults) and the steps."""
    dt = dt if dt is not None else scenarios.dt or DEFAULT_DT
    t_max = t_max if t_max is not None else scenarios.t_max or DEFAULT_T_MAX
    steps = t_max / dt
    if not steps <= MAX_STEPS:
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "sim-steps", f"t_max {t_max:g} s at dt {dt:g} s needs "
            f"{steps:.3g} steps; the limit is {MAX_STEPS:,} steps (t_max / dt)", None)])
    return dt, t_max, math.ceil(steps - 1e-9)


def _call(plant: Plant, what: str, step: int, fn: Callable[..., Any], *args: Any) -> Any:
    """`fn(*args)`, a plant's exception turned into one line naming the plant and step."""
    try:
        return fn(*args)
    except PlantError:
        raise
    # The user's code: whatever it raises is reported, not a trace; sys.exit() in a
    # plant is the plant's bug, not a way to end fuzzydsl with its own status.
    except (Exception, SystemExit) as exc:
        raise PlantError(f"plant '{plant.name}' raised {type(exc).__name__} in {what} at "
                         f"step {step}: {exc}") from None


def _batch_array(plant: Plant, what: str, step: int, value: Any, batch: int,
                 dtype: type | None = None) -> NDArray[Any]:
    arr = np.asarray(value) if dtype is None else np.asarray(value, dtype=dtype)
    if arr.ndim == 0 or arr.shape[0] != batch:
        raise PlantError(f"plant '{plant.name}': {what} at step {step} has shape {arr.shape}; "
                         f"expected the batch ({batch},) first")
    return arr


def _state(plant: Plant, what: str, step: int, value: Any, batch: int
           ) -> dict[str, NDArray[Any]]:
    if not isinstance(value, Mapping):
        raise PlantError(f"plant '{plant.name}': {what} at step {step} returned "
                         f"{type(value).__name__}, not a mapping of names to arrays")
    return {k: _batch_array(plant, f"{what} '{k}'", step, v, batch) for k, v in value.items()}


def _frozen(old: Mapping[str, NDArray[Any]], new: dict[str, NDArray[Any]],
            active: NDArray[np.bool_]) -> dict[str, NDArray[Any]]:
    """`new` for running episodes, `old` for stopped ones (every state array)."""
    out = {}
    for k, v in new.items():
        mask = active.reshape(active.shape + (1,) * (v.ndim - 1))
        out[k] = np.where(mask, v, old[k]) if k in old else v
    return out


def record_stride(n_steps: int, points: int | None = None) -> int:
    """Steps between recorded states: at most `points` (default RECORD_POINTS) + 2 over
    `n_steps` steps, the last step always among them."""
    return max(1, math.ceil(n_steps / max(1, RECORD_POINTS if points is None else points)))


def run_plant(
    plant: Plant,
    controller: Controller,
    scenarios: PlantScenarios,
    *,
    n_variants: int = 1,
    dt: float | None = None,
    t_max: float | None = None,
    record: bool = True,
    progress: Callable[[int, int], None] | None = None,
    record_points: int | None = None,
) -> PlantRun:
    """Every (variant, scenario) episode until done, failed or t_max.

    `controller` maps the observed inputs of the whole batch to its outputs. Raises
    PlantError when the plant raises or returns arrays of the wrong shape, or the
    controller's commands are not finite. `progress(step, steps)` is called after every
    step; at most `record_points` + 2 states are recorded (default RECORD_POINTS).
    """
    dt, t_max, n_steps = clock(scenarios, dt, t_max)
    n_scen = len(scenarios.rows)
    batch = n_variants * n_scen
    state = _state(plant, "initial_state", 0, _call(
        plant, "initial_state", 0, plant.initial_state, scenarios, n_variants), batch)

    def flags(step: int) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        got = _call(plant, "status", step, plant.status, state)
        if not (isinstance(got, tuple) and len(got) == 2):
            raise PlantError(f"plant '{plant.name}': status at step {step} must return "
                             "(done, failed)")
        return (_batch_array(plant, "status done", step, got[0], batch, bool),
                _batch_array(plant, "status failed", step, got[1], batch, bool))

    done0, failed = flags(0)
    failed = failed.copy()
    done = done0 & ~failed
    active = ~(done | failed)
    n_active = int(np.count_nonzero(active))
    stop_step = np.zeros(batch, dtype=np.int64)
    stride = record_stride(n_steps, record_points)
    kept: list[dict[str, NDArray[Any]]] = [_recorded(plant, state)] if record else []
    posed = [0]
    step = 0
    while step < n_steps and n_active:
        observed = _call(plant, "observe", step, plant.observe, state)
        commands = _commands(plant, controller, observed, step, batch)
        new = _state(plant, "step", step, _call(plant, "step", step, plant.step, state,
                                                commands, dt), batch)
        state = new if n_active == batch else _frozen(state, new, active)
        step += 1
        now_done, now_failed = flags(step)
        ended = now_done | now_failed
        if n_active < batch:
            ended &= active
        if np.count_nonzero(ended):
            # Failing outranks finishing in the same step, as a collision outranks reaching.
            failed |= ended & now_failed
            done |= ended & ~now_failed
            stop_step[ended] = step
            active &= ~ended
            n_active = int(np.count_nonzero(active))
        if record and (step % stride == 0 or not n_active or step == n_steps):
            kept.append(_recorded(plant, state))
            posed.append(step)
        if progress is not None:
            progress(step, n_steps)
    timed_out = active.copy()
    if not plant.must_finish:
        done = done | timed_out
    stop_step = np.where(active, step, stop_step)
    cost = _batch_array(plant, "cost", step, _call(plant, "cost", step, plant.cost, state),
                        batch, np.float64)
    shape = (n_variants, n_scen)
    trace = {k: np.moveaxis(np.asarray([r[k] for r in kept]).reshape(
        (len(kept), *shape, *kept[0][k].shape[1:])), 0, 2) for k in (kept[0] if kept else {})}
    return PlantRun(
        names=scenarios.names, done=done.reshape(shape), failed=failed.reshape(shape),
        timed_out=timed_out.reshape(shape), cost=cost.reshape(shape),
        steps=stop_step.reshape(shape), t=np.asarray(posed, dtype=np.float64) * dt,
        trace=trace, state=state, dt=dt, t_max=t_max)


def _recorded(plant: Plant, state: State) -> dict[str, NDArray[Any]]:
    missing = [k for k in plant.recorded if k not in state]
    if missing:
        raise PlantError(f"plant '{plant.name}' records '{missing[0]}', which is not in its "
                         "state")
    return {k: state[k] for k in plant.recorded}


def _commands(plant: Plant, controller: Controller, observed: Any, step: int, batch: int
              ) -> dict[str, F64]:
    if not isinstance(observed, Mapping):
        raise PlantError(f"plant '{plant.name}': observe at step {step} returned "
                         f"{type(observed).__name__}, not a mapping of input names to arrays")
    missing = [n for n in plant.inputs if n not in observed]
    if missing:
        raise PlantError(f"plant '{plant.name}': observe at step {step} gave no "
                         f"'{missing[0]}'")
    out = controller({n: observed[n] for n in plant.inputs})
    commands = {}
    for name in plant.outputs:
        value = np.asarray(out[name], dtype=np.float64)
        if value.shape != (batch,):
            raise PlantError(f"controller output '{name}' at step {step} has shape "
                             f"{value.shape}, expected ({batch},)")
        if not np.isfinite(value).all():
            raise PlantError(f"controller output '{name}' is not finite at step {step}")
        commands[name] = value
    return commands
