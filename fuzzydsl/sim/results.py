"""What a closed-loop run of the robot gives: what the policy observes, and the outcomes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fuzzydsl.sim.kinematics import FloatArray


@dataclass(frozen=True)
class Observation:
    """What the policy sees at one step: target (d_t, phi_t) (B,), sensors (d_o, phi_o) (B, 8)."""

    d_t: FloatArray
    phi_t: FloatArray
    d_o: FloatArray
    phi_o: FloatArray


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
