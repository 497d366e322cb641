"""`fuzzydsl diff --behaviour`: the options, and the behavioural section of each format."""

from __future__ import annotations

import argparse
import json
import sys

from .. import api
from ..files.outputs import PathLike, Wanted, model_reads, plan_outputs
from ..review.behaviour_diff import TOLERANCE, BehaviourDiff, as_json, behaviour_diff, plot_changes
from ..review.behaviour_diff import render_markdown as behaviour_markdown
from ..review.behaviour_diff import render_text as behaviour_text
from .args import count
from .main import json_text
from .run import scenarios_for


def _tolerance(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got '{text}'")
    return value


def add_behaviour_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--behaviour", action="store_true",
                   help="also evaluate both models on a sample of each common controller's "
                   "and system's input space (a grid plus seeded random points) and report "
                   "each output's largest change")
    p.add_argument("--tolerance", type=_tolerance, default=TOLERANCE, metavar="X",
                   help="with --behaviour: a change above X counts")
    p.add_argument("--seed", type=count(0), default=0, metavar="N",
                   help="with --behaviour: seed of the random points (default 0)")
    p.add_argument("--scenarios", metavar="FILE", help="with --behaviour: run both models on "
                   "these scenarios and show J, reached and clearance side by side")
    p.add_argument("--plot", metavar="FILE", help="with --behaviour: heat maps of the change "
                   "(.png or .svg), per pair of inputs, the others at mid-universe")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")


def misused(args: argparse.Namespace) -> str | None:
    """Why the behaviour options given do not apply (no --behaviour), or None."""
    given = [f"--{n}" for n in ("scenarios", "plot") if getattr(args, n)]
    if not args.behaviour and given:
        return f"{', '.join(given)} need{'s' if len(given) == 1 else ''} --behaviour"
    return None


def behaviour_of(args: argparse.Namespace, old: api.LoadedModel, new: api.LoadedModel
                 ) -> BehaviourDiff:
    """The behavioural diff the options ask for (the --plot file checked first, then drawn)."""
    scenarios = None
    reads: dict[PathLike, str] = {**model_reads(old.ir.files, old.path),
                                  **model_reads(new.ir.files, new.path)}
    if args.scenarios:
        scenarios, source = scenarios_for(old.path, args.scenarios)
        reads[source] = "the scenario file"
    if args.plot:
        plan_outputs([Wanted("--plot", args.plot)], reads, args.force)
    a, b = api.compile(old), api.compile(new)
    result = behaviour_diff(a, b, tolerance=args.tolerance, seed=args.seed, scenarios=scenarios)
    if args.plot:
        plot_changes(args.plot, a, b, result)
        print(f"wrote {args.plot}", file=sys.stderr)
    return result


def rendered(fmt: str, semantic: str, result: BehaviourDiff) -> str:
    """The semantic diff's text in `fmt` with the behaviour section added."""
    if fmt == "json":
        doc = json.loads(semantic)
        doc["behaviour"] = as_json(result)
        return json_text(doc) + "\n"
    section = behaviour_markdown(result) if fmt == "markdown" else behaviour_text(result)
    return semantic + section
