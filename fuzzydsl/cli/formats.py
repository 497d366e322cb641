"""`fuzzydsl export` and `fuzzydsl import`: FLL, MATLAB FIS and IEC 61131-7 FCL."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from ..files.atomic import write_text_atomic
from ..files.outputs import Wanted, model_reads, plan_outputs
from ..formats import FORMATS, FormatError, export_engine, format_of, import_model, writer_for
from ..formats.engine import Engine
from ..lang.loader import Unreadable, read_source, why_unreadable
from .main import ExitCode, command, load_or_exit

LOST = {
    "fis": "FIS stores no output resolution and no value for when no rule fires: MATLAB "
           "and fuzzylite use their own (fuzzylite: 100 midpoints, NaN)",
    "fcl": "FCL stores no output resolution: fuzzylite reads it as 100 midpoints",
}


def _export_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--to", choices=FORMATS, help="the format (default: from -o's extension)")
    p.add_argument("-o", "--output", help="the file to write (default: stdout)")
    p.add_argument("--controller", help="the controller to export (when the model has several)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")


def _to_stdout(path: str | None) -> bool:
    return path is None or path == "-"


def _write(path: str | None, text: str) -> int:
    """Print or write an output already checked by `plan_outputs`."""
    if path is None or _to_stdout(path):
        sys.stdout.write(text)
        return ExitCode.OK
    write_text_atomic(path, text)
    print(f"wrote {path}", file=sys.stderr)
    return ExitCode.OK


def _notes(engine: Engine, fmt: str, text: str) -> None:
    mamdani = any(engine.kind_of(v) == "mamdani" for v in engine.outputs)
    if fmt in LOST and (mamdani or fmt == "fis"):
        print(f"fuzzydsl: note: {LOST[fmt]}", file=sys.stderr)
    extension = fuzzylite_extension(fmt, text)
    if extension is not None:
        print(f"fuzzydsl: note: {extension}", file=sys.stderr)


# What only fuzzylite (and fuzzydsl) reads in a written file (docs/formats.md, 3, 4, 6.1).
_FIS_STANDARD = re.compile(r"'(trimf|trapmf|gaussmf|gauss2mf|gbellmf|sigmf|dsigmf|psigmf|"
                           r"pimf|smf|zmf|constant|linear)'")
_FIS_METHODS = {"AndMethod": ("min", "prod"), "OrMethod": ("max", "probor"),
                "ImpMethod": ("min", "prod"), "AggMethod": ("max", "sum", "probor")}
_FCL_KIND = re.compile(r"^\s*TERM \S+ := ([A-Za-z]\w*)", re.M)
_FCL_NORM = re.compile(r"^\s*(AND|OR|ACT|ACCU) : (\w+);", re.M)
_FCL_STANDARD_NORMS = ("MIN", "PROD", "BDIF", "MAX", "ASUM", "BSUM")


def fuzzylite_extension(fmt: str, text: str) -> str | None:
    """A note naming the fuzzylite extensions a FIS or FCL text uses, or None."""
    if fmt == "fis":
        used = [m.group(1) for m in re.finditer(r"^MF\d+='[^']*':'([^',]*)", text, re.M)
                if not _FIS_STANDARD.fullmatch(f"'{m.group(1)}'")]
        used += [f"{key}='{value}'" for key, allowed in _FIS_METHODS.items()
                 for value in re.findall(rf"^{key}='([^']*)'", text, re.M)
                 if value not in allowed]
        used += ["Type='tsukamoto'"] if "Type='tsukamoto'" in text else []
        # a fraction on an output index: a hedge on the conclusion (fuzzylite's; MATLAB
        # reads the index as an integer)
        rules = text.partition("[Rules]")[2]
        if re.search(r",[^(]*\d\.\d", rules):
            used.append("hedged conclusions")
        reader = "MATLAB does not read them"
    elif fmt == "fcl":
        used = sorted({m.group(1) for m in _FCL_KIND.finditer(text)})
        used += [f"{m.group(1)} : {m.group(2)}" for m in _FCL_NORM.finditer(text)
                 if m.group(2) not in _FCL_STANDARD_NORMS]
        used += ["LOCK : RANGE"] if re.search(r"^\s*LOCK : RANGE;", text, re.M) else []
        reader = "the IEC 61131-7 standard and jFuzzyLogic do not have them"
    else:
        return None
    if not used:
        return None
    shown = ", ".join(dict.fromkeys(used))
    return f"written with fuzzylite's extensions ({shown}), which fuzzylite reads; {reader}"


@command("export", _export_options)
def cmd_export(args: argparse.Namespace) -> int:
    """Write one controller as FLL, FIS or FCL."""
    model = load_or_exit(args.model)
    if not _to_stdout(args.output):
        plan_outputs([Wanted("-o", args.output)], model_reads(model.ir.files, model.path),
                     args.force)
    try:
        fmt = args.to or (format_of(args.output) if args.output not in (None, "-") else None)
        if fmt is None:
            print("fuzzydsl: error: name the format with --to (fll, fis, fcl)", file=sys.stderr)
            return ExitCode.ERROR
        engine = export_engine(model, args.controller, fmt)
        text = writer_for(fmt)(engine)
    except FormatError as exc:
        raise exc.as_fuzzydsl_error() from None
    _notes(engine, fmt, text)
    return _write(args.output, text)


def _import_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="the .fll, .fis or .fcl file")
    p.add_argument("-o", "--output", required=True, help="the .fz model to write")
    p.add_argument("--from", dest="fmt", choices=FORMATS,
                   help="the format (default: from the file's extension)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")


def _read_input(file: str) -> str | None:
    """The text of the file to import, or None after one line saying why not (a pipe or
    device is never read: it could block for ever)."""
    why = None
    try:
        data = read_source(Path(file))
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        why = f"not UTF-8 text (line {line}, byte {exc.start + 1})"
    except (Unreadable, OSError) as exc:
        why = why_unreadable(exc)
    print(f"fuzzydsl: error: cannot read '{file}': {why}", file=sys.stderr)
    return None


@command("import", _import_options)
def cmd_import(args: argparse.Namespace) -> int:
    """Write a .fz model from an FLL, FIS or FCL file."""
    out = Path(args.output)
    if not _to_stdout(args.output):
        plan_outputs([Wanted("-o", out)], {args.file: "the input file"}, args.force)
    text = _read_input(args.file)
    if text is None:
        return ExitCode.ERROR
    try:
        fz = import_model(args.file, args.fmt, text=text, out_path=out)
    except FormatError as exc:
        raise exc.as_fuzzydsl_error() from None
    return _write(str(out), fz)
