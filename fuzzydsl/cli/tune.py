"""`fuzzydsl tune`: the GA over the model's tunable slots, written back into the model text."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from .. import api
from ..files.outputs import PathLike, Wanted, model_reads, plan_outputs
from ..lang.constraints import slot_constraints
from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from ..lang.loader import display_path
from ..lang.wording import plural
from ..sim.closed_loop import SimResult
from ..sim.model_policy import interface_of, robot_for
from ..sim.plant import read_plant_scenarios
from ..sim.robot import KHEPERA_II
from ..sim.scenarios import DEFAULT_DT, DEFAULT_T_MAX, ScenarioSet
from ..tune.ga import GAResult, run_ga
from ..tune.genome import search_space
from ..tune.objectives import (
    DEFAULT_OBJECTIVE,
    TERMS,
    UNITS,
    Objective,
    cost_bound,
    match_targets,
    objective_cost,
    term_totals,
)
from ..tune.plot import paths_plot_name, plot_convergence
from ..tune.settings import GASettings, load_settings
from ..tune.splice import output_paths, same_file
from .args import count, fraction, seconds
from .main import ExitCode, command, json_text, load_or_exit
from .run import require_main, resolve_backend, scenarios_for
from .tune_data import add_options as add_data_options
from .tune_data import misplaced_options, tune_on_data
from .tune_plant import add_options as add_plant_options
from .tune_plant import episodes_for, plant_for, tune_with_plant
from .tune_search import run_search, say_written, write_back, write_report

F64 = NDArray[np.float64]


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--scenarios", help="YAML scenarios to tune on (default: the bundled "
                   "paper scenarios, found as for `run`)")
    p.add_argument("-o", "--output", help="write the tuned model here (imported files with "
                   "tuned slots are written beside it, keeping their relative paths)")
    p.add_argument("--in-place", action="store_true", help="write the tuned values into the "
                   "model's own files")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--ignore-expectations", action="store_true", help="write the tuned model "
                   "even where it breaks the model's `expect` statements (by default it is "
                   "checked as `fuzzydsl test` checks it, and not written then)")
    p.add_argument("--slots", nargs="+", metavar="PATTERN",
                   help="tune only slots whose names match these globs (e.g. 'VR[*')")
    p.add_argument("--settings", help="GA settings from a YAML file (options below win)")
    # Defaults stay None here so that a --settings file's values are not overridden; the help
    # shows the GASettings default and its description.
    for flag, parse, metavar in (
            ("--generations", count(0), "N"), ("--population", count(2), "N"),
            ("--seed", count(0), "N"), ("--crossover-rate", fraction(), "X"),
            ("--mutation-rate", fraction(), "X"), ("--mutation-scale", fraction(zero=False), "X"),
            ("--tournament-size", count(1), "N"), ("--elite", count(0), "N")):
        field = GASettings.model_fields[flag[2:].replace("-", "_")]
        p.add_argument(flag, type=parse, metavar=metavar, help=f"{field.description} "
                       f"(default: {field.default}, or the --settings file's)")
    p.add_argument("--method", choices=["ga", "cmaes", "anfis"], default="ga",
                   help="the search: the paper's GA (default) or CMA-ES (pip install "
                   "'.[cmaes]'), both taking --population, --generations and --seed; or, "
                   "with --data, anfis: least squares and Levenberg-Marquardt on Gaussian "
                   "memberships (deterministic; see docs/data.md)")
    p.add_argument("--init", choices=["random", "current"],
                   help="generation 0: all random, or seeded with the model's own values "
                   "(default: current)")
    p.add_argument("--objective", type=_objective_spec, action=_GivenOnce, metavar="TERM=W,...",
                   help="the cost's terms and weights, e.g. 'J=1,clearance=5' (terms: "
                   f"{', '.join(TERMS)}; unnamed terms weigh 0; default: the --settings "
                   "file's objective, else J=1); see docs/tutorial.md")
    p.add_argument("--clearance-margin", type=_millimetres, metavar="MM",
                   help="the distance below which the clearance term counts (default 20)")
    p.add_argument("--select-on", choices=["train", "validate"],
                   help="return the best individual on the training scenarios (default: "
                   "train) or, of each generation's best, the best on --validate")
    p.add_argument("--checkpoint", help="save the GA state here after every generation")
    p.add_argument("--resume", help="continue from a checkpoint")
    p.add_argument("--report", help="save the report as .md or .json")
    p.add_argument("--plot", help="draw convergence (FILE) and trajectories (FILE-paths.EXT)")
    p.add_argument("--dt", type=seconds, help="integration step in seconds (default: the "
                   f"scenario file's, else {DEFAULT_DT:g})")
    p.add_argument("--t-max", type=seconds, help="timeout per robot in seconds (default: the "
                   f"scenario file's, else {DEFAULT_T_MAX:g})")
    p.add_argument("--backend", choices=["numpy", "numba", "auto"], default="auto",
                   help="evaluator backend; auto: numba when installed (pip install '.[fast]') "
                   "and the GA is long enough to repay compiling it")
    add_plant_options(p)
    add_data_options(p)


class _GivenOnce(argparse.Action):
    """Store the value; a second use of the option is an error. A repeated --objective
    reads as adding terms, while argparse would keep the last list alone, in silence."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        if getattr(namespace, self.dest, None) is not None:
            raise argparse.ArgumentError(self, "given twice; list every term in one, e.g. "
                                         "--objective 'J=1,clearance=5'")
        setattr(namespace, self.dest, values)


def _objective_spec(text: str) -> dict[str, float]:
    """`--objective`'s TERM=WEIGHT list, checked for names and numbers."""
    from ..lang.diagnostics import did_you_mean

    weights: dict[str, float] = {}
    for item in filter(None, (i.strip() for i in text.split(","))):
        name, eq, value = item.partition("=")
        name = name.strip()
        if name not in TERMS:
            hint = did_you_mean(name, TERMS)
            raise argparse.ArgumentTypeError(
                f"unknown term '{name}' (terms: {', '.join(TERMS)})"
                + (f"; {hint}" if hint else ""))
        try:
            w = float(value) if eq else math.nan
        except ValueError:
            w = math.nan
        if not (math.isfinite(w) and w >= 0):
            raise argparse.ArgumentTypeError(f"'{item}': give TERM=WEIGHT, a finite weight >= 0")
        if name in weights:
            raise argparse.ArgumentTypeError(f"term '{name}' given twice")
        weights[name] = w
    if not any(w > 0 for w in weights.values()):
        raise argparse.ArgumentTypeError("no term with a weight above 0")
    return weights


def _millimetres(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text} is not a finite distance above 0")
    return v


def search_for(method: str) -> Callable[..., GAResult]:
    """The optimiser `--method` names, with `run_ga`'s signature."""
    if method == "cmaes":
        from ..tune.cmaes import cma_module, run_cmaes

        cma_module()
        return run_cmaes
    return run_ga


def settings_from(args: argparse.Namespace) -> GASettings:
    """Settings from --settings, then the command-line options on top."""
    base = load_settings(args.settings) if args.settings else GASettings()
    update: dict[str, Any] = {}
    for name in ("generations", "population", "seed", "crossover_rate", "mutation_rate",
                 "mutation_scale", "tournament_size", "elite"):
        value = getattr(args, name)
        if value is not None:
            update[name] = value
    if args.init is not None:
        update["seed_with_current"] = args.init == "current"
    objective = _objective_from(args, base.objective)
    if objective is not base.objective:
        update["objective"] = objective
    if not update:
        return base
    try:
        # `plant` is excluded from dumps (see GASettings): carried over by hand.
        return GASettings.model_validate({**base.model_dump(), "plant": base.plant, **update})
    except ValidationError as exc:
        # Our own words, one line per problem: never pydantic's dump with its errors URL.
        raise FuzzyDslError([Diagnostic(Severity.ERROR, "tune-settings",
                                        f"invalid GA settings: {_setting_problem(err)}", None)
                             for err in exc.errors()]) from None


def _objective_from(args: argparse.Namespace, base: Objective) -> Objective:
    """The --settings objective with --objective's weights and --clearance-margin on top;
    `base` itself when neither is given. A term's other parameters (the clearance margin,
    the match values) come from `base`, else their defaults."""
    weights: dict[str, float] | None = getattr(args, "objective", None)
    margin: float | None = getattr(args, "clearance_margin", None)
    if weights is None and margin is None:
        return base
    doc: dict[str, Any] = base.model_dump()
    if weights is not None:
        for t in ("J", "time", "smoothness"):
            doc[t] = weights.get(t, 0.0)
        for t in ("clearance", "match"):
            if weights.get(t, 0.0) > 0:
                doc[t] = {**(doc[t] or ({"paper": "after"} if t == "match" else {})),
                          "weight": weights[t]}
            else:
                doc[t] = None
    if margin is not None:
        if doc["clearance"] is None:
            raise FuzzyDslError([Diagnostic(Severity.ERROR, "tune-settings",
                                            "--clearance-margin needs the clearance term "
                                            "(--objective ...,clearance=W)", None)])
        doc["clearance"] = {**doc["clearance"], "margin": margin}
    try:
        return Objective.model_validate(doc)
    except ValidationError as exc:
        raise FuzzyDslError([Diagnostic(Severity.ERROR, "tune-settings",
                                        f"invalid objective: {_setting_problem(err)}", None)
                             for err in exc.errors()]) from None


def _setting_problem(err: Any) -> str:
    message = str(err.get("msg", "invalid value")).removeprefix("Value error, ")
    loc = err.get("loc", ())
    return f"--{str(loc[-1]).replace('_', '-')}: {message}" if loc else message


@dataclass
class TuneProblem:
    """The cost of a population: every individual on every scenario, in one batch."""

    compiled: api.CompiledModel
    scenarios: ScenarioSet
    base: F64
    indices: list[int]
    dt: float | None
    t_max: float | None
    backend: str
    j_bound: float
    evaluations: int = 0
    objective: Objective = DEFAULT_OBJECTIVE
    targets: F64 | None = None  # the J per scenario the match term compares with

    def match(self) -> F64:
        return (self.targets if self.targets is not None
                else np.full(len(self.scenarios.scenarios), np.nan))

    def full(self, population: F64) -> F64:
        rows = np.tile(self.base, (population.shape[0], 1))
        rows[:, self.indices] = population
        return rows

    def simulate(self, rows: F64, record: bool = False) -> SimResult:
        """All rows of slot values on every scenario, as one batch."""
        from ..sim.runner import closed_loop_for

        return closed_loop_for(self.backend)(self.compiled, self.scenarios, slots=rows,
                                             dt=self.dt, t_max=self.t_max, record=record)

    def cost(self, population: F64) -> F64:
        res = self.simulate(self.full(np.asarray(population, dtype=np.float64)))
        self.evaluations += population.shape[0]
        return self.cost_of(res)

    def cost_of(self, res: SimResult) -> F64:
        """The declared cost per variant of simulated results (failures ranked below)."""
        return objective_cost(self.objective, res, self.match(), self.j_bound)

    def totals(self, res: SimResult) -> dict[str, float]:
        """The report's figures of variant 0: each term summed, failures, and the cost."""
        out = term_totals(self.objective, res, self.match())
        out["cost"] = float(self.cost_of(res)[0])
        return out


def problem_for(compiled: api.CompiledModel, scenarios: ScenarioSet, base: F64,
                indices: list[int], args: argparse.Namespace, backend: str,
                objective: Objective, source: str, *, validating: bool = False
                ) -> TuneProblem:
    """The cost of `scenarios` under `objective`, its tiers bounded as the GA always did.
    Validation scenarios may lack values to match (they then add nothing to it)."""
    robot = robot_for(interface_of(compiled), KHEPERA_II)
    t_max = args.t_max or scenarios.defaults.t_max or 60.0
    names = [sc.name for sc in scenarios.scenarios]
    paper = [(sc.paper.J_before, sc.paper.J_after) if sc.paper else None
             for sc in scenarios.scenarios]
    try:
        targets = match_targets(objective, names, paper, strict=not validating)
    except ValueError as exc:
        raise FuzzyDslError([Diagnostic(Severity.ERROR, "tune-objective",
                                        f"{exc} in {source}",
                                        None)]) from None
    if (not validating and objective.match is not None and objective.match.weight > 0
            and np.isnan(targets).all()):
        raise FuzzyDslError([Diagnostic(Severity.ERROR, "tune-objective",
                                        "objective match: no scenario of "
                                        f"{source} has a value "
                                        "to match (paper J or 'values')", None)])
    j_bound = cost_bound(objective, len(names), robot.max_wheel_speed, t_max, targets)
    return TuneProblem(compiled, scenarios, base, indices, args.dt, args.t_max, backend,
                       j_bound, objective=objective, targets=targets)


def report_rows(scenarios: ScenarioSet, before: SimResult, after: SimResult
                ) -> list[dict[str, Any]]:
    """Tables IX/X: depart, target, obstacles, heading, J before/after, relative error.

    `J_shortest` is the robot's shortest collision-free path (sim/shortest_path.py), and
    `J_ratio` / `J_ratio_before` are J after / before over it, for runs that reached their
    target without collision (None otherwise, or without a yardstick).
    """
    from ..sim.shortest_path import ratio, shortest_lengths

    rows = []
    shortest = shortest_lengths(scenarios.scenarios)
    for k, sc in enumerate(scenarios.scenarios):
        jb, ja = float(before.J[0, k]), float(after.J[0, k])
        rows.append({
            "name": sc.name, "start": list(sc.start), "target": list(sc.target),
            "obstacles": [[o.x, o.y] for o in sc.obstacles], "heading": sc.heading,
            "J_before": jb, "J_after": ja,
            "J_shortest": shortest[k],
            "J_ratio": (ratio(ja, shortest[k])
                        if after.reached[0, k] and not after.collided[0, k] else None),
            "J_ratio_before": (ratio(jb, shortest[k])
                               if before.reached[0, k] and not before.collided[0, k] else None),
            "gain_percent": (jb - ja) / ja * 100.0 if ja > 0 else None,
            "reached": bool(after.reached[0, k]), "collided": bool(after.collided[0, k]),
            "reached_before": bool(before.reached[0, k]),
            "collided_before": bool(before.collided[0, k]),
            "paper_J_before": sc.paper.J_before if sc.paper else None,
            "paper_J_after": sc.paper.J_after if sc.paper else None,
            "paper_gain_percent": ((sc.paper.J_before - sc.paper.J_after) / sc.paper.J_after
                                   * 100.0 if sc.paper else None),
        })
    return rows


def _fmt(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def report_markdown(rows: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """The report as a Markdown table (Tables IX and X, with the paper's values beside)."""
    lines = [f"# Tuning report: {meta['model']}", "",
             f"seed {meta['seed']}, {plural(meta['generations'], 'generation')} x population "
             f"{meta['population']}, {plural(meta['slots'], 'slot')}, best cost "
             f"{meta['best_fitness']:.2f}, {meta['seconds']:.1f} s"
             + (" (interrupted)" if meta.get("interrupted") else ""), "",
             "| scenario | depart | target | obstacles | heading (rad) | J before | J after "
             "| shortest | after / shortest "
             "| gain % | paper before | paper after | paper gain % | reached | collided |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        obs = " ".join(f"({x:g},{y:g})" for x, y in r["obstacles"]) or "-"
        lines.append(
            f"| {r['name']} | ({r['start'][0]:g},{r['start'][1]:g}) | "
            f"({r['target'][0]:g},{r['target'][1]:g}) | {obs} | {r['heading']:.4f} | "
            f"{r['J_before']:.2f} | {r['J_after']:.2f} | {_fmt(r['J_shortest'])} | "
            f"{_fmt(r['J_ratio'], 3)} | {_fmt(r['gain_percent'])} | "
            f"{_fmt(r['paper_J_before'])} | {_fmt(r['paper_J_after'])} | "
            f"{_fmt(r['paper_gain_percent'])} | {'yes' if r['reached'] else 'no'} | "
            f"{'yes' if r['collided'] else 'no'} |")
    if meta.get("terms"):
        lines += ["", *_terms_markdown(meta["terms"], meta.get("validate"))]
    val = meta.get("validate")
    if val:
        lines += ["", f"## Validation: {val['file']}", "",
                  "| scenario | J before | J after | reached | collided |", "|---|---|---|---|---|"]
        lines += [f"| {r['name']} | {r['J_before']:.2f} | {r['J_after']:.2f} | "
                  f"{'yes' if r['reached'] else 'no'} | {'yes' if r['collided'] else 'no'} |"
                  for r in val["scenarios"]]
        lines += ["", "| generation | best cost | validation cost of the best |", "|---|---|---|"]
        lines += [f"| {h['generation']} | {h['best']:.2f} | {_fmt(h.get('validate'))} |"
                  for h in meta["history"]]
    return "\n".join(lines) + "\n"


def _terms_markdown(terms: list[dict[str, Any]], val: dict[str, Any] | None) -> list[str]:
    head = "| objective | weight | before | after |"
    rule = "|---|---|---|---|"
    if val:
        head += " validation before | validation after |"
        rule += "---|---|"
    out = [head, rule]
    for k, r in enumerate(terms):
        w = "-" if r["weight"] is None else f"{r['weight']:g}"
        line = f"| {_term_label(r)} | {w} | {_figure(r, r['before'])} | {_figure(r, r['after'])} |"
        if val:
            v = val["terms"][k]
            line += f" {_figure(v, v['before'])} | {_figure(v, v['after'])} |"
        out.append(line)
    return out


def report_text(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':<14} {'J before':>9} {'J after':>9} {'shortest':>8} {'J/short':>7} "
            f"{'gain %':>7} {'paper':>15} {'paper %':>8} {'ok':>4}")
    lines = [head, "-" * len(head)]
    for r in rows:
        paper = (f"{r['paper_J_before']:.2f}->{r['paper_J_after']:.2f}"
                 if r["paper_J_before"] is not None else "-")
        ok = "yes" if r["reached"] and not r["collided"] else "NO"
        lines.append(f"{r['name']:<14} {r['J_before']:>9.2f} {r['J_after']:>9.2f} "
                     f"{_fmt(r['J_shortest']):>8} {_fmt(r['J_ratio'], 3):>7} "
                     f"{_fmt(r['gain_percent']):>7} {paper:>15} "
                     f"{_fmt(r['paper_gain_percent']):>8} {ok:>4}")
    return "\n".join(lines)


def planned_outputs(args: argparse.Namespace, model: api.LoadedModel, indices: list[int],
                    inputs: dict[PathLike, str]) -> dict[str, Path] | None:
    """Check every file tune will write; the model files' targets (None without -o/--in-place).

    `inputs` are the other files the run reads (scenarios or data), each with what it is.
    Raises one error listing every problem, and refuses a run that would write nothing.
    """
    if not (args.output or args.in_place or args.report or args.checkpoint or args.plot):
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "tune-output", "tune would write nothing: give -o FILE.fz or "
            "--in-place for the tuned model (or --report, --checkpoint, --plot)", None)])
    spans = (model.slots.slots[i].span for i in indices)
    tuned_files = {span.file for span in spans if span is not None}
    targets: dict[str, Path] | None = None
    wanted: list[Wanted] = []
    if args.in_place:
        targets = {f: Path(f) for f in model.ir.files if f in tuned_files}
        wanted += [Wanted("--in-place", t, in_place=True) for t in targets.values()]
    elif args.output:
        targets = {}
        for f, t in output_paths(model.path, model.ir.files, args.output).items():
            if f not in tuned_files and same_file(f, t):
                continue  # the copy would be the file itself, unchanged
            targets[f] = t
            wanted.append(Wanted("-o" if same_file(f, model.path) else "-o (tuned copy of an "
                                 "import)", t))
    for option, path in (("--report", args.report), ("--checkpoint", args.checkpoint),
                         ("--plot", args.plot)):
        if path:
            wanted.append(Wanted(option, path))
    if args.plot:
        wanted.append(Wanted("--plot", paths_plot_name(args.plot)))
    if targets is not None:
        _refuse_shared_spans(model, indices)
    reads: dict[PathLike, str] = {**model_reads(model.ir.files, model.path), **inputs}
    if args.settings:
        reads[args.settings] = "the settings file"
    if args.resume:
        reads[args.resume] = "the --resume checkpoint"
    plan_outputs(wanted, reads, args.force)
    return targets


def _refuse_shared_spans(model: api.LoadedModel, indices: list[int]) -> None:
    """Refuse to write a tuned slot whose number is also another slot's text.

    A `copy table` owns slots of its own but no text: its cells are the original table's
    cells, so splicing either side's tuned values would set both (or clash), and the model
    written would not be the model tuned.
    """
    by_span: dict[tuple[str, int, int], list[int]] = {}
    for i, slot in enumerate(model.slots.slots):
        if slot.span is not None:
            by_span.setdefault((slot.span.file, slot.span.start, slot.span.end), []).append(i)
    selected = set(indices)
    for i in indices:
        span = model.slots.slots[i].span
        if span is None:
            continue
        sharing = by_span[(span.file, span.start, span.end)]
        if len(sharing) > 1:
            names = ", ".join(model.slots.slots[j].name for j in sharing)
            tuned = ", ".join(model.slots.slots[j].name for j in sharing if j in selected)
            raise FuzzyDslError([Diagnostic(
                Severity.ERROR, "tune-shared-text",
                f"slots {names} are written in one place (a `copy table` reads the original's "
                f"cells): the tuned {tuned} cannot be written back without changing the "
                "others", span,
                "give the copy a table of its own to tune, or tune without -o/--in-place "
                "(--report only)")])


@command("tune", _options)
def cmd_tune(args: argparse.Namespace) -> int:
    """Tune the model's tunable slots with a GA; write the tuned model and a report."""
    wrong = misplaced_options(args)
    if args.method == "anfis" and not args.data:
        wrong = "--method anfis fits to data: give --data TRAIN"
    if wrong:
        print(f"fuzzydsl: error: {wrong}", file=sys.stderr)
        return ExitCode.ERROR
    search = search_for(args.method)  # a missing optional package is said before any work
    if args.in_place and args.output:
        print("fuzzydsl: error: give -o or --in-place, not both", file=sys.stderr)
        return ExitCode.ERROR
    model = load_or_exit(args.model)
    compiled = api.compile(model)
    if not args.data:  # a data fit names its controller itself (--controller)
        require_main(compiled)
    settings = settings_from(args)
    slots = model.slots
    indices = slots.select(args.slots)
    if not indices:
        what = f"matching {' '.join(args.slots)}" if args.slots else "marked tunable"
        print(f"fuzzydsl: error: no slots {what} in {model.path}", file=sys.stderr)
        return ExitCode.ERROR
    # Tied slots join the selection; the search works in the constraints' genes (if any).
    space = search_space(slot_constraints(model.ir, slots), slots, indices)
    indices = space.indices
    if settings.plant is not None and args.data:
        print(f"fuzzydsl: error: {args.settings}: 'plant' applies to tuning on scenarios; "
              "--data fits to data", file=sys.stderr)
        return ExitCode.ERROR
    plant = None if args.data else plant_for(args, settings)
    if plant is not None:
        if args.select_on == "validate" and not args.validate:
            print("fuzzydsl: error: --select-on validate needs --validate SCENARIOS.yaml",
                  file=sys.stderr)
            return ExitCode.ERROR
        episodes = episodes_for(args, plant)
        validation_episodes = read_plant_scenarios(args.validate) if args.validate else None
        plant_inputs: dict[PathLike, str] = {args.scenarios: "the scenario file"}
        if args.validate:
            plant_inputs[args.validate] = "the --validate scenario file"
        targets = planned_outputs(args, model, indices, plant_inputs)
        return tune_with_plant(args, model, compiled, space, targets, settings, search,
                               plant, episodes, validation_episodes)
    if args.data and settings.objective != DEFAULT_OBJECTIVE:
        print(f"fuzzydsl: error: {args.settings}: 'objective' applies to tuning on scenarios; "
              "--data fits with --loss", file=sys.stderr)
        return ExitCode.ERROR
    if args.data:
        data_files: dict[PathLike, str] = {args.data: "the --data file"}
        if args.validate:
            data_files[args.validate] = "the --validate file"
        targets = planned_outputs(args, model, indices, data_files)
        return tune_on_data(args, model, compiled, indices, targets, settings, search)
    if args.select_on == "validate" and not args.validate:
        print("fuzzydsl: error: --select-on validate needs --validate SCENARIOS.yaml",
              file=sys.stderr)
        return ExitCode.ERROR
    scenarios, scenarios_file = scenarios_for(args.model, args.scenarios)
    inputs: dict[PathLike, str] = {scenarios_file: "the scenario file"}
    validation = None
    if args.validate:
        validation = scenarios_for(args.model, args.validate)[0]
        inputs[args.validate] = "the --validate scenario file"
    # Every output is checked before minutes go into the GA.
    targets = planned_outputs(args, model, indices, inputs)
    runs = (len(scenarios.scenarios) * settings.population
            + (len(validation.scenarios) if validation else 0)) * (settings.generations + 1)
    backend = resolve_backend(args.backend, scenarios, args.dt, args.t_max,
                              runs=runs // len(scenarios.scenarios))
    problem = problem_for(compiled, scenarios, slots.values, indices, args, backend,
                          settings.objective, scenarios_file)
    check = (problem_for(compiled, validation, slots.values, indices, args, backend,
                         settings.objective, args.validate, validating=True)
             if validation else None)
    print(f"tuning {len(indices)} of {plural(len(slots), 'slot')} of {model.path} on "
          f"{plural(len(scenarios.scenarios), 'scenario')}: population {settings.population}, "
          f"{plural(settings.generations, 'generation')}, seed {settings.seed}"
          + (f"; validating on {plural(len(validation.scenarios), 'scenario')}"
             if validation else ""), file=sys.stderr)
    if space.genome is not None:
        print(f"constraints: the optimiser searches {plural(space.genome.size, 'gene')} for "
              f"these {plural(len(indices), 'slot')}", file=sys.stderr)
    # Trajectories only for the picture: the report needs J and the outcome flags alone.
    drawn = bool(args.plot)
    current = slots.values[indices]
    before = problem.simulate(problem.full(current[None, :]), record=drawn)

    def validate(individual: F64) -> float:
        assert check is not None
        res = check.simulate(check.full(np.asarray(individual)[None, :]))
        return float(check.cost_of(res)[0])

    searched = run_search(search, space, settings, current, args, problem.cost,
                          validate if check is not None else None)
    if searched is None:
        return ExitCode.INTERRUPTED
    result, watch, seconds = searched.result, searched.watch, searched.seconds
    written, refused, rounded = write_back(args, model, indices, searched.best, targets)
    # J after: simulate the values as written (rounded to 6 digits), not the GA's floats.
    after = problem.simulate(problem.full(rounded[None, :]), record=drawn)
    rows = report_rows(scenarios, before, after)
    terms = term_rows(problem, before, after)
    checked: dict[str, Any] | None = None
    if check is not None and validation is not None:
        v_before = check.simulate(check.full(current[None, :]))
        v_after = check.simulate(check.full(rounded[None, :]))
        checked = {"file": args.validate, "scenarios": report_rows(validation, v_before, v_after),
                   "terms": term_rows(check, v_before, v_after)}
    meta = {"model": model.path, "seed": settings.seed, "generations": result.generations_done,
            "population": settings.population, "slots": len(indices),
            "best_fitness": float(result.best_cost), "seconds": seconds,
            "interrupted": result.interrupted, "evaluations": result.evaluations,
            "written": [display_path(p) for p in written],
            "objective": settings.objective.model_dump(mode="json"),
            "select_on": args.select_on, "terms": terms,
            "history": [{"generation": h.generation, "best": h.best_cost, "mean": h.mean_cost,
                         **({"validate": watch.history.get(h.generation)} if check else {})}
                        for h in result.history]}
    if checked is not None:
        meta["validate"] = checked
    print(report_text(rows))
    print(f"best cost {result.best_cost:.2f} after "
          f"{plural(result.generations_done, 'generation')} "
          f"({seconds:.1f} s){' - interrupted' if result.interrupted else ''}")
    print(terms_text(terms, checked["terms"] if checked else None))
    if args.select_on == "validate" and watch.best is not None:
        print(f"selected on validation: the best of generation {watch.best_generation} "
              f"(validation cost {watch.best_cost:.2f})")
    say_written(written, targets)
    if args.report:
        write_report(args.report, lambda: json_text({**meta, "scenarios": rows}),
                     lambda: report_markdown(rows, meta))
    if args.plot:
        from ..sim.plot import plot_trajectories

        plot_convergence(args.plot, result, f"GA on {Path(model.path).name}",
                         watch.history if check else None)
        plot_trajectories(paths_plot_name(args.plot), scenarios, [before, after],
                          ["before", "after"], title="before and after tuning")
        print(f"wrote {args.plot} and {paths_plot_name(args.plot)}", file=sys.stderr)
    if refused:
        return ExitCode.FAILED
    return ExitCode.INTERRUPTED if result.interrupted else ExitCode.OK


def term_rows(problem: TuneProblem, before: SimResult, after: SimResult
              ) -> list[dict[str, Any]]:
    """Each objective term's value (summed over the scenarios) before and after, with the
    failure counts and the cost."""
    weights = problem.objective.weights()
    tb, ta = problem.totals(before), problem.totals(after)
    return [{"term": t, "weight": weights.get(t), "unit": UNITS.get(t, ""),
             "before": tb[t], "after": ta[t]} for t in tb]


def _figure(row: dict[str, Any], value: float) -> str:
    """A term's value as the tables print it: counts whole, small values not as 0.00."""
    if row["term"] in ("collisions", "misses"):
        return f"{value:.0f}"
    return f"{value:.3g}" if 0 < abs(value) < 0.01 else f"{value:.2f}"


def _term_label(row: dict[str, Any]) -> str:
    return f"{row['term']} ({row['unit']})" if row["unit"] else str(row["term"])


def terms_text(rows: list[dict[str, Any]], validate: list[dict[str, Any]] | None) -> str:
    """The objective's terms before and after (and on the validation scenarios)."""
    head = f"{'objective':<20} {'weight':>8} {'before':>11} {'after':>11}"
    if validate is not None:
        head += f" {'val before':>11} {'val after':>11}"
    lines = [head]
    for k, r in enumerate(rows):
        w = "-" if r["weight"] is None else f"{r['weight']:g}"
        line = (f"{_term_label(r):<20} {w:>8} {_figure(r, r['before']):>11} "
                f"{_figure(r, r['after']):>11}")
        if validate is not None:
            v = validate[k]
            line += f" {_figure(v, v['before']):>11} {_figure(v, v['after']):>11}"
        lines.append(line)
    return "\n".join(lines)
