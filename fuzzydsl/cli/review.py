"""The review subcommands: fmt, diff, git-diff, explain, plot (thin layers over their modules)."""

from __future__ import annotations

import argparse
import difflib
import math
import os
import stat
import sys
from dataclasses import replace
from pathlib import Path

from .. import api
from ..files.atomic import write_files_atomic
from ..files.outputs import Wanted, model_reads, plan_outputs
from ..lang import ir
from ..lang.diagnostics import DiagnosticSink, FuzzyDslError, render_all
from ..lang.loader import Unreadable, read_source, source_read_error
from ..lang.parser import decode_source
from ..review.diff import RENDERERS, diff_models
from .args import fraction
from .behaviour import add_behaviour_options, behaviour_of, misused, rendered
from .main import ExitCode, command, load_or_exit, print_diagnostics

# ---- fmt ---------------------------------------------------------------------------------


def _fmt_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", metavar="FILE", help=".fz files to format")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="change nothing; exit 1 and list the files that would change")
    mode.add_argument("--in-place", action="store_true",
                      help="rewrite the files that change (atomically)")


def _read_source(path: str) -> str:
    """A file's text; FuzzyDslError when it cannot be read or decoded."""
    sink = DiagnosticSink()
    try:
        # As models are read (lang.loader): a named pipe would block Path.read_bytes for ever.
        data = read_source(Path(path))
    except (Unreadable, OSError) as exc:
        sink.error("io", source_read_error(path, exc), None)
        raise FuzzyDslError(sink.sorted()) from exc
    source = decode_source(path, data, sink)
    if source is None:
        raise FuzzyDslError(sink.sorted())
    return source.text


@command("fmt", _fmt_options)
def cmd_fmt(args: argparse.Namespace) -> int:
    """Print .fz files in canonical form (comments kept); --check, --in-place."""
    from ..review.fmt import format_checked

    failed = False
    changed: list[str] = []
    rewrites: dict[str, str] = {}
    for path in args.files:
        try:
            text = _read_source(path)
            out = format_checked(text, path)
        except FuzzyDslError as exc:
            print_diagnostics(exc.diagnostics)
            failed = True
            continue
        if args.check:
            if out != text:
                changed.append(path)
                print(f"would reformat {path}")
        elif args.in_place:
            if out != text:
                rewrites[path] = out
        else:
            sys.stdout.write(out)
    if rewrites:
        # Only files that change are rewritten, all checked first, then written all or none
        # (each through its symlink, keeping its mode).
        plan_outputs([Wanted("--in-place", f, in_place=True) for f in rewrites],
                     {f: "the input file" for f in args.files}, force=False)
        write_files_atomic([(f, out.encode("utf-8")) for f, out in rewrites.items()])
        for path in rewrites:
            print(f"reformatted {path}", file=sys.stderr)
    if failed:
        return ExitCode.ERROR
    if args.check and changed:
        return ExitCode.DIFFERENT
    return ExitCode.OK


# ---- diff ----------------------------------------------------------------------------------


def _diff_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("old", help="the old model (.fz; its imports are followed)")
    p.add_argument("new", help="the new model")
    p.add_argument("--format", choices=["text", "markdown", "json"], default="text",
                   help="how to print the changes (default: text)")
    add_behaviour_options(p)


@command("diff", _diff_options)
def cmd_diff(args: argparse.Namespace) -> int:
    """Semantic diff of two models; exit 0 if they mean the same, 1 if they differ."""
    if misused(args):
        print(f"fuzzydsl: error: {misused(args)}", file=sys.stderr)
        return ExitCode.ERROR
    old = load_or_exit(args.old)
    new = load_or_exit(args.new)
    result = diff_models(old.ir, new.ir)
    if not args.behaviour:
        sys.stdout.write(RENDERERS[args.format](result))
        return ExitCode.OK if result.same else ExitCode.DIFFERENT
    behaviour = behaviour_of(args, old, new)
    sys.stdout.write(rendered(args.format, RENDERERS[args.format](result), behaviour))
    return ExitCode.OK if result.same and behaviour.same else ExitCode.DIFFERENT


def _git_diff_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("args", nargs="*", metavar="ARG",
                   help="what git passes an external diff driver: path old-file old-hex "
                        "old-mode new-file new-hex new-mode")
    p.add_argument("--format", choices=["text", "markdown", "json"], default="text")


@command("git-diff", _git_diff_options)
def cmd_git_diff(args: argparse.Namespace) -> int:
    """Git external diff driver (diff.fuzzydsl.command): semantic diff; exits 0 for git."""
    sys.stdout.write(git_external_diff(args.args, args.format))
    return ExitCode.OK


def _load_side(work_path: str, file: str) -> ir.Model | str:
    """One side of a git diff as a model, or the errors that stopped it loading.

    Git hands over the old version as a temporary file outside the repository, where its
    imports cannot be found; so the text is loaded as if it stood at its working-tree path
    (its imports then come from the working tree: see docs/review.md).
    """
    if file == "/dev/null":
        return ir.Model(root=work_path)
    try:
        text = _read_source(file)
    except FuzzyDslError as exc:
        return render_all(exc.diagnostics)
    try:
        return api.load(work_path, text=text).ir
    except FuzzyDslError as exc:
        first = exc
    try:
        return api.load(file).ir
    except FuzzyDslError:
        return render_all(first.diagnostics)


def git_external_diff(argv: list[str], fmt: str = "text") -> str:
    """What `git diff` shows for a .fz file, from git's external-diff arguments."""
    if len(argv) == 1:
        return f"* Unmerged path {argv[0]}\n"
    if len(argv) < 7:
        return ("fuzzydsl git-diff: expected git's 7 arguments: path old-file old-hex "
                f"old-mode new-file new-hex new-mode (got {len(argv)})\n")
    path, old_file, _old_hex, _old_mode, new_file, _new_hex, _new_mode = argv[:7]
    _check_sides([old_file, new_file])
    new_path = argv[7] if len(argv) >= 9 else path  # a rename adds new-path and a message
    head = f"fuzzydsl diff a/{path} b/{new_path}\n"
    old = _load_side(path, old_file)
    new = _load_side(new_path, new_file)
    if isinstance(old, str) or isinstance(new, str):
        problems = "\n".join(x for x in (old, new) if isinstance(x, str))
        return head + "(cannot compare the models; a line diff follows)\n" + problems + \
            "\n" + _line_diff(path, old_file, new_path, new_file)
    result = replace(diff_models(old, new), old_root=f"a/{path}", new_root=f"b/{new_path}")
    return head + RENDERERS[fmt](result)


def _check_sides(files: list[str]) -> None:
    """Git hands over two readable files (or /dev/null); anything else is a usage error."""
    sink = DiagnosticSink()
    for file in dict.fromkeys(files):
        if file == "/dev/null":
            continue
        try:
            st = os.stat(file)
        except OSError as exc:
            sink.error("io", f"cannot read '{file}': {exc.strerror}", None)
            continue
        if stat.S_ISDIR(st.st_mode):
            sink.error("io", f"cannot read '{file}': it is a folder, not a file", None)
        elif not stat.S_ISREG(st.st_mode):
            sink.error("io", f"cannot read '{file}': not a regular file", None)
    sink.raise_if_errors()


def _line_diff(path: str, old_file: str, new_path: str, new_file: str) -> str:
    def lines(file: str) -> list[str]:
        if file == "/dev/null":
            return []
        return Path(file).read_text(encoding="utf-8", errors="replace").splitlines(True)

    return "".join(difflib.unified_diff(lines(old_file), lines(new_file), f"a/{path}",
                                        f"b/{new_path}"))


# ---- explain -------------------------------------------------------------------------------


def _explain_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--input", action="append", default=[], metavar="NAME=VALUE",
                   help="an input value; indexed inputs take NAME=V1,V2,... or NAME[i]=V "
                        "(members not given sit at the far end of their universe)")
    p.add_argument("--system", help="the system to explain (default: the model's main one)")
    p.add_argument("--controller", help="explain this controller alone")
    p.add_argument("--node", help="in a system, explain only this node (e.g. left, sensor[3])")
    p.add_argument("--min-strength", type=fraction(), default=None, metavar="W",
                   help="show rules firing at least this strongly (default 0.001)")
    p.add_argument("--all", action="store_true", help="show every rule, even those not firing")
    p.add_argument("--json", action="store_true", help="print the explanation as JSON")


@command("explain", _explain_options)
def cmd_explain(args: argparse.Namespace) -> int:
    """Explain one input point: memberships, the rules that fire, the outputs."""
    from ..review import explain as ex

    model = load_or_exit(args.model)
    compiled = api.compile(model)
    min_strength = 0.0 if args.all else (
        ex.DEFAULT_MIN_STRENGTH if args.min_strength is None else args.min_strength)
    try:
        given = ex.parse_inputs(args.input)
        terms = ex.output_terms(model.ir)
        texts = ex.rule_texts(model.ir, model.sources.text)
        use_system = args.controller is None and (
            args.system is not None or compiled.main in compiled.systems)
        if use_system:
            name = args.system or compiled.main
            if name not in compiled.systems:
                raise ex.ExplainError(f"no system '{name}' (systems: "
                                      f"{', '.join(compiled.systems) or 'none'})")
            graph = compiled.systems[name]
            inputs = ex.system_inputs(graph, model.ir.systems[name], model.ir, given)
            result = ex.explain_system(graph, inputs, args.node, min_strength, terms, texts)
        else:
            name = args.controller or args.node or compiled.main
            if name not in compiled.controllers:
                raise ex.ExplainError(f"no controller '{name}' (controllers: "
                                      f"{', '.join(compiled.controllers) or 'none'})")
            plan = compiled.controllers[name].plan
            report = ex.explain_controller(plan, ex.controller_inputs(plan, given), None,
                                           min_strength, terms.get(name, {}), texts.get(name))
            result = ex.Explanation(name, [report])
    except ex.ExplainError as exc:
        print(f"fuzzydsl explain: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    sys.stdout.write(ex.render_json(result) if args.json else ex.render_text(result))
    return ExitCode.OK


# ---- plot ----------------------------------------------------------------------------------


def _plot_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--what", choices=["mf", "surface", "graph", "explain"], default="mf",
                   help="membership functions (default), a control surface, the system graph, "
                        "or a Mamdani output's sets at one --input point")
    p.add_argument("--input", action="append", default=[], metavar="NAME=VALUE",
                   help="explain: the controller's input values, as for `fuzzydsl explain`")
    p.add_argument("--controller", help="surface: the controller (default: the first with 2 "
                   "inputs, else the first)")
    p.add_argument("--output", dest="out_name", metavar="NAME",
                   help="surface: which output (default: the controller's first)")
    p.add_argument("--variable", action="append", default=[], metavar="NAME",
                   help="mf: draw only these variables (repeatable)")
    p.add_argument("--3d", dest="three_d", action="store_true",
                   help="surface: a 3-D surface instead of a heat map with contours")
    p.add_argument("--at", action="append", default=[], metavar="INPUT=VALUE",
                   help="surface: hold this input at VALUE (repeatable); the surface runs "
                        "over the first two inputs not held, others sit at their universe's "
                        "midpoint (the title says which); one free input draws a curve")
    p.add_argument("--system", help="graph: the system to draw")
    p.add_argument("-o", dest="file", required=True, metavar="FILE",
                   help="the picture to write, .png or .svg")
    p.add_argument("--force", action="store_true", help="overwrite an existing picture")


@command("plot", _plot_options)
def cmd_plot(args: argparse.Namespace) -> int:
    """Draw membership functions, a 2-input control surface, or a system graph."""
    from ..review import plot

    try:
        plot.format_of(args.file)
        model = load_or_exit(args.model)
        plan_outputs([Wanted("-o", args.file)], model_reads(model.ir.files, model.path),
                     args.force)
        if args.what == "mf":
            plot.save(plot.plot_memberships(model.ir, args.variable), args.file)
        elif args.what == "surface":
            at = _held_inputs(args.at)
            compiled = api.compile(model)
            choices = plot.two_input_controllers(compiled) or list(compiled.controllers)
            name = args.controller or (choices[0] if choices else None)
            if name is None:
                raise plot.PlotError("the model has no controller to draw")
            plot.save(plot.plot_surface(compiled, name, args.out_name, args.three_d, at,
                                        model.ir), args.file)
        elif args.what == "explain":
            _plot_explain(args, model)
        else:
            return _plot_graph(model.ir, args.system, args.file)
    except plot.PlotError as exc:
        print(f"fuzzydsl plot: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    print(f"wrote {args.file}", file=sys.stderr)
    return ExitCode.OK


def _plot_explain(args: argparse.Namespace, model: api.LoadedModel) -> None:
    """--what explain: the controller (default: the first Mamdani one) at the --input point."""
    from ..review import explain as ex
    from ..review import plot

    compiled = api.compile(model)
    mamdani = [n for n, c in compiled.controllers.items() if c.plan.kind in ("mamdani", "hybrid")]
    name = args.controller or (mamdani[0] if mamdani else None)
    if name is None:
        raise plot.PlotError("the model has no Mamdani controller: --what explain draws "
                             "output fuzzy sets")
    if name not in compiled.controllers:
        raise plot.PlotError(f"no controller '{name}' "
                             f"(controllers: {', '.join(compiled.controllers)})")
    try:
        values = ex.controller_inputs(compiled.controllers[name].plan,
                                      ex.parse_inputs(args.input))
    except ex.ExplainError as exc:
        raise plot.PlotError(str(exc)) from exc
    plot.save(plot.plot_output_set(compiled, name, values, args.out_name, model.ir), args.file)


def _held_inputs(items: list[str]) -> dict[str, float]:
    """--at INPUT=VALUE options as a dict; a malformed or non-finite one is a PlotError."""
    from ..review.plot import PlotError

    held: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not name.strip() or not math.isfinite(value):
            raise PlotError(f"--at '{item[:60]}': expected INPUT=NUMBER, e.g. --at d=150")
        if name.strip() in held:  # the last one used to win in silence
            raise PlotError(f"--at '{item[:60]}': {name.strip()[:60]} is held twice")
        held[name.strip()] = value
    return held


def _plot_graph(model: ir.Model, system: str | None, file: str) -> int:
    """Delegate to graph_draw (the `graph` subcommand's drawing)."""
    try:
        from ..review.graph_draw import draw, picture
    except ImportError:
        print("fuzzydsl plot: error: --what graph needs fuzzydsl.review.graph_draw, which this "
              "installation lacks", file=sys.stderr)
        return ExitCode.ERROR
    name = system or (model.main if model.main in model.systems else None)
    if name is None or name not in model.systems:
        print(f"fuzzydsl plot: error: no system to draw (systems: "
              f"{', '.join(model.systems) or 'none'})", file=sys.stderr)
        return ExitCode.ERROR
    draw(picture(model, name), file)
    print(f"wrote {file}", file=sys.stderr)
    return ExitCode.OK
