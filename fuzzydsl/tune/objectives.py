"""The declared cost of tuning on scenarios: weighted terms over each robot's outcome.

A declaration (`Objective`, the `objective:` mapping of the tune settings) weighs terms that
are each computed per robot (individual x scenario) from a `SimResult`:

- `J`: eq. (8), the distance covered, mm;
- `time`: the time to the stop, s;
- `clearance`: how far the closest approach came below `margin`, mm (0 when it never did);
- `smoothness`: the mean squared change of the wheel speeds between steps, (mm/s)^2;
- `match`: the squared relative error of J to a given value per scenario.

An individual whose every scenario succeeds costs the weighted sum over terms and scenarios;
collisions and misses rank below every success as `penalised_cost` does, whatever the terms
(`failures: ranked`, the default: fewer failures first, then fewer collisions), or with
`failures: collisions_last` every individual with a collision ranks below every one without
(fewer collisions first, then as `ranked`), so no count of misses can buy a collision.
The default declaration, `J: 1`, is the paper's cost and gives the same floats as
`penalised_cost(J, ...)` alone: the weight 1 multiplies exactly and the terms at weight 0
are not computed at all.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from fuzzydsl.tune.fitness import penalised_cost

if TYPE_CHECKING:  # the simulator sits beside the tuner: types only
    from fuzzydsl.sim.closed_loop import SimResult

F64 = NDArray[np.float64]

TERMS = ("J", "time", "clearance", "smoothness", "match")
UNITS = {"J": "mm", "time": "s", "clearance": "mm", "smoothness": "(mm/s)^2", "match": ""}
# Slack on the bound of a success's cost, as the GA has always used for J alone.
BOUND_SLACK = 1.01

_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class ClearanceTerm(BaseModel):
    """Penalty per mm the closest approach to an obstacle came below `margin`."""

    model_config = _STRICT

    weight: float = Field(1.0, ge=0.0, description="cost per mm below the margin")
    margin: float = Field(20.0, gt=0.0, description="the distance from obstacles, mm")


class MatchTerm(BaseModel):
    """((J - value) / value)^2 per scenario with a value: given, or the paper's printed J."""

    model_config = _STRICT

    weight: float = Field(1.0, ge=0.0, description="cost per unit of squared relative error")
    paper: Literal["before", "after"] | None = Field(
        None, description="match the scenario file's paper J (before or after tuning)")
    values: dict[str, float] | None = Field(None, description="J to match, per scenario name")

    @model_validator(mode="after")
    def _one_source(self) -> MatchTerm:
        if (self.paper is None) == (self.values is None):
            raise ValueError("match needs either 'paper: before|after' or 'values' (not both)")
        bad = [k for k, v in (self.values or {}).items() if not v > 0]
        if bad:
            raise ValueError(f"match values must be above 0 (J is a distance): {', '.join(bad)}")
        return self


class Objective(BaseModel):
    """The weighted terms of the cost; a term left out weighs 0 (is not computed)."""

    model_config = _STRICT

    J: float = Field(0.0, ge=0.0, description="weight of eq. (8)'s path length, per mm")
    time: float = Field(0.0, ge=0.0, description="weight of the time to reach, per s")
    clearance: ClearanceTerm | None = None
    smoothness: float = Field(0.0, ge=0.0, description="weight of the mean squared "
                              "wheel-speed change, per (mm/s)^2")
    match: MatchTerm | None = None
    failures: Literal["ranked", "collisions_last"] = Field(
        "ranked", description="collisions and misses rank below every success; "
        "collisions_last: a collision also below every miss")

    @model_validator(mode="after")
    def _something_to_minimise(self) -> Objective:
        if not any(w > 0 for w in self.weights().values()):
            raise ValueError("the objective has no term with a weight above 0")
        return self

    def weights(self) -> dict[str, float]:
        """Every term's weight, in TERMS order (0 for a term left out)."""
        return {"J": self.J, "time": self.time,
                "clearance": self.clearance.weight if self.clearance else 0.0,
                "smoothness": self.smoothness,
                "match": self.match.weight if self.match else 0.0}

    def active(self) -> list[str]:
        """The terms that count (weight above 0), in TERMS order."""
        return [t for t, w in self.weights().items() if w > 0]


DEFAULT_OBJECTIVE = Objective(J=1.0)


def match_targets(objective: Objective, names: Sequence[str],
                  paper: Sequence[tuple[float, float] | None], *, strict: bool = True) -> F64:
    """The J to match per scenario (NaN where none), for `names` with their paper (before,
    after) values. Raises ValueError naming a `values` key that is no scenario, if `strict`
    (validation scenarios are other scenarios: the keys name the training ones)."""
    out = np.full(len(names), np.nan)
    m = objective.match
    if m is None or m.weight == 0:
        return out
    if m.paper is not None:
        pick = 0 if m.paper == "before" else 1
        for k, p in enumerate(paper):
            if p is not None:
                out[k] = p[pick]
        return out
    from fuzzydsl.lang.diagnostics import did_you_mean

    for name, value in (m.values or {}).items():
        if name not in names:
            if not strict:
                continue
            hint = did_you_mean(name, names)
            raise ValueError(f"objective match: no scenario named '{name}'"
                             + (f" ({hint})" if hint else ""))
        out[list(names).index(name)] = value
    return out


def term_values(objective: Objective, res: SimResult, targets: F64,
                terms: Sequence[str] | None = None) -> dict[str, F64]:
    """Each term (the active ones by default), unweighted, per robot: shape (P, S)."""
    out: dict[str, F64] = {}
    for t in objective.active() if terms is None else terms:
        if t == "J":
            out[t] = res.J
        elif t == "time":
            out[t] = res.time
        elif t == "clearance":
            margin = objective.clearance.margin if objective.clearance else 0.0
            # No obstacle: min_clearance is inf and the penalty 0.
            out[t] = np.maximum(margin - res.min_clearance, 0.0)
        elif t == "smoothness":
            out[t] = res.wheel_change
        elif t == "match":
            with np.errstate(invalid="ignore"):
                rel = (res.J - targets) / targets
            out[t] = np.where(np.isnan(targets), 0.0, rel * rel)
        else:
            raise ValueError(f"unknown objective term {t!r}")
    return out


def cost_bound(objective: Objective, n_scenarios: int, max_speed: float, t_max: float,
               targets: F64, *, j_max: float | None = None) -> float:
    """An upper bound on a success's cost over `n_scenarios`, for `penalised_cost`'s tiers.

    J is at most `j_max` per scenario (a plant's bound on its episode cost; by default
    max_speed * t_max, the bound the GA always used), time t_max,
    the clearance penalty its margin (a success never touched), the mean squared change
    (2 max_speed)^2 per wheel, the squared relative error that of J's farthest value.
    """
    parts: list[float] = []
    w = objective.weights()
    farthest = max_speed * t_max if j_max is None else j_max
    if w["J"]:
        parts.append(w["J"] * (farthest * n_scenarios))
    if w["time"]:
        parts.append(w["time"] * (t_max * n_scenarios))
    if w["clearance"] and objective.clearance is not None:
        parts.append(w["clearance"] * (objective.clearance.margin * n_scenarios))
    if w["smoothness"]:
        parts.append(w["smoothness"] * (8.0 * max_speed * max_speed * n_scenarios))
    if w["match"]:
        given = targets[~np.isnan(targets)]
        worst = np.maximum(given, farthest - given) / given
        parts.append(w["match"] * float(np.sum(worst * worst)))
    return sum(parts) * BOUND_SLACK


def scenario_cost(objective: Objective, values: Mapping[str, F64]) -> F64:
    """The weighted sum of the terms per robot, (P, S): what a success costs per scenario."""
    w = objective.weights()
    total: F64 | None = None
    for t in objective.active():
        part = w[t] * values[t]
        total = part if total is None else total + part
    assert total is not None  # an Objective has an active term
    return total


def objective_cost(objective: Objective, res: SimResult, targets: F64,
                   bound: float) -> F64:
    """Cost per individual, (P,): the weighted terms summed over scenarios when all succeed,
    else ranked below every success by failures (`penalised_cost`)."""
    per = scenario_cost(objective, term_values(objective, res, targets))
    cost = penalised_cost(per, res.reached & ~res.collided, res.collided,
                          remaining=None, j_bound=bound)
    if objective.failures == "collisions_last":
        cost = cost + collision_tier(res.collided, bound)
    return cost


def collision_tier(collided: NDArray[np.bool_], bound: float) -> F64:
    """What `collisions_last` adds per individual, (P,): whole collision tiers above every
    penalised cost without a collision. `penalised_cost` puts a failed individual at most
    `unit * (S * 2 (S + 1) + 2 S + 1)` above `bound` over S scenarios (unit = max(|bound|,
    1)); one tier is a unit more than that, so a collision outweighs any number of misses."""
    n = collided.shape[1]
    unit = max(abs(float(bound)), 1.0)
    tier = unit * (2.0 * n * (n + 1) + 2.0 * n + 2.0)
    return tier * np.count_nonzero(collided, axis=1).astype(np.float64)


def term_totals(objective: Objective, res: SimResult, targets: F64, row: int = 0
                ) -> dict[str, float]:
    """Each active term summed over the scenarios for individual `row` (failed scenarios
    included), and the counts of collisions and misses: the report's figures."""
    values = term_values(objective, res, targets)
    out = {t: float(np.sum(v[row])) for t, v in values.items()}
    out["collisions"] = float(np.count_nonzero(res.collided[row]))
    out["misses"] = float(np.count_nonzero(~res.reached[row] & ~res.collided[row]))
    return out


def finite_or_none(x: float) -> float | None:
    """A report's number, or None (JSON null) where it is not finite."""
    return x if math.isfinite(x) else None
