"""The generated C (`compile --emit c`, at -O2) beside the numba backend, and its footprint.

Run by hand: `python bench/bench_c.py [--repeats N]`. Needs a C compiler (`cc`, or $CC)
and, for the numba column, the [fast] extra. Prints, for the target controller
(models/target_flc.fz) and the hierarchy (models/khepera_hierarchy.fz), double and float:

1. single-sample latency: ns per call, C called from a C loop over 1024 prepared samples
   (no FFI), numba's kernel called from Python on one sample (its call overhead included);
2. batch throughput: M samples per CPU-second, C as the same loop, numba's kernel on one
   batch (one thread), so both run on one core;
3. the object code of NAME.c (`size`: text, data, bss) and the worst-case stack, the
   largest sum of frames along a call chain from NAME_eval, from gcc's
   `-fstack-usage -fcallgraph-info=su` (libm's exp and pow not included).

Times are CPU seconds (time.process_time, CLOCK_PROCESS_CPUTIME_ID), best of --repeats,
so a shared machine's load moves them little; read the ratios.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import fuzzydsl
from fuzzydsl.backends.emit_c import DOUBLE, FLOAT, Precision, emit_c
from fuzzydsl.backends.systems import GraphPlan

ROOT = Path(__file__).resolve().parents[1]
MODELS = (("target controller", ROOT / "models" / "target_flc.fz", "target"),
          ("hierarchy", ROOT / "models" / "khepera_hierarchy.fz", "khepera"))
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
SAMPLES = 1024
HARNESS = """
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{name}.h"
#include "samples.h"

int main(int argc, char **argv)
{{
    long calls = argc > 1 ? atol(argv[1]) : 1000000L, i;
    {real} out[{prefix}_N_OUT];
    double sum = 0.0;
    struct timespec a, b;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &a);
    for (i = 0; i < calls; ++i) {{
        {name}_eval(SAMPLES[i & {mask}], out);
        sum += out[0];
    }}
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &b);
    printf("%.9f %.17g\\n", (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec),
           sum);
    return 0;
}}
"""


def best(fn: Callable[[], object], repeats: int) -> float:
    """The fewest CPU seconds of `repeats` calls."""
    out = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        out = min(out, time.process_time() - t0)
    return out


def samples(model: fuzzydsl.CompiledModel, target: object, n: int) -> np.ndarray:
    """(n, N_IN) inputs drawn inside the universes, in the header's order."""
    rng = np.random.default_rng(0)
    ir = model.model.ir
    ports = (ir.systems[target.name].inputs if isinstance(target, GraphPlan)  # type: ignore[attr-defined]
             else ir.controllers[target.name].inputs)  # type: ignore[attr-defined]
    cols = []
    for p in ports:
        v = ir.variables[p.var]
        count = getattr(p, "count", None)
        width = 1 if count is None else count[1] - count[0] + 1
        cols.append(rng.uniform(v.lo.value, v.hi.value, (n, width)))
    return np.concatenate(cols, axis=1)


def stack_depth(ci: Path, entry: str) -> int:
    """Bytes of the deepest chain of frames from `entry` in gcc's VCG call graph."""
    text = ci.read_text()
    own = {m.group(1): int(m.group(2)) for m in re.finditer(
        r'node: \{ title: "([^"]+)" label: "[^"]*?\\n(\d+) bytes', text)}
    calls: dict[str, list[str]] = {}
    for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
        calls.setdefault(m.group(1), []).append(m.group(2))

    def depth(f: str, seen: frozenset[str]) -> int:
        below = [depth(g, seen | {f}) for g in calls.get(f, []) if g not in seen]
        return own.get(f, 0) + max(below, default=0)

    return depth(entry, frozenset())


def c_figures(cc: str, folder: Path, model: fuzzydsl.CompiledModel, target: object,
              prec: Precision, repeats: int) -> dict[str, float]:
    lm = model.model
    src = emit_c(lm.ir, str(lm.path), target, lm.slots.names,  # type: ignore[arg-type]
                 [s.value for s in lm.slots.slots], precision=prec)
    work = folder / f"{src.name}_{prec.type}"
    work.mkdir()
    (work / f"{src.name}.h").write_text(src.header)
    (work / f"{src.name}.c").write_text(src.source)
    x = samples(model, target, SAMPLES)
    rows = ",\n".join("{" + ", ".join(prec.lit(v) for v in row) + "}" for row in x)
    (work / "samples.h").write_text(
        f"static const {prec.type} SAMPLES[{SAMPLES}][{x.shape[1]}] = {{\n{rows}}};\n")
    (work / "harness.c").write_text(HARNESS.format(name=src.name, prefix=src.name.upper(),
                                                   real=prec.type, mask=SAMPLES - 1))
    subprocess.run([cc, *CFLAGS, "-c", "-fstack-usage", "-fcallgraph-info=su",
                    f"{src.name}.c", "-o", f"{src.name}.o"], cwd=work, check=True)
    subprocess.run([cc, "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", "harness.c",
                    f"{src.name}.o", "-lm", "-o", "harness"], cwd=work, check=True)
    size = subprocess.run(["size", f"{src.name}.o"], cwd=work, check=True,
                          capture_output=True, text=True).stdout.splitlines()[1].split()
    calls = 200_000
    secs = min(float(subprocess.run([str(work / "harness"), str(calls)], check=True,
                                    capture_output=True, text=True).stdout.split()[0])
               for _ in range(repeats))
    ci = next(work.glob("*.ci"))
    return {"ns": secs / calls * 1e9, "rate": calls / secs / 1e6, "text": int(size[0]),
            "data": int(size[1]), "bss": int(size[2]),
            "stack": stack_depth(ci, f"{src.name}_eval")}


def numba_figures(model: fuzzydsl.CompiledModel, target: object, repeats: int
                  ) -> dict[str, float] | None:
    try:
        import numba

        from fuzzydsl.backends.numba import compile_controller_kernel, compile_graph_kernel
    except ImportError:
        return None
    numba.set_num_threads(1)
    n = 100_000
    x = samples(model, target, n)
    if isinstance(target, GraphPlan):
        gk = compile_graph_kernel(target)
        names, at = [], 0
        args: list[dict[str, np.ndarray]] = [{}, {}]
        for spec in target.inputs:
            width = 1 if spec.lo is None else spec.width
            for k, rows in enumerate((x[:1], x)):
                col = rows[:, at:at + width]
                args[k][spec.name] = col[:, 0] if spec.lo is None else col
            names.append(spec.name)
            at += width
        one, many = (lambda: gk(**args[0])), (lambda: gk(**args[1]))
    else:
        kernel = compile_controller_kernel(target)  # type: ignore[arg-type]
        x1 = np.ascontiguousarray(x[:1])
        one, many = (lambda: kernel(x1)), (lambda: kernel(x))
    many()
    single = min(best(lambda: [one() for _ in range(1000)], repeats) / 1000, 1.0)
    batch = best(many, repeats)
    return {"ns": single * 1e9, "rate": n / batch / 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    cc = next((c for c in (os.environ.get("CC"), "cc", "gcc", "clang") if c and shutil.which(c)),
              None)
    if cc is None:
        sys.exit("bench_c: no C compiler (cc, gcc or clang) on PATH")
    print(f"compiler: {cc} {' '.join(CFLAGS)}; CPU time, best of {args.repeats}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, path, _name in MODELS:
            model = fuzzydsl.compile(fuzzydsl.load(path))
            main_ = model.main_evaluator()
            target = main_ if isinstance(main_, GraphPlan) else main_.plan
            nb = numba_figures(model, target, args.repeats)
            print(f"\n{label} ({path.relative_to(ROOT)}):")
            print(f"  {'backend':<10} {'latency ns':>11} {'M samples/s':>12} {'text B':>8} "
                  f"{'data B':>7} {'bss B':>6} {'stack B':>8}")
            if nb is not None:
                print(f"  {'numba 1T':<10} {nb['ns']:>11.0f} {nb['rate']:>12.2f}")
            for prec in (DOUBLE, FLOAT):
                c = c_figures(cc, Path(tmp), model, target, prec, args.repeats)
                print(f"  {'C ' + prec.type:<10} {c['ns']:>11.0f} {c['rate']:>12.2f} "
                      f"{c['text']:>8} {c['data']:>7} {c['bss']:>6} {c['stack']:>8}")


if __name__ == "__main__":
    main()
