"""`fuzzydsl graph`: draw a model's controller graph (like the paper's Fig. 9) or print DOT."""

from __future__ import annotations

import argparse
import sys

from ..files.outputs import Wanted, model_reads, plan_outputs
from ..review.graph_draw import draw, picture, to_dot
from .main import ExitCode, command, load_or_exit


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("-o", "--output", help="the picture to write: .png or .svg")
    p.add_argument("--format", choices=["picture", "dot"], default="picture",
                   help="dot prints Graphviz DOT on stdout")
    p.add_argument("--system", help="the system to draw (default: the model's main one)")
    p.add_argument("--expand", action="store_true",
                   help="draw every member of an instance array (default: collapsed)")
    p.add_argument("--force", action="store_true", help="overwrite an existing picture")


@command("graph", _options)
def cmd_graph(args: argparse.Namespace) -> int:
    """Draw the interconnection graph of a system (PNG/SVG) or print it as DOT."""
    if args.format == "dot" and args.output is not None:
        # DOT goes to stdout only: -o was once dropped in silence, leaving no file behind.
        print(f"fuzzydsl: error: --format dot prints on stdout and writes no -o file; drop "
              f"-o '{args.output}' (or redirect: > {args.output})", file=sys.stderr)
        return ExitCode.ERROR
    loaded = load_or_exit(args.model)
    model = loaded.ir
    name = args.system or (model.main if model.main in model.systems else None)
    if name is None or name not in model.systems:
        known = ", ".join(model.systems) or "none"
        print(f"fuzzydsl: error: no system to draw (systems: {known})", file=sys.stderr)
        return ExitCode.ERROR
    pic = picture(model, name, expand=args.expand)
    if args.format == "dot":
        sys.stdout.write(to_dot(pic))
        return ExitCode.OK
    if not args.output or not args.output.lower().endswith((".png", ".svg")):
        print("fuzzydsl: error: give -o FILE.png or -o FILE.svg (or --format dot)",
              file=sys.stderr)
        return ExitCode.ERROR
    plan_outputs([Wanted("-o", args.output)], model_reads(model.files, loaded.path), args.force)
    draw(pic, args.output)
    print(f"wrote {args.output}", file=sys.stderr)
    return ExitCode.OK
