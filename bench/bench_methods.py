"""GA against CMA-ES at equal evaluation budgets on the paper's seven scenarios.

    python bench/bench_methods.py [--seeds 1,2,3,4,5] [--population 10] [--generations 40]
                                  [--model models/khepera_hierarchy.fz] [--backend auto]

Runs `fuzzydsl tune MODEL --method M --seed S` for both methods and every seed, in turns
(so the machine's load hits both alike), each with the same population x (generations + 1)
evaluations, and prints each method's best cost per seed, then the median and the spread
(min - max). The cost is tune's: the sum of J over the scenarios, with failures ranked
below every success.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def tune(model: str, method: str, seed: int, population: int, generations: int,
         backend: str, report: Path) -> tuple[float, float]:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fuzzydsl", "tune", model, "--method", method,
                    "--seed", str(seed), "--population", str(population), "--generations",
                    str(generations), "--backend", backend, "--report", str(report)],
                   check=True, cwd=ROOT, capture_output=True)
    return json.loads(report.read_text())["best_fitness"], time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--model", default="models/khepera_hierarchy.fz")
    ap.add_argument("--backend", default="auto")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    costs: dict[str, list[float]] = {"ga": [], "cmaes": []}
    seconds: dict[str, list[float]] = {"ga": [], "cmaes": []}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            for method in costs:
                c, s = tune(args.model, method, seed, args.population, args.generations,
                            args.backend, Path(tmp) / f"{method}-{seed}.json")
                costs[method].append(c)
                seconds[method].append(s)
                print(f"seed {seed} {method:<6} best cost {c:10.2f}  ({s:.1f} s)", flush=True)
    budget = args.population * (args.generations + 1)
    print(f"\n{args.model}, {budget} evaluations per run, seeds {args.seeds}")
    print("| method | median best cost | min | max | median seconds |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for method, values in costs.items():
        print(f"| {method} | {statistics.median(values):.2f} | {min(values):.2f} | "
              f"{max(values):.2f} | {statistics.median(seconds[method]):.1f} |")


if __name__ == "__main__":
    main()
