"""`fuzzydsl run MODEL --plant MODULE:NAME --scenarios FILE`: the model in closed loop with
a user's plant (docs/plants.md), one batch; a table or JSON of each episode's outcome."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .. import api
from ..files.outputs import Wanted, model_reads, plan_outputs
from ..sim.plant import Plant, PlantRun
from ..sim.plant_runner import check_ports, run_on_plant
from .main import ExitCode, json_text
from .tune_plant import episodes_for


def _outcome(plant: Plant, run: PlantRun, k: int) -> str:
    if run.failed[0, k]:
        return "failed"
    if run.done[0, k]:
        return "ok"
    return "missed"


def episode_rows(plant: Plant, run: PlantRun) -> list[dict[str, Any]]:
    """One record per scenario: its cost, outcome (ok, failed, missed) and stop time."""
    return [{"name": name, "cost": float(run.cost[0, k]), "outcome": _outcome(plant, run, k),
             "time": float(run.steps[0, k] * run.dt)} for k, name in enumerate(run.names)]


def run_with_plant(args: argparse.Namespace, model: api.LoadedModel,
                   compiled: api.CompiledModel, plant: Plant) -> int:
    """Simulate every scenario of --scenarios with `plant`; print and plot."""
    check_ports(compiled, plant)
    episodes = episodes_for(args, plant)
    if args.plot:
        plan_outputs([Wanted("--plot", args.plot)],
                     {**model_reads(model.ir.files, model.path),
                      args.scenarios: "the scenario file"}, args.force)
    run = run_on_plant(compiled, plant, episodes, dt=args.dt, t_max=args.t_max,
                       record=bool(args.plot))
    rows = episode_rows(plant, run)
    if args.json:
        print(json_text({"model": model.path, "plant": plant.name, "dt": run.dt,
                         "t_max": run.t_max, "scenarios": rows}))
    else:
        head = f"{'scenario':<16} {'cost':>12} {'outcome':>8} {'time s':>8}"
        print("\n".join([head, "-" * len(head)] + [
            f"{r['name']:<16} {r['cost']:>12.6g} {r['outcome']:>8} {r['time']:>8.2f}"
            for r in rows]))
    if args.plot:
        from ..sim.plant_plot import plot_traces

        plot_traces(args.plot, [run], [Path(args.model).stem],
                    title=f"{Path(args.model).name} with plant {plant.name}")
        print(f"wrote {args.plot}", file=sys.stderr)
    return ExitCode.OK
