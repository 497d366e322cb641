"""`fuzzydsl check`: static analysis of a model's rule bases (fuzzydsl/analysis)."""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

from .. import api
from ..analysis import THRESHOLD, Report, analyse
from ..lang.diagnostics import Diagnostic, Severity
from ..lang.wording import plural
from .args import fraction
from .main import ExitCode, command, json_text, load_or_exit, print_diagnostics


def _check_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="the .fz model file")
    p.add_argument("--strict", action="store_true",
                   help="report the findings as errors and exit 2 when there is any")
    p.add_argument("--json", action="store_true",
                   help="print the findings and the figures behind them as JSON")
    p.add_argument("--threshold", type=fraction(), default=THRESHOLD, metavar="X",
                   help=f"warn where the total firing strength falls below X (default "
                   f"{THRESHOLD:g})")
    p.add_argument("--all-files", action="store_true",
                   help="report unused declarations of imported files too (by default only "
                   "the root file's: a library may offer more than one model uses)")


def _diag_json(d: Diagnostic) -> dict[str, Any]:
    s = d.span
    return {"severity": d.severity.value, "code": d.code, "message": d.message,
            "hint": d.hint, "file": s.file if s else None, "line": s.line if s else None,
            "column": s.column if s else None}


def _summary(model: str, report: Report) -> list[str]:
    lines = [f"check {model}"]
    for c in report.completeness:
        how = "exact" if c["exact"] else f"sampled, {c['samples']} points"
        at = ", ".join(f"{k} = {v:.4g}" for k, v in c["at"].items()) or "everywhere"
        lines.append(f"  controller '{c['controller']}' ({', '.join(c['outputs'])}): least total "
                     f"firing strength {c['minimum']:.4g} at {at} ({how})")
    for b in report.bounds:
        lo, hi = b["sampled"]
        lines.append(f"  {b['owner']} output {b['output']}: within [{b['lo']:.4g}, "
                     f"{b['hi']:.4g}] (sampled [{lo:.4g}, {hi:.4g}]), universe "
                     f"[{b['universe'][0]:.4g}, {b['universe'][1]:.4g}]")
    return lines


@command("check", _check_options)
def cmd_check(args: argparse.Namespace) -> int:
    """Analyse a model's rule bases: conflicts, unused names, completeness, bounds."""
    model = load_or_exit(args.model)
    report = analyse(api.compile(model), args.threshold, args.all_files)
    diags = report.diagnostics
    if args.strict:  # notes stay notes: they describe, they find nothing wrong
        diags = [d if d.severity is Severity.NOTE else replace(d, severity=Severity.ERROR)
                 for d in diags]
    found = [d for d in diags if d.severity is not Severity.NOTE]
    if args.json:
        print(json_text({"model": model.path, "diagnostics": [_diag_json(d) for d in diags],
                         "completeness": report.completeness, "bounds": report.bounds,
                         "monotonicity": report.monotonicity}))
    else:
        print_diagnostics(diags, model.sources)
        print("\n".join(_summary(model.path, report)))
        what = "error" if args.strict else "warning"
        notes = len(diags) - len(found)
        print(", ".join([plural(len(found), what)] * bool(found)
                        + [plural(notes, "note")] * bool(notes)) or "no findings")
    return ExitCode.ERROR if args.strict and found else ExitCode.OK
