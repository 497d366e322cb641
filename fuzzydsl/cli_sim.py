"""`fuzzydsl run`: simulate a model in closed loop on scenarios; print, save and plot."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from . import api
from .cli import ExitCode, command, load_or_exit
from .diagnostics import Diagnostic, FuzzyDslError, Severity
from .outputs import Wanted, model_reads, plan_outputs
from .progress import Progress
from .scenarios import ScenarioSet, load_scenarios
from .sim.closed_loop import SimResult


def default_scenarios(model_path: str) -> Path:
    """The bundled paper scenarios beside the model (models/scenarios/paper.yaml)."""
    return Path(model_path).resolve().parent / "scenarios" / "paper.yaml"


def scenarios_for(model_path: str, given: str | None) -> tuple[ScenarioSet, str]:
    """The scenario set a command runs on, and the file it came from."""
    path = Path(given) if given else default_scenarios(model_path)
    if not given and not path.exists():
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "scenario-io", f"no --scenarios given and no bundled scenarios "
            f"at '{path}'", None)])
    return load_scenarios(path), str(path)


def result_rows(scenarios: ScenarioSet, res: SimResult, variant: int = 0) -> list[dict[str, Any]]:
    """One record per scenario, as `run --json` prints them."""
    rows = []
    for k, sc in enumerate(scenarios.scenarios):
        rows.append({
            "name": sc.name,
            "reached": bool(res.reached[variant, k]),
            "collided": bool(res.collided[variant, k]),
            "timed_out": bool(res.timed_out[variant, k]),
            "J": float(res.J[variant, k]),
            "time": float(res.time[variant, k]),
            "min_clearance": (float(res.min_clearance[variant, k])
                              if res.min_clearance[variant, k] != float("inf") else None),
            "paper_J_before": sc.paper.J_before if sc.paper else None,
            "paper_J_after": sc.paper.J_after if sc.paper else None,
        })
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The human table of `run`."""
    head = (f"{'scenario':<16} {'reached':>7} {'collided':>8} {'J (mm)':>9} {'time (s)':>8} "
            f"{'clear (mm)':>10} {'paper J':>8}")
    lines = [head, "-" * len(head)]
    for r in rows:
        clear = "-" if r["min_clearance"] is None else f"{r['min_clearance']:.1f}"
        paper = "-" if r["paper_J_before"] is None else f"{r['paper_J_before']:.2f}"
        lines.append(f"{r['name']:<16} {'yes' if r['reached'] else 'no':>7} "
                     f"{'yes' if r['collided'] else 'no':>8} {r['J']:>9.2f} {r['time']:>8.2f} "
                     f"{clear:>10} {paper:>8}")
    ok = sum(r["reached"] and not r["collided"] for r in rows)
    lines.append(f"{ok}/{len(rows)} reached their target without collision")
    return "\n".join(lines)


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--scenarios", help="a YAML scenario file (default: the bundled paper "
                   "scenarios, scenarios/paper.yaml beside the model)")
    p.add_argument("--plot", help="draw the trajectories into this .png or .svg")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--dt", type=float, help="integration step in seconds")
    p.add_argument("--t-max", type=float, help="timeout per robot in seconds")
    p.add_argument("--backend", choices=["numpy", "numba", "auto"], default="auto",
                   help="evaluator backend; auto: numba when installed (pip install .[fast])")


def simulate_model(compiled: api.CompiledModel, scenarios: ScenarioSet, *,
                   dt: float | None, t_max: float | None, backend: str = "numpy",
                   slots: Any = None, record: bool = True, label: str = "simulating"
                   ) -> SimResult:
    """Run the scenarios with a progress bar, on the chosen backend."""
    from .backend import closed_loop_for

    simulate = closed_loop_for(backend)
    with Progress(0, label) as bar:
        def tick(step: int, total: int) -> None:
            bar.total = total
            if step % 50 == 0 or step == total:
                bar.update(step)

        return simulate(compiled, scenarios, slots=slots, dt=dt, t_max=t_max, record=record,
                        progress=tick)


@command("run", _options)
def cmd_run(args: argparse.Namespace) -> int:
    """Simulate the model in closed loop on every scenario, in one batch."""
    model = load_or_exit(args.model)
    compiled = api.compile(model)
    scenarios, source = scenarios_for(args.model, args.scenarios)
    if args.plot:
        plan_outputs([Wanted("--plot", args.plot)],
                     {**model_reads(model.ir.files, model.path), source: "the scenario file"},
                     args.force)
    res = simulate_model(compiled, scenarios, dt=args.dt, t_max=args.t_max,
                         backend=args.backend, record=bool(args.plot))
    rows = result_rows(scenarios, res)
    if args.json:
        print(json.dumps({"model": model.path, "dt": res.dt, "t_max": res.t_max,
                          "scenarios": rows}, indent=2))
    else:
        print(format_table(rows))
    if args.plot:
        from .sim.plot import plot_trajectories

        plot_trajectories(args.plot, scenarios, [res], [Path(args.model).stem],
                          title=f"{Path(args.model).name}")
        print(f"wrote {args.plot}", file=sys.stderr)
    return ExitCode.OK
