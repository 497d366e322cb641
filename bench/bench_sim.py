"""Closed-loop robot-steps per second (controller graph + sensing + integration).

Run by hand: `python bench/bench_sim.py [--backend numpy|numba]`. Batches of 1, 7, 70 and
700 robots (copies of the paper's seven scenarios), 2 s of simulated time at dt = 0.01 s,
so no robot stops early and every robot-step is counted. Goal (issue 4): >= 200 000
robot-steps per second at a batch of 70 on the NumPy backend.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

import fuzzydsl
from fuzzydsl.sim.runner import run_scenarios
from fuzzydsl.sim.scenarios import ScenarioSet, load_scenarios

ROOT = Path(__file__).resolve().parents[1]


def replicated(base: ScenarioSet, n: int) -> ScenarioSet:
    """n robots: the base scenarios repeated (renamed so names stay unique)."""
    items = [base.scenarios[k % len(base.scenarios)].model_copy(update={"name": f"s{k}"})
             for k in range(n)]
    return ScenarioSet(defaults=base.defaults, scenarios=tuple(items))


def measure(compiled: fuzzydsl.CompiledModel, scenarios: ScenarioSet, backend: str,
            t_max: float, dt: float, repeats: int) -> float:
    """Best robot-steps per second over `repeats` runs."""
    steps = round(t_max / dt)
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        if backend == "numba":
            from fuzzydsl.sim.numba_closed_loop import run_scenarios_numba

            run_scenarios_numba(compiled, scenarios, dt=dt, t_max=t_max, record=False)
        else:
            run_scenarios(compiled, scenarios, dt=dt, t_max=t_max, record=False)
        seconds = time.perf_counter() - t0
        best = max(best, len(scenarios.scenarios) * steps / seconds)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", default=str(ROOT / "models" / "khepera_hierarchy.fz"))
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    compiled = fuzzydsl.compile(fuzzydsl.load(args.model))
    base = load_scenarios(ROOT / "models" / "scenarios" / "paper.yaml")
    print(f"machine: {platform.processor() or platform.machine()}, numpy {np.__version__}")
    print(f"{'robots':>7} {'robot-steps/s':>14}")
    for n in (1, 7, 70, 700):
        rate = measure(compiled, replicated(base, n), args.backend, 2.0, 0.01, args.repeats)
        print(f"{n:>7} {rate:>14,.0f}")


if __name__ == "__main__":
    main()
