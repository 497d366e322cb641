"""The numba backend beside the NumPy one, in the same run (ratios are what to read).

Run by hand: `python bench/bench_numba.py [--quick | --check]`. Prints, for each backend:

1. the target controller (models/target_flc.fz) at N = 1e5 and 1e6 samples (goal: >= 30 M
   evaluations/s on numba), with shared slots and with per-sample slots (a population);
2. the hierarchy system (models/khepera_hierarchy.fz) at N = 1e4 samples;
3. the closed loop at a batch of 70 robots (10 slot variants x the 7 paper scenarios, 2 s of
   simulated time: nobody stops early), in robot-steps per second (goal: >= 600 000);
4. compile time: a fresh process with an empty kernel cache, then a second one with it;
5. one GA generation (population 10 on the 7 paper scenarios, every robot until it stops).
The machine is shared: every figure is the best of `--repeats` runs.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import fuzzydsl
from fuzzydsl.backends.evaluate import evaluate_plan
from fuzzydsl.sim.runner import run_scenarios
from fuzzydsl.sim.scenarios import load_scenarios

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "models" / "target_flc.fz"
HIERARCHY = ROOT / "models" / "khepera_hierarchy.fz"
PAPER = ROOT / "models" / "scenarios" / "paper.yaml"


def best_seconds(fn: Callable[[], object], repeats: int,
                 clock: Callable[[], float] = time.perf_counter) -> float:
    """The fastest of `repeats` calls, in seconds of `clock` (wall time by default)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def controller_rates(repeats: int, sizes: tuple[int, ...]) -> None:
    """Target controller evaluations per second, NumPy beside numba."""
    from fuzzydsl.backends.numba import compile_controller_kernel

    plan = fuzzydsl.compile(fuzzydsl.load(TARGET)).controllers["target"].plan
    kernel = compile_controller_kernel(plan)
    rng = np.random.default_rng(0)
    print("\n[1] target controller, M evaluations/s (best of", repeats, ")")
    import numba

    k = numba.get_num_threads()
    print("  (cpu: rates per CPU-second, one thread, robust to a shared machine's load)")
    print(f"{'N':>9} {'slots':>8} {'numpy':>8} {'numba 1T':>9} {f'numba {k}T':>9} {'ratio':>6}"
          f" {'numpy cpu':>10} {'numba cpu':>10} {'ratio':>6}")
    for n in sizes:
        x = np.column_stack([rng.uniform(0, 700, n), rng.uniform(-1.6, 1.6, n)])
        per = rng.uniform(0, 120, (n, plan.n_slots))
        for label, s in (("model", None), ("per-row", per)):
            kernel(x[:10], None if s is None else s[:10])  # compiled before timing
            t_np = best_seconds(lambda s=s, x=x: evaluate_plan(plan, x, s), repeats)
            t_nb = best_seconds(lambda s=s, x=x: kernel(x, s), repeats)
            numba.set_num_threads(1)
            t_1 = best_seconds(lambda s=s, x=x: kernel(x, s), repeats)
            c_1 = best_seconds(lambda s=s, x=x: kernel(x, s), repeats, time.process_time)
            numba.set_num_threads(k)
            c_np = best_seconds(lambda s=s, x=x: evaluate_plan(plan, x, s), repeats,
                                time.process_time)
            print(f"{n:>9} {label:>8} {n / t_np / 1e6:>8.2f} {n / t_1 / 1e6:>9.2f} "
                  f"{n / t_nb / 1e6:>9.2f} {t_np / t_nb:>6.1f} {n / c_np / 1e6:>10.2f} "
                  f"{n / c_1 / 1e6:>10.2f} {c_np / c_1:>6.1f}")


def graph_rates(repeats: int) -> None:
    """Hierarchy system evaluations per second, NumPy beside numba."""
    from fuzzydsl.backends.numba import compile_graph_kernel

    graph = fuzzydsl.compile(fuzzydsl.load(HIERARCHY)).systems["khepera"]
    gk = compile_graph_kernel(graph)
    rng = np.random.default_rng(1)
    n = 10_000
    inputs = {"d_t": rng.uniform(0, 700, n), "phi_t": rng.uniform(-3, 3, n),
              "d_o": rng.uniform(0, 150, (n, 8)), "phi_o": rng.uniform(-3, 3, (n, 8))}
    gk(**inputs)
    t_np = best_seconds(lambda: graph.evaluate(**inputs), repeats)
    t_nb = best_seconds(lambda: gk(**inputs), repeats)
    print(f"\n[2] hierarchy system, N = {n}: k evaluations/s")
    print(f"  numpy {n / t_np / 1e3:>9.1f}   numba {n / t_nb / 1e3:>9.1f}   "
          f"ratio {t_np / t_nb:.1f}")


def closed_loop_rates(repeats: int) -> None:
    """Robot-steps per second at a batch of 70, NumPy beside numba (1 and all threads)."""
    import numba

    from fuzzydsl.sim.numba_closed_loop import run_scenarios_numba

    compiled = fuzzydsl.compile(fuzzydsl.load(HIERARCHY))
    scen = load_scenarios(PAPER)
    rng = np.random.default_rng(2)
    base = compiled.slots.values
    rows = np.clip(base + rng.normal(0, 2.0, (10, base.size)), compiled.slots.lower,
                   compiled.slots.upper)
    dt, t_max = 0.01, 2.0
    steps = 70 * round(t_max / dt)
    run_scenarios_numba(compiled, scen, slots=rows, dt=dt, t_max=t_max, record=False)
    t_np = best_seconds(lambda: run_scenarios(compiled, scen, slots=rows, dt=dt, t_max=t_max,
                                              record=False), max(1, repeats // 2))
    all_threads = numba.get_num_threads()
    t_nb = best_seconds(lambda: run_scenarios_numba(compiled, scen, slots=rows, dt=dt,
                                                    t_max=t_max, record=False), repeats)
    numba.set_num_threads(1)
    t_1 = best_seconds(lambda: run_scenarios_numba(compiled, scen, slots=rows, dt=dt,
                                                   t_max=t_max, record=False), repeats)
    c_1 = best_seconds(lambda: run_scenarios_numba(compiled, scen, slots=rows, dt=dt,
                                                   t_max=t_max, record=False), repeats,
                       time.process_time)
    numba.set_num_threads(all_threads)
    c_np = best_seconds(lambda: run_scenarios(compiled, scen, slots=rows, dt=dt, t_max=t_max,
                                              record=False), 1, time.process_time)
    print("\n[3] closed loop, hierarchy, batch 70 (10 variants x 7 paper scenarios), "
          f"{steps} robot-steps: robot-steps/s")
    print(f"  numpy {steps / t_np:>10.0f}   numba 1 thread {steps / t_1:>10.0f}   "
          f"numba {all_threads} threads {steps / t_nb:>10.0f}   ratio {t_np / t_nb:.1f}")
    print(f"  per CPU-second: numpy {steps / c_np:>10.0f}   numba 1 thread {steps / c_1:>10.0f}"
          f"   ratio {c_np / c_1:.1f}")


def generation_times(repeats: int) -> None:
    """One GA generation: 10 slot variants on the 7 paper scenarios, run until all stop."""
    from fuzzydsl.sim.numba_closed_loop import run_scenarios_numba

    compiled = fuzzydsl.compile(fuzzydsl.load(HIERARCHY))
    scen = load_scenarios(PAPER)
    rng = np.random.default_rng(3)
    base = compiled.slots.values
    rows = np.clip(base + rng.normal(0, 2.0, (10, base.size)), compiled.slots.lower,
                   compiled.slots.upper)
    res = run_scenarios_numba(compiled, scen, slots=rows, record=False)
    steps = round(float(res.time.sum()) / res.dt)
    t_np = best_seconds(lambda: run_scenarios(compiled, scen, slots=rows, record=False), 1)
    t_nb = best_seconds(lambda: run_scenarios_numba(compiled, scen, slots=rows, record=False),
                        repeats)
    print(f"\n[5] one GA generation (population 10 x 7 paper scenarios, until all stop; "
          f"{steps} robot-steps)")
    print(f"  numpy {t_np:>7.3f} s   numba {t_nb:>7.3f} s   -> 40 generations: "
          f"{40 * t_np:.1f} s vs {40 * t_nb:.1f} s")


COMPILE_SNIPPET = """
import time, sys
t0 = time.perf_counter()
import numpy as np, fuzzydsl
from fuzzydsl.sim.scenarios import load_scenarios
from fuzzydsl.backends.numba import compile_controller_kernel
from fuzzydsl.sim.numba_closed_loop import run_scenarios_numba
what = sys.argv[1]
if what == "controller":
    plan = fuzzydsl.compile(fuzzydsl.load(sys.argv[2])).controllers["target"].plan
    t1 = time.perf_counter()
    compile_controller_kernel(plan)(np.zeros((4, 2)))
else:
    c = fuzzydsl.compile(fuzzydsl.load(sys.argv[2]))
    sc = load_scenarios(sys.argv[3])
    t1 = time.perf_counter()
    run_scenarios_numba(c, sc, t_max=0.05, record=False)
print(f"{time.perf_counter() - t1:.2f}")
"""


def compile_times() -> None:
    """Seconds from a compiled plan to the first result: empty kernel cache, then warm."""
    print("\n[4] compile time (fresh process each): empty cache -> cached")
    jobs = (("target controller kernel", ["controller", str(TARGET)]),
            ("hierarchy closed loop", ["loop", str(HIERARCHY), str(PAPER)]))
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "FUZZYDSL_CACHE_DIR": cache}
        for label, argv in jobs:
            runs = [subprocess.run([sys.executable, "-c", COMPILE_SNIPPET, *argv], env=env,
                                   check=True, capture_output=True, text=True).stdout.strip()
                    for _ in range(2)]
            print(f"  {label:<26} first {runs[0]:>6} s   cached {runs[1]:>6} s")


def check_every_scenario() -> None:
    """The closed loop on every bundled scenario file, NumPy against numba: flags and J."""
    from fuzzydsl.sim.numba_closed_loop import run_scenarios_numba

    compiled = fuzzydsl.compile(fuzzydsl.load(HIERARCHY))
    print("\n[check] hierarchy, every scenario of models/scenarios/*.yaml")
    for path in sorted((ROOT / "models" / "scenarios").glob("*.yaml")):
        scen = load_scenarios(path)
        a = run_scenarios(compiled, scen, record=False)
        b = run_scenarios_numba(compiled, scen, record=False)
        flags = all(np.array_equal(getattr(a, f), getattr(b, f))
                    for f in ("reached", "collided", "timed_out"))
        rel = float(np.max(np.abs(a.J - b.J) / np.maximum(np.abs(a.J), 1e-300)))
        print(f"  {path.name:<18} {len(scen.scenarios):>3} scenarios  reached "
              f"{int(a.reached.sum()):>3}  collided {int(a.collided.sum()):>3}  flags equal "
              f"{flags}  time equal {np.array_equal(a.time, b.time)}  max rel J diff {rel:.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="smaller sizes, no compile timing")
    ap.add_argument("--check", action="store_true",
                    help="only compare the closed loops on every bundled scenario")
    args = ap.parse_args()
    if args.check:
        check_every_scenario()
        return
    print(f"cores: {os.cpu_count()}, numpy {np.__version__}")
    controller_rates(args.repeats, (100_000,) if args.quick else (100_000, 1_000_000))
    graph_rates(args.repeats)
    closed_loop_rates(args.repeats)
    generation_times(args.repeats)
    if not args.quick:
        compile_times()


if __name__ == "__main__":
    main()
