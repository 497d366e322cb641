"""`fuzzydsl eval` from CSV to CSV on 10^6 rows of the target controller, and its parts.

    python bench/bench_eval.py [--rows 1000000] [--repeat 3]

Writes a seeded data file (d, phi and a text column) in a temporary folder, then times
in turns, in one process each:
- the whole command, `python -m fuzzydsl eval models/target_flc.fz data.csv -o out.csv`
  (start-up, model loading and compilation included), wall and CPU seconds (the CPU
  figure is the one to read on a loaded machine);
- the evaluation alone: the same rows as arrays through `CompiledModel.evaluate`;
- reading alone: `DataReader.chunks()` over the file, with no evaluation.
The goal (issue: tune and evaluate any system) is the whole command under 5 s with the
evaluation a small part of it. Figures are min / median / max of the repeats.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import fuzzydsl
from fuzzydsl.data.csv_table import DataReader

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "target_flc.fz"


def write_data(path: Path, rows: int) -> None:
    rng = np.random.default_rng(1)
    d = rng.uniform(0, 700, rows).tolist()
    phi = rng.uniform(-1.6, 1.6, rows).tolist()
    with path.open("w") as fh:
        fh.write("d,phi,note\n")
        fh.writelines(f"{a!r},{b!r},row{i}\n" for i, (a, b) in enumerate(zip(d, phi,
                                                                           strict=True)))


def time_command(data: Path, out: Path) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of the whole command in a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fuzzydsl", "eval", str(MODEL), str(data),
                    "-o", str(out), "--force"], check=True, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def time_evaluation(compiled: fuzzydsl.CompiledModel, x: np.ndarray) -> float:
    t = time.perf_counter()
    compiled.evaluate(d=x[:, 0], phi=x[:, 1])
    return time.perf_counter() - t


def time_reading(data: Path) -> float:
    t = time.perf_counter()
    with DataReader.open(str(data), ["d", "phi"]) as reader:
        for _chunk in reader.chunks():
            pass
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    compiled = fuzzydsl.compile(fuzzydsl.load(MODEL))
    with tempfile.TemporaryDirectory() as tmp:
        data, out = Path(tmp) / "data.csv", Path(tmp) / "out.csv"
        write_data(data, args.rows)
        with DataReader.open(str(data), ["d", "phi"]) as reader:
            x = np.concatenate([c.columns for c in reader.chunks()])
        figures: dict[str, list[float]] = {"command": [], "command CPU": [],
                                           "evaluation": [], "reading": []}
        for _ in range(args.repeat):  # in turns, so that load on the machine hits all alike
            wall, cpu = time_command(data, out)
            figures["command"].append(wall)
            figures["command CPU"].append(cpu)
            figures["evaluation"].append(time_evaluation(compiled, x))
            figures["reading"].append(time_reading(data))
        size = data.stat().st_size / 1e6
    print(f"{args.rows} rows, {size:.1f} MB of CSV, {args.repeat} repeats (s: min / median / max)")
    for name, values in figures.items():
        print(f"  {name:<12} {min(values):6.2f} / {statistics.median(values):6.2f} / "
              f"{max(values):6.2f}")


if __name__ == "__main__":
    main()
