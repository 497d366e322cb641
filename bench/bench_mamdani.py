"""Mamdani evaluations per second: fuzzydsl beside pyfuzzylite on the same model (issue 7).

    python bench/bench_mamdani.py [--n 100000] [--repeat 3] [--backend numba] [MODEL.fz ...]

Each model is exported to FLL; pyfuzzylite evaluates it with one vectorised
`engine.process()` (tests/peer/fll_eval.py --bench, the peer venv of .ci/peer-env.sh)
and fuzzydsl with `evaluate_array`, on N uniform samples, best of `repeat`, in the same
run, so the ratio is what to read (the machine is shared and noisy): the two are timed in
alternating rounds (`--rounds`) and each side's best is kept, so a burst of load from
other work hits both. The two results are also compared, so a fast wrong answer cannot
pass unnoticed.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from peer_support import peer_python, run_peer, run_peer_bench  # noqa: E402

import fuzzydsl  # noqa: E402
from fuzzydsl.formats import export_model  # noqa: E402

MODELS = [ROOT / "bench" / "models" / "bench_mamdani.fz", ROOT / "bench" / "models" / "mamdani.fz"]


def ours_per_second(ctrl: fuzzydsl.CompiledController, x: np.ndarray, repeat: int,
                    backend: str) -> float:
    """Best-of-`repeat` evaluations per second of our evaluator on x (N, n_in)."""
    ctrl.evaluate_array(x[:100], backend=backend)  # warm caches, compile a kernel
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        ctrl.evaluate_array(x, backend=backend)
        times.append(time.perf_counter() - start)
    return x.shape[0] / min(times)


def bench(path: Path, n: int, repeat: int, rounds: int, backend: str) -> dict[str, object]:
    model = fuzzydsl.load(path)
    ctrl = fuzzydsl.compile(model).controller()
    plan = ctrl.plan
    rng = np.random.default_rng(0)
    x = rng.uniform(plan.input_lo, plan.input_hi, (n, len(plan.inputs)))
    row: dict[str, object] = {"model": path.name, "n": n, "backend": backend}
    if peer_python() is None:
        row["ours_evals_per_s"] = ours_per_second(ctrl, x, repeat, backend)
        row["peer"] = "absent: run .ci/peer-env.sh"
        return row
    ours, peers = [], []
    with tempfile.TemporaryDirectory() as tmp:
        fll = Path(tmp) / "model.fll"
        fll.write_text(export_model(model, "fll"))
        for _ in range(rounds):
            ours.append(ours_per_second(ctrl, x, repeat, backend))
            peers.append(float(run_peer_bench(fll, n, seed=0, repeat=repeat)["evals_per_s"]))
        check = {name: x[:2000, j] for j, name in enumerate(plan.inputs)}
        theirs = run_peer(fll, check)
    mine = ctrl.evaluate(backend=backend, **check)
    row["ours_evals_per_s"] = max(ours)
    row["peer_evals_per_s"] = max(peers)
    row["ratio"] = max(ours) / max(peers)
    row["ratio_per_round"] = [a / b for a, b in zip(ours, peers, strict=True)]
    row["max_abs_diff_2000"] = max(float(np.max(np.abs(mine[k] - theirs[k]))) for k in mine)
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", type=Path, default=MODELS)
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--backend", default="numpy", choices=["numpy", "numba"])
    args = parser.parse_args()
    for path in args.models:
        print(json.dumps(bench(path, args.n, args.repeat, args.rounds, args.backend)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
