"""The command line: a thin layer over the API. Exit statuses have names (see ExitCode)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from enum import IntEnum
from pathlib import Path
from typing import Any, NoReturn

from .. import __version__, api
from ..backends.systems import InstanceStage
from ..compiled import LoadedModel
from ..files.atomic import write_files_atomic, write_text_atomic
from ..files.outputs import Wanted, model_reads, plan_outputs
from ..lang.diagnostics import Diagnostic, FuzzyDslError, SourceCache, did_you_mean, render_all
from ..lang.wording import plural


class ExitCode(IntEnum):
    OK = 0
    DIFFERENT = 1  # diff: the models differ; fmt --check: files would change
    FAILED = 1  # test: an expectation does not hold
    ERROR = 2  # bad input: the model, a scenario, an option
    INTERRUPTED = 130


Command = Callable[[argparse.Namespace], int]
COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Command]] = {}


def command(name: str,
            setup: Callable[[argparse.ArgumentParser], None]) -> Callable[[Command], Command]:
    """Register a subcommand: `setup` adds its options, the function runs it."""

    def register(fn: Command) -> Command:
        COMMANDS[name] = (setup, fn)
        return fn

    return register


def print_diagnostics(diags: Sequence[Diagnostic], sources: SourceCache | None = None) -> None:
    if diags:
        print(render_all(diags, sources), file=sys.stderr)


def load_or_exit(path: str) -> api.LoadedModel:
    """Load a model; on errors raise FuzzyDslError for `main` to print."""
    model = api.load(path)
    print_diagnostics(model.warnings, model.sources)
    return model


def json_text(value: Any) -> str:
    """`value` as strict JSON: NaN and infinities become null (json.dumps would write `NaN`)."""
    return json.dumps(_finite_or_null(value), indent=2, allow_nan=False)


def _finite_or_null(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_null(v) for v in value]
    return value


# ---- compile -------------------------------------------------------------------------


def _compile_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--emit", nargs="+", metavar=("KIND", "FILE"),
                   help="write generated source: `--emit python [FILE]` (stdout without "
                   "FILE; with --backend numba, the numba kernels of the main evaluator), "
                   "or `--emit c DIR`: NAME.h and NAME.c in DIR (docs/deploy.md)")
    p.add_argument("--controller", metavar="NAME",
                   help="with --emit c: this controller instead of the main system")
    precision = p.add_mutually_exclusive_group()
    precision.add_argument("--float", dest="precision", action="store_const", const="float",
                           help="with --emit c: float and expf throughout (no double hardware)")
    precision.add_argument("--double", dest="precision", action="store_const",
                           const="double", help="with --emit c: double (the default)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --emit file")
    p.add_argument("--backend", choices=["numpy", "numba", "auto"], default="numpy",
                   help="the evaluator backend (numba needs `pip install '.[fast]'`)")


def summary(compiled: api.CompiledModel) -> dict[str, Any]:
    """What `compile` prints: controllers, systems, rule counts, tunable slots."""
    controllers = []
    for name, c in compiled.controllers.items():
        p = c.plan
        controllers.append({
            "name": name, "kind": p.kind, "inputs": list(p.inputs), "outputs": list(p.outputs),
            "rules": p.n_rules,
        })
    systems = []
    for name, g in compiled.systems.items():
        instances: list[dict[str, Any]] = []
        for stage in g.stages:
            if isinstance(stage, InstanceStage):
                instances.append({
                    "name": stage.name, "controller": stage.plan.name,
                    "count": stage.count, "rules_each": stage.plan.n_rules,
                    "rules": stage.count * stage.plan.n_rules,
                })
        systems.append({"name": name, "inputs": [i.name for i in g.inputs],
                        "outputs": list(g.outputs), "instances": instances,
                        "controllers": sum(i["count"] for i in instances),
                        "rules": sum(i["rules"] for i in instances)})
    slots = compiled.slots
    return {
        "model": compiled.model.path,
        "main": compiled.main,
        "controllers": controllers,
        "systems": systems,
        "rules": sum(c["rules"] for c in controllers),
        "tunable_slots": len(slots),
        "slots": [{"name": s.name, "kind": s.kind, "value": s.value, "lo": s.lo, "hi": s.hi,
                   "line": s.span.line if s.span else None,
                   "file": s.span.file if s.span else None} for s in slots.slots],
    }


def _print_summary(s: dict[str, Any]) -> None:
    print(f"model {s['model']}  (main: {s['main']})")
    print(f"controllers: {len(s['controllers'])}, {plural(s['rules'], 'rule')}")
    for c in s["controllers"]:
        print(f"  {c['name']:<14} {c['kind']:<7} ({', '.join(c['inputs'])}) -> "
              f"({', '.join(c['outputs'])})  {plural(c['rules'], 'rule')}")
    for g in s["systems"]:
        print(f"system {g['name']}: {plural(g['controllers'], 'controller instance')}, "
              f"{plural(g['rules'], 'rule')}")
        for i in g["instances"]:
            count = f" x{i['count']}" if i["count"] > 1 else ""
            print(f"  {i['name']:<14} {i['controller']}{count}  {plural(i['rules'], 'rule')}")
    print(f"tunable slots: {s['tunable_slots']}")
    kinds: dict[str, int] = {}
    for slot in s["slots"]:
        kinds[slot["kind"]] = kinds.get(slot["kind"], 0) + 1
    for kind, n in kinds.items():
        print(f"  {kind}: {n}")


@command("compile", _compile_options)
def cmd_compile(args: argparse.Namespace) -> int:
    """Check and compile a model; print its controllers, rules and tunable slots."""
    model = load_or_exit(args.model)
    from ..backends.selection import choose

    backend = choose(args.backend)
    compiled = api.compile(model)
    if args.emit and args.emit[0] == "c":
        return _emit_c(args, model, compiled)
    if args.controller is not None or args.precision is not None:
        print("fuzzydsl: error: --controller, --float and --double go with `--emit c DIR`",
              file=sys.stderr)
        return ExitCode.ERROR
    if args.emit:
        kind, *rest = args.emit
        if kind != "python" or len(rest) > 1:
            print("fuzzydsl: error: --emit takes `python` and at most one FILE, or `c` and "
                  "one DIR", file=sys.stderr)
            return ExitCode.ERROR
        args.output = rest[0] if rest else None
        if args.output not in (None, "-"):
            plan_outputs([Wanted("--emit", args.output)],
                         model_reads(model.ir.files, model.path), args.force)
        if backend == "numba":
            from ..backends.numba import emit_numba_source

            main = compiled.main_evaluator()
            source = emit_numba_source(main.plan if isinstance(main, api.CompiledController)
                                       else main)
        else:
            from ..backends.emit_python import emit_module

            source = emit_module(model.path, [c.plan for c in compiled.controllers.values()],
                                 list(compiled.systems.values()), model.slots.names,
                                 [s.value for s in model.slots.slots])
        if args.output in (None, "-"):
            sys.stdout.write(source)
        else:
            write_text_atomic(args.output, source)
            print(f"wrote {args.output}", file=sys.stderr)
        return ExitCode.OK
    s = summary(compiled)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        _print_summary(s)
    return ExitCode.OK


def _emit_c(args: argparse.Namespace, model: LoadedModel,
            compiled: api.CompiledModel) -> int:
    """`compile MODEL --emit c DIR`: NAME.h and NAME.c of the main system or a controller."""
    from ..backends.emit_c import DOUBLE, FLOAT, c_ident, emit_c

    if len(args.emit) != 2:
        print("fuzzydsl: error: --emit c takes one DIR", file=sys.stderr)
        return ExitCode.ERROR
    if args.emit[1] == "-":  # elsewhere '-' is stdout, which cannot hold two files
        print("fuzzydsl: error: --emit c writes NAME.h and NAME.c into a folder, not to "
              "stdout ('-'): give a DIR", file=sys.stderr)
        return ExitCode.ERROR
    folder = Path(args.emit[1])
    if args.controller is not None:
        if args.controller not in compiled.controllers:
            known = ", ".join(compiled.controllers) or "none"
            print(f"fuzzydsl: error: --controller: no controller '{args.controller}' "
                  f"(controllers: {known})", file=sys.stderr)
            return ExitCode.ERROR
        target: Any = compiled.controllers[args.controller].plan
    else:
        main = compiled.main_evaluator()
        target = main.plan if isinstance(main, api.CompiledController) else main
    files = [folder / f"{c_ident(target.name)}.h", folder / f"{c_ident(target.name)}.c"]
    plan_outputs([Wanted("--emit", f) for f in files],
                 model_reads(model.ir.files, model.path), args.force)
    source = emit_c(model.ir, model.path, target, model.slots.names,
                    [s.value for s in model.slots.slots],
                    precision=FLOAT if args.precision == "float" else DOUBLE)
    write_files_atomic([(files[0], source.header.encode("utf-8")),
                        (files[1], source.source.encode("utf-8"))])
    for f in files:
        print(f"wrote {f}", file=sys.stderr)
    return ExitCode.OK


# ---- entry ---------------------------------------------------------------------------


def _load_plugins() -> None:
    """Import the modules that register the other subcommands."""
    import importlib

    for module in ("run", "tune", "evaluate", "review", "formats", "graph",
                   "check", "lsp", "test"):
        try:
            importlib.import_module(f".{module}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__package__}.{module}":
                raise


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line: the command, the problem, where help is.

    (argparse prints the whole usage first, which for `tune` is ten lines above the one that
    matters.) Subcommand parsers are made of the same class.
    """

    def error(self, message: str) -> NoReturn:
        self.exit(ExitCode.ERROR, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    _load_plugins()
    parser = _Parser(
        prog="fuzzydsl", description="A language and compiler for fuzzy inference systems.")
    parser.add_argument("--version", action="version", version=f"fuzzydsl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (setup, _fn) in COMMANDS.items():
        doc = (_fn.__doc__ or "").strip().splitlines()
        p = sub.add_parser(name, help=doc[0] if doc else None)
        setup(p)
    return parser


def _unknown_command(words: Sequence[str]) -> str | None:
    """The error for a first word that is no command, with a suggestion when one is close."""
    first = next((w for w in words if not w.startswith("-")), None)
    if first is None or first in COMMANDS or words.index(first) != 0:
        return None
    hint = did_you_mean(first, [c for c in COMMANDS if c != first])
    listed = ", ".join(sorted(COMMANDS))
    return (f"fuzzydsl: error: unknown command '{first}'"
            + (f"; {hint}" if hint else f"; the commands are {listed}"))


def _subparser(parser: argparse.ArgumentParser, name: str | None) -> argparse.ArgumentParser:
    for action in parser._actions:  # argparse keeps no public map of its subparsers
        if isinstance(action, argparse._SubParsersAction) and name in action.choices:
            return action.choices[name]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (also used by `python -m fuzzydsl`)."""
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    unknown = _unknown_command(words)
    if unknown is not None:
        print(unknown, file=sys.stderr)
        return ExitCode.ERROR
    try:
        args, extra = parser.parse_known_args(words)
        if extra:
            # Said by the subcommand's parser, so the help pointed to is that command's own.
            _subparser(parser, args.command).error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # argparse exits 2 on bad options, 0 on --help
        return int(exc.code or 0)
    if not args.command:
        parser.print_help()
        return ExitCode.ERROR
    _setup, fn = COMMANDS[args.command]
    try:
        return int(fn(args))
    except FuzzyDslError as exc:
        print_diagnostics(exc.diagnostics)
        return ExitCode.ERROR
    except KeyboardInterrupt:
        print("fuzzydsl: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except BrokenPipeError:
        return ExitCode.OK


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
