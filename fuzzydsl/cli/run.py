"""`fuzzydsl run`: simulate a model in closed loop on scenarios; print, save and plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .. import api
from ..files.outputs import Wanted, model_reads, plan_outputs
from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from ..sim.closed_loop import SimResult, step_and_horizon
from ..sim.scenarios import DEFAULT_DT, DEFAULT_T_MAX, ScenarioSet, load_scenarios
from ..sim.shortest_path import ratio, shortest_lengths
from .args import seconds
from .main import ExitCode, command, json_text, load_or_exit
from .progress import Progress
from .tune_plant import add_options as add_plant_option

BUNDLED_SCENARIOS = Path("scenarios") / "paper.yaml"
# A folder holding one of these is a project root: the search for bundled scenarios stops there.
ROOT_MARKERS = (".git", "pyproject.toml")


def scenario_search_folders(model_path: str) -> list[Path]:
    """The model's folder and its parents, up to the first project root (or the file system's).

    So a copy of a model in a subfolder (models/variants/tuned/) finds the scenarios its
    source found (models/scenarios/paper.yaml), and nothing above the project is looked at.
    """
    folders = []
    for folder in Path(model_path).resolve().parents:
        folders.append(folder)
        if any((folder / marker).exists() for marker in ROOT_MARKERS):
            break
    return folders


def default_scenarios(model_path: str) -> Path | None:
    """The nearest scenarios/paper.yaml in the model's folder or a parent (see above)."""
    for folder in scenario_search_folders(model_path):
        candidate = folder / BUNDLED_SCENARIOS
        if candidate.is_file():
            return candidate
    return None


def scenarios_for(model_path: str, given: str | None) -> tuple[ScenarioSet, str]:
    """The scenario set a command runs on, and the file it came from."""
    path = Path(given) if given else default_scenarios(model_path)
    if path is None:
        folders = scenario_search_folders(model_path)
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "scenario-io", f"no --scenarios given and no bundled "
            f"{BUNDLED_SCENARIOS.as_posix()} in '{folders[0]}' or a parent folder up to "
            f"'{folders[-1]}'", None)])
    return load_scenarios(path), str(path)


def require_main(compiled: api.CompiledModel) -> None:
    """Stop with a clear error when the model has no controller or system to simulate."""
    if compiled.main is None:
        path = compiled.model.path
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "no-main", f"{path} defines no controller or system to run",
            None, "run the model that imports this file, or add a controller or system "
            "to it")])


def result_rows(scenarios: ScenarioSet, res: SimResult, variant: int = 0) -> list[dict[str, Any]]:
    """One record per scenario, as `run --json` prints them.

    `J_shortest` is the robot's shortest collision-free path (None when there is none or the
    scenario has walls) and `J_ratio` = J / J_shortest, the yardstick of docs/simulation.md,
    for a run that reached its target without collision (None otherwise: a run cut short
    by a collision is not a short path).
    """
    rows = []
    shortest = shortest_lengths(scenarios.scenarios)
    for k, sc in enumerate(scenarios.scenarios):
        j = float(res.J[variant, k])
        ok = bool(res.reached[variant, k] and not res.collided[variant, k])
        rows.append({
            "name": sc.name,
            "reached": bool(res.reached[variant, k]),
            "collided": bool(res.collided[variant, k]),
            "timed_out": bool(res.timed_out[variant, k]),
            "J": j,
            "J_shortest": shortest[k],
            "J_ratio": ratio(j, shortest[k]) if ok else None,
            "time": float(res.time[variant, k]),
            "min_clearance": (float(res.min_clearance[variant, k])
                              if res.min_clearance[variant, k] != float("inf") else None),
            "paper_J_before": sc.paper.J_before if sc.paper else None,
            "paper_J_after": sc.paper.J_after if sc.paper else None,
        })
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The human table of `run`."""
    head = (f"{'scenario':<16} {'reached':>7} {'collided':>8} {'J (mm)':>9} {'shortest':>8} "
            f"{'J/short':>7} {'time (s)':>8} {'clear (mm)':>10} {'paper J':>8}")
    lines = [head, "-" * len(head)]
    for r in rows:
        clear = "-" if r["min_clearance"] is None else f"{r['min_clearance']:.1f}"
        paper = "-" if r["paper_J_before"] is None else f"{r['paper_J_before']:.2f}"
        short = "-" if r["J_shortest"] is None else f"{r['J_shortest']:.2f}"
        rel = "-" if r["J_ratio"] is None else f"{r['J_ratio']:.3f}"
        lines.append(f"{r['name']:<16} {'yes' if r['reached'] else 'no':>7} "
                     f"{'yes' if r['collided'] else 'no':>8} {r['J']:>9.2f} {short:>8} "
                     f"{rel:>7} {r['time']:>8.2f} {clear:>10} {paper:>8}")
    ok = sum(r["reached"] and not r["collided"] for r in rows)
    lines.append(f"{ok}/{len(rows)} reached their target without collision")
    return "\n".join(lines)


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--scenarios", help="a YAML scenario file (default: the bundled paper "
                   "scenarios: the nearest scenarios/paper.yaml in the model's folder or a "
                   "parent, up to the project root)")
    p.add_argument("--plot", help="draw the trajectories into this .png or .svg")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--dt", type=seconds, help="integration step in seconds (default: the "
                   f"scenario file's, else {DEFAULT_DT:g})")
    p.add_argument("--t-max", type=seconds, help="timeout per robot in seconds (default: the "
                   f"scenario file's, else {DEFAULT_T_MAX:g})")
    p.add_argument("--backend", choices=["numpy", "numba", "auto"], default="auto",
                   help="evaluator backend; auto: numba when installed (pip install '.[fast]') "
                   "and the simulation is long enough to repay compiling it")
    add_plant_option(p)


def resolve_backend(backend: str, scenarios: ScenarioSet, dt: float | None,
                    t_max: float | None, runs: int = 1) -> str:
    """The backend a simulation of `runs` batches of the scenarios uses, saying when it compiles.

    `auto` takes numba only when the robot-steps reach backend.AUTO_NUMBA_WORK: compiling
    the closed loop costs more than NumPy spends on a single `run` of the paper scenarios.
    """
    from ..backends.selection import choose

    _dt, _t_max, steps = step_and_horizon(scenarios, dt, t_max)
    chosen = choose(backend, runs * len(scenarios.scenarios) * steps)
    if chosen == "numba" and sys.stderr.isatty():  # beside the progress bar, which is TTY-only
        print("numba: compiling the model's kernels (10-20 s on its first run, cached after; "
              "--backend numpy skips this)", file=sys.stderr)
    return chosen


def simulate_model(compiled: api.CompiledModel, scenarios: ScenarioSet, *,
                   dt: float | None, t_max: float | None, backend: str = "numpy",
                   slots: Any = None, record: bool = True, label: str = "simulating"
                   ) -> SimResult:
    """Run the scenarios with a progress bar, on the chosen backend."""
    from ..sim.runner import closed_loop_for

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
    require_main(compiled)
    if args.plant:
        from ..sim.plant_loader import load_plant
        from .run_plant import run_with_plant

        return run_with_plant(args, model, compiled, load_plant(args.plant))
    scenarios, source = scenarios_for(args.model, args.scenarios)
    if args.plot:
        plan_outputs([Wanted("--plot", args.plot)],
                     {**model_reads(model.ir.files, model.path), source: "the scenario file"},
                     args.force)
    backend = resolve_backend(args.backend, scenarios, args.dt, args.t_max)
    res = simulate_model(compiled, scenarios, dt=args.dt, t_max=args.t_max,
                         backend=backend, record=bool(args.plot))
    rows = result_rows(scenarios, res)
    if args.json:
        print(json_text({"model": model.path, "dt": res.dt, "t_max": res.t_max,
                         "scenarios": rows}))
    else:
        print(format_table(rows))
    if args.plot:
        from ..sim.plot import plot_trajectories

        plot_trajectories(args.plot, scenarios, [res], [Path(args.model).stem],
                          title=f"{Path(args.model).name}")
        print(f"wrote {args.plot}", file=sys.stderr)
    return ExitCode.OK
