"""The emitted NumPy-source Python of a model against the same model emitted by another tree.

    python bench/bench_emit_python.py BASE_TREE [--model models/target_flc.fz] [--n 100000]
        [--pairs 7] [--function target]

Each tree (this one and BASE_TREE, e.g. an older checkout from `git archive`) writes the
model with `fuzzydsl compile --emit python`, in its own process; both modules are then
timed in this process, alternately, one call of each per pair on the same inputs, so a
shared machine slows both alike. Prints each side's median CPU seconds and the ratio (this
tree over BASE_TREE: above 1 is slower), and checks that both give the same outputs.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent.parent


def emitted(tree: Path, model: Path, out: Path) -> ModuleType:
    """The module `tree`'s fuzzydsl emits for `model`, imported from `out`."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run([sys.executable, "-m", "fuzzydsl", "compile", str(model), "--emit",
                    "python", str(out)], cwd=tree, env=env, check=True, capture_output=True)
    spec = importlib.util.spec_from_file_location(out.stem, out)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _own_slots(model: Path) -> np.ndarray:
    """The model's own slot values (this tree's loader)."""
    sys.path.insert(0, str(HERE))
    import fuzzydsl

    return np.asarray(fuzzydsl.load(model).slots.values, dtype=np.float64)


def seconds(fn: Callable[..., Any], args: list[np.ndarray], kw: dict[str, Any]) -> float:
    t0 = time.process_time()  # CPU time, as bench/README.md says: waiting for a core is no cost
    fn(*args, **kw)
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("base", type=Path, help="the other tree (its fuzzydsl/ is imported)")
    ap.add_argument("--model", type=Path, default=Path("models/target_flc.fz"))
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--pairs", type=int, default=7)
    ap.add_argument("--function", default="target", help="the emitted controller's name")
    ap.add_argument("--slots", action="store_true",
                    help="per-sample slot values (N, S) near the model's own, as a GA gives")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        ours = emitted(HERE, HERE / args.model, Path(tmp) / "emitted_ours.py")
        base = emitted(args.base.resolve(), args.base.resolve() / args.model,
                       Path(tmp) / "emitted_base.py")
    f_ours, f_base = getattr(ours, args.function), getattr(base, args.function)
    rng = np.random.default_rng(0)
    x = [rng.uniform(-50.0, 750.0, args.n), rng.uniform(-1.7, 1.7, args.n)]
    kw: dict[str, Any] = {}
    if args.slots:
        own = _own_slots(HERE / args.model)
        kw["slots"] = own + rng.uniform(-5.0, 5.0, (args.n, own.size))
    a, b = f_ours(*x, **kw), f_base(*x, **kw)
    for out in a:
        np.testing.assert_allclose(a[out], b[out], rtol=1e-12, atol=1e-12)
    t_ours: list[float] = []
    t_base: list[float] = []
    for i in range(args.pairs):  # alternate which side goes first
        if i % 2:
            t_base.append(seconds(f_base, x, kw))
            t_ours.append(seconds(f_ours, x, kw))
        else:
            t_ours.append(seconds(f_ours, x, kw))
            t_base.append(seconds(f_base, x, kw))
    m_ours, m_base = statistics.median(t_ours), statistics.median(t_base)
    what = ", per-sample slots" if args.slots else ""
    print(f"{args.model} at N={args.n}{what}, median of {args.pairs} alternating pairs:")
    print(f"  this tree {m_ours * 1e3:9.2f} ms   base {m_base * 1e3:9.2f} ms   "
          f"ratio {m_ours / m_base:.3f}")


if __name__ == "__main__":
    main()
