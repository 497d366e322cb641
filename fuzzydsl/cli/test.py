"""`fuzzydsl test`: check the `expect` statements of models; print failures, write JUnit XML."""

from __future__ import annotations

import argparse
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from .. import api
from ..analysis.expectations import Result, Settings, broken_by, evaluate_expectations
from ..files.atomic import write_text_atomic
from ..files.outputs import PathLike, Wanted, model_reads, plan_outputs
from ..lang import expect_ir as x
from ..lang.checks.expectations import run_file
from ..lang.diagnostics import Diagnostic, FuzzyDslError, SourceCache, render, render_all
from ..lang.loader import display_path
from ..lang.wording import plural
from .args import count
from .main import ExitCode, command, print_diagnostics

MAX_SAMPLES = 1_000_000


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("models", nargs="+", metavar="MODEL", help="the .fz model files")
    p.add_argument("--junit", metavar="FILE", help="also write the results as JUnit XML")
    p.add_argument("--force", action="store_true", help="overwrite an existing --junit file")
    p.add_argument("--seed", type=count(0), default=0, metavar="N",
                   help="seed of the random points a property is checked at (default 0)")
    # Capped: every point is evaluated in one batch, and 10^14 of them once ended in NumPy's
    # MemoryError (a million take some 14 s on models/paper_expectations.fz).
    p.add_argument("--samples", type=count(0, MAX_SAMPLES), default=Settings.random, metavar="N",
                   help=f"random points per property, beside the grid (at most {MAX_SAMPLES:,})")


@dataclass
class ModelRun:
    """One model's results, or the errors that stopped it loading."""

    path: str
    results: list[Result] = field(default_factory=list)
    errors: list[Diagnostic] = field(default_factory=list)
    sources: SourceCache = field(default_factory=SourceCache)
    seconds: float = 0.0


def _line(r: Result) -> str:
    span = r.expectation.span
    where = f"{span.file}:{span.line}" if span else "?"
    label = {"passed": "passed", "failed": "FAILED", "error": "ERROR"}[r.status]
    checked = f" ({r.checked})" if r.checked else ""
    return f"{where}: {label}: {r.text}{checked}"


def junit_xml(runs: list[ModelRun]) -> str:
    """The results as JUnit XML: a test suite per model, a test case per expectation."""
    suites = ET.Element("testsuites", name="fuzzydsl test")
    totals = {"tests": 0, "failures": 0, "errors": 0}
    for run in runs:
        suite = ET.SubElement(suites, "testsuite", name=run.path)
        counts = {"tests": 0, "failures": 0, "errors": 0}
        if run.errors:
            case = ET.SubElement(suite, "testcase", classname=run.path, name="load the model")
            error = ET.SubElement(case, "error", message=run.errors[0].message, type="error")
            error.text = render_all(run.errors, run.sources)
            counts["tests"] += 1
            counts["errors"] += 1
        for r in run.results:
            span = r.expectation.span
            attrs = {"classname": run.path, "name": r.text, "time": f"{r.seconds:.3f}"}
            if span is not None:
                attrs |= {"file": span.file, "line": str(span.line)}
            case = ET.SubElement(suite, "testcase", attrs)
            counts["tests"] += 1
            found = r.errors or r.failures
            if found:
                tag = "error" if r.errors else "failure"
                counts["errors" if r.errors else "failures"] += 1
                node = ET.SubElement(case, tag, message=found[0].message,
                                     type=found[0].code)
                node.text = "\n".join(render(d, run.sources) for d in found)
        for k, v in counts.items():
            suite.set(k, str(v))
            totals[k] += v
        suite.set("time", f"{run.seconds:.3f}")
    for k, v in totals.items():
        suites.set(k, str(v))
    ET.indent(suites)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(suites, "unicode") + "\n"


def _reads(models: list[str], loaded: dict[str, api.LoadedModel]) -> dict[PathLike, str]:
    """Every file the run reads: the models, their imports, the scenario files."""
    reads: dict[PathLike, str] = {m: "the model" for m in models}
    for model in loaded.values():
        reads |= model_reads(model.ir.files, model.path)
        for e in model.ir.expectations:
            if isinstance(e, x.RunExpectation) and e.span is not None:
                found = run_file(e.path, e.span.file)
                if found is not None:
                    reads[found] = "the scenario file"
    return reads


def _tally(results: list[Result], broken: bool) -> str:
    """`3 expectations: 2 passed, 1 failed` (or why there is nothing to count)."""
    if broken:
        return "did not load"
    by = {s: sum(r.status == s for r in results) for s in ("passed", "failed", "error")}
    parts = [f"{by['passed']} passed"] + [f"{by['failed']} failed"] * bool(by["failed"]) \
        + [f"{by['error']} could not be evaluated"] * bool(by["error"])
    return f"{plural(len(results), 'expectation')}: {', '.join(parts)}"


@command("test", _options)
def cmd_test(args: argparse.Namespace) -> int:
    """Check the expectations written in models (`expect`); exit 1 when one fails."""
    runs: list[ModelRun] = []
    loaded: dict[str, api.LoadedModel] = {}
    for path in args.models:
        try:
            model = api.load(path)
        except FuzzyDslError as exc:
            runs.append(ModelRun(display_path(Path(path)), errors=exc.diagnostics))
            continue
        print_diagnostics(model.warnings, model.sources)
        loaded[path] = model
        runs.append(ModelRun(model.path, sources=model.sources))
    if args.junit:
        plan_outputs([Wanted("--junit", args.junit)], _reads(args.models, loaded), args.force)
    settings = Settings(random=args.samples, seed=args.seed)
    for path, run in zip(args.models, runs, strict=True):
        if run.errors:
            print_diagnostics(run.errors, run.sources)
            continue
        started = time.monotonic()
        try:
            run.results = evaluate_expectations(api.compile(loaded[path]), settings)
        except FuzzyDslError as exc:
            run.errors = exc.diagnostics
            print_diagnostics(run.errors, run.sources)
            continue
        run.seconds = time.monotonic() - started
        for r in run.results:
            print(_line(r))
            for d in r.failures + r.errors:
                print(render(d, run.sources))
    results = [r for run in runs for r in run.results]
    by = {s: sum(r.status == s for r in results) for s in ("passed", "failed", "error")}
    broken = sum(bool(run.errors) for run in runs)
    for run in runs if len(runs) > 1 else []:
        print(f"{run.path}: {_tally(run.results, bool(run.errors))}")
    print(f"{_tally(results, False)}"
          + (f"; {plural(broken, 'model')} did not load" if broken else ""))
    if args.junit:
        write_text_atomic(args.junit, junit_xml(runs))
        print(f"wrote {args.junit}", file=sys.stderr)
    if broken or by["error"]:
        return ExitCode.ERROR
    return ExitCode.FAILED if by["failed"] else ExitCode.OK



def refuse_tuned(model: api.LoadedModel, texts: dict[str, str], ignore: bool) -> bool:
    """Whether `tune` must not write the tuned files `texts`: they break an expectation of
    the model (each failure printed), and --ignore-expectations was not given."""
    if ignore or not model.ir.expectations:
        return False
    broken = broken_by(model, texts)
    if not broken:
        return False
    sources = SourceCache()
    for f, t in texts.items():
        sources.add(f, t)
    print_diagnostics(broken, sources)
    print(f"fuzzydsl: the tuned model breaks {plural(len(broken), 'expectation')} of "
          f"{model.path}; nothing written (--ignore-expectations writes it anyway)",
          file=sys.stderr)
    return True
