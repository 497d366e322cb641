"""`tune --data` on the issue's fitting problem: 35 rules, 70 consequents, 24 memberships.

    python bench/bench_fit.py [--rows 10000] [--noise 2.0] [--generations 10] [--population 10]

The model is `bench/models/target_fit.fz`: the target controller (Tables I-II) with every
membership centre and width tunable. The data: 10^4 rows of (d, phi) drawn uniformly, and
VR, VL from the same controller with its memberships moved (centres by up to a fifth of a
step, widths by up to 30 %) and its cells drawn anew in [0, 120], plus Gaussian noise of
standard deviation `--noise`: the noise floor is that RMSE. Two fits, timed in one process:
- the 70 cells alone, by one least-squares solve (the memberships left as written);
- all 94 slots: the GA over the 24 membership parameters with the solve inside;
- all 94 slots by `--method anfis`: the solve and Levenberg-Marquardt steps on the 24.
On a machine whose cores are shared, OpenBLAS's threads can wait on each other for
seconds: `OPENBLAS_NUM_THREADS=1 python bench/bench_fit.py` measures the methods alone.
The goal (issue: tune and evaluate any system): within 1.05x the noise floor, under 5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import fuzzydsl

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "bench" / "models" / "target_fit.fz"


def truth(model: fuzzydsl.LoadedModel, rng: np.random.Generator) -> np.ndarray:
    """The slot vector the data come from: memberships moved, cells drawn anew."""
    s = model.slots.values.astype(float).copy()
    for i, slot in enumerate(model.slots.slots):
        if slot.kind == "cell":
            s[i] = rng.uniform(0, 120)
        elif slot.name.endswith(".sigma"):
            s[i] *= rng.uniform(0.7, 1.3)
        else:  # a centre: within its bounds, half a step either side
            s[i] += rng.uniform(-0.4, 0.4) * (slot.hi - slot.lo)
    return np.clip(s, model.slots.lower, model.slots.upper)


def write_data(path: Path, rows: int, noise: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    model = fuzzydsl.load(MODEL)
    c = fuzzydsl.compile(model).controller("target")
    x = np.column_stack([rng.uniform(0, 700, rows), rng.uniform(-np.pi / 2, np.pi / 2, rows)])
    y = c.evaluate_array(x, truth(model, rng)) + rng.normal(0, noise, (rows, 2))
    with path.open("w") as fh:
        fh.write("d,phi,VR,VL\n")
        fh.writelines(f"{a!r},{b!r},{u!r},{v!r}\n" for a, b, u, v in np.column_stack(
            [x, y]).tolist())


def fit(data: Path, report: Path, extra: list[str]) -> tuple[float, float, dict]:
    """Wall seconds, CPU seconds (the child's user + system) and the report of one tune."""
    t = time.perf_counter()
    before = os.times()
    subprocess.run([sys.executable, "-m", "fuzzydsl", "tune", str(MODEL), "--data", str(data),
                    "--report", str(report), "--force", *extra], check=True, cwd=ROOT,
                   capture_output=True)
    after = os.times()
    cpu = (after.children_user - before.children_user
           + after.children_system - before.children_system)
    return time.perf_counter() - t, cpu, json.loads(report.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=10_000)
    ap.add_argument("--noise", type=float, default=2.0)
    ap.add_argument("--generations", type=int, default=10)
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--skip-ga", action="store_true", help="leave out the GA's run (minutes)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "train.csv"
        write_data(data, args.rows, args.noise, args.seed)
        runs = {"cells alone": ["--slots", "VR[*", "VL[*"],
                "cells and memberships": ["--generations", str(args.generations),
                                          "--population", str(args.population),
                                          "--seed", str(args.seed)],
                "same, --method anfis": ["--method", "anfis"]}
        if args.skip_ga:
            del runs["cells and memberships"]
        print(f"{args.rows} rows, noise {args.noise} (the RMSE floor)")
        for name, extra in runs.items():
            seconds, cpu, rep = fit(data, Path(tmp) / "r.json", extra)
            (train,) = rep["rows"]
            rmse = train["rmse_after"]
            ratio = max(rmse.values()) / args.noise
            print(f"  {name:<22} {rep['linear_slots']:>3} solved, {rep['searched_slots']:>3} "
                  f"searched: RMSE {', '.join(f'{k} {v:.3f}' for k, v in rmse.items())} "
                  f"({ratio:.3f}x the floor) in {seconds:.1f} s (whole command, "
                  f"{cpu:.1f} s CPU), {rep['seconds']:.1f} s fitting")


if __name__ == "__main__":
    main()
