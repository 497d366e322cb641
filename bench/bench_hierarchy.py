"""Time of one evaluation of the whole hierarchy (models/khepera_hierarchy.fz) per batch size.

    python bench/bench_hierarchy.py [--repeat 5] [--sizes 1,70,10000]

One call evaluates 12 controllers (the target, FLC 1-8 as one batched template, FLC 9-12)
and eqs. (18)-(19) for every robot of the batch. Beside it, in the same run, the naive
NumPy target controller of bench_controller.py on the same batch: a yardstick for the
machine's load, so the ratio can be compared between runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

import fuzzydsl
from fuzzydsl.backends.systems import GraphPlan

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_controller import interleaved, naive_evaluator

F64 = NDArray[np.float64]
MODELS = Path(__file__).resolve().parent.parent / "models"


def robot_inputs(rng: np.random.Generator, n: int) -> dict[str, F64]:
    """Target and sensor readings for n robots, a little past their universes."""
    return {
        "d_t": rng.uniform(-50.0, 750.0, n),
        "phi_t": rng.uniform(-1.7, 1.7, n),
        "d_o": rng.uniform(-10.0, 160.0, (n, 8)),
        "phi_o": rng.uniform(-1.7, 1.7, (n, 8)),
    }


def size_line(system: GraphPlan, naive: Callable[[F64, F64 | None], F64],
              inputs: dict[str, F64], slots: F64, args: argparse.Namespace) -> str:
    """One row of the table: CPU time per call for a batch of robots."""
    n = inputs["d_t"].shape[0]
    x = np.stack([inputs["d_t"], inputs["phi_t"]], axis=1)
    t = interleaved({
        "system": lambda: system.evaluate(**inputs),
        "naive": lambda: naive(x, None),
        "slots": lambda: system.evaluate(slots, **inputs),
    }, args.repeat, args.min_seconds)
    return (f"{n:>7}  {t['system'] * 1e6:>9.1f}  {n / t['system']:>10.4g}  "
            f"{t['naive'] * 1e6:>15.1f}  {t['system'] / t['naive']:>6.1f}  "
            f"{t['slots'] * 1e6:>14.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sizes", default="1,70,10000")
    ap.add_argument("--min-seconds", type=float, default=0.1)
    args = ap.parse_args()
    model = fuzzydsl.compile(fuzzydsl.load(MODELS / "khepera_hierarchy.fz"))
    system = model.systems["khepera"]
    naive = naive_evaluator(model.controller("target"))
    base = model.slots.values
    rng = np.random.default_rng(0)
    print(f"system khepera: {system.n_rules} rules; best of {args.repeat}")
    print(f"{'robots':>7}  {'us/call':>9}  {'robots/s':>10}  {'naive target us':>15}  "
          f"{'ratio':>6}  {'slots (N,S) us':>14}")
    for n in (int(float(v)) for v in args.sizes.split(",")):
        print(size_line(system, naive, robot_inputs(rng, n),
                        base + rng.uniform(-1e-3, 1e-3, (n, base.size)), args))


if __name__ == "__main__":
    main()
