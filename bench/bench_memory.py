"""Peak memory (max RSS) of `run --plot` on 1000 timed-out robots and `tune --generations 0`.

Run by hand: `python bench/bench_memory.py [--robots 1000] [--backend numpy|numba|auto]`.
Cases: `run --plot` on the timed-out robots, `tune --generations 0` on the paper's
scenarios, `tune --generations 0 --population 2` on `--tune-robots` timed-out robots, and
one evaluation of 1000 samples by a 316 x 316 table controller with `and min` / `and
product` (B13; the table cases ignore --backend).
The scenario file comes from the layout generator (`python -m fuzzydsl.sim.layouts`), with
every target moved 100 m away along its own bearing: no robot arrives within t_max = 60 s,
so every robot runs every step (the worst case for recording trajectories, issue 12 B12).
Each command runs in its own child process; its peak RSS is read with `os.wait4`.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "khepera_hierarchy.fz"


def timed_out_layouts(out: Path, robots: int) -> None:
    """`robots` generated layouts whose targets lie far beyond reach."""
    raw = out.with_suffix(".raw.yaml")
    subprocess.run([sys.executable, "-m", "fuzzydsl.sim.layouts", str(raw), "--count",
                    str(robots), "--seed", "7"], check=True, cwd=ROOT)
    doc = yaml.safe_load(raw.read_text())
    for sc in doc["scenarios"]:
        tx, ty = sc["target"]
        bearing = math.atan2(ty, tx)
        sc["target"] = [round(1e5 * math.cos(bearing), 1), round(1e5 * math.sin(bearing), 1)]
    doc.setdefault("defaults", {})["t_max"] = 60
    out.write_text(yaml.safe_dump(doc, sort_keys=False))


def big_table_model(out: Path, operator: str, n: int = 316) -> None:
    """An n x n table over two tri_partition inputs, `and OPERATOR` (issue 12 B13)."""
    names = [f"T{i}" for i in range(n)]
    rows = [" ".join(f"{(i * 7 + j * 3) % 97 / 97:.3f}" for j in range(n)) for i in range(n)]
    out.write_text("\n".join([
        "input a [0, 1] {", f"  {' '.join(names)} = tri_partition()", "}",
        "input b [0, 1] {", f"  {' '.join(names)} = tri_partition()", "}",
        "output v [0, 1]", "table big(a, b) {", "  a \\ b | " + " ".join(names),
        *(f"  {names[i]} | {rows[i]}" for i in range(n)), "}",
        "controller c(a, b) -> (v) {", f"  and {operator}", "  default 0", "  v = table big",
        "}", ""]))


EVALUATE = ("import sys, numpy as np, fuzzydsl; "
            "c = fuzzydsl.compile(fuzzydsl.load(sys.argv[1])).main_evaluator(); "
            "c.evaluate_array(np.random.default_rng(0).uniform(0, 1, (1000, 2)))")


def peak_mb(argv: list[str]) -> tuple[float, float, int]:
    """(peak RSS in MB, wall seconds, exit status) of one child process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _pid, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        sys.stderr.write(err.decode(errors="replace")[-2000:])
    return usage.ru_maxrss / 1024.0, time.perf_counter() - t0, proc.returncode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robots", type=int, default=1000)
    ap.add_argument("--backend", default="numpy", choices=["numpy", "numba", "auto"])
    ap.add_argument("--tune-robots", type=int, default=100,
                    help="timed-out robots of the second tune case (population 2)")
    ap.add_argument("--only", choices=["run", "tune", "tune-timeouts", "table-min",
                                       "table-product"])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scen = Path(tmp) / "timeouts.yaml"
        timed_out_layouts(scen, args.robots)
        few = Path(tmp) / "few.yaml"
        timed_out_layouts(few, args.tune_robots)
        for op in ("min", "product"):
            big_table_model(Path(tmp) / f"table_{op}.fz", op)
        cases = {
            "run": [sys.executable, "-m", "fuzzydsl", "run", str(MODEL), "--scenarios",
                    str(scen), "--plot", str(Path(tmp) / "run.png"), "--backend",
                    args.backend],
            "tune": [sys.executable, "-m", "fuzzydsl", "tune", str(MODEL), "--generations",
                     "0", "--backend", args.backend],
            "tune-timeouts": [sys.executable, "-m", "fuzzydsl", "tune", str(MODEL),
                              "--scenarios", str(few), "--generations", "0", "--population",
                              "2", "--backend", args.backend],
            "table-min": [sys.executable, "-c", EVALUATE, str(Path(tmp) / "table_min.fz")],
            "table-product": [sys.executable, "-c", EVALUATE,
                              str(Path(tmp) / "table_product.fz")],
        }
        for name, argv in cases.items():
            if args.only and name != args.only:
                continue
            mb, seconds, status = peak_mb(argv)
            what = {"run": f"run --plot, {args.robots} timed-out robots",
                    "tune": "tune --generations 0 (paper scenarios)",
                    "tune-timeouts": f"tune --generations 0, {args.tune_robots} timed out",
                    "table-min": "316 x 316 table, and min, 1000 samples",
                    "table-product": "316 x 316 table, and product, 1000 samples"}[name]
            print(f"{what:<42} backend {args.backend:<6} peak RSS {mb:8.0f} MB  "
                  f"{seconds:6.1f} s  exit {status}")


if __name__ == "__main__":
    main()
