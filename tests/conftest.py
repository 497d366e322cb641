"""Shared helpers: the fixture folders, a loader of golden pairs, a CLI runner, and the
hypothesis profiles.

Hypothesis profiles (pick one with `--hypothesis-profile NAME`):
- `ci`, chosen when the environment has `CI=true`: derandomized, a fixed example count, no
  example database, so whether a submission passes never depends on luck or on what an
  earlier run found; a failure prints its reproduction blob.
- `dev`, the default elsewhere: random exploration, the failures it finds kept in
  `.hypothesis/` and replayed first next time.
- `campaign`, for bench/fuzz_campaign.py --properties: random, with CAMPAIGN_FACTOR times
  each test's own example count (at least 2000 examples).
No profile has a deadline or the too-slow health check: the machines are shared, and a
timing in a test is a matter of luck (speed goes in bench/).

Where the environment asks for no bytecode files (PYTHONDONTWRITEBYTECODE), the Pythons the
tests start (the docs' commands, the peer) keep theirs in one private temporary folder
(PYTHONPYCACHEPREFIX) instead of recompiling every module at each start, about a second
each; the source folders stay free of `__pycache__` as asked.
"""

from __future__ import annotations

import atexit
import importlib.util
import io
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import pytest
from hypothesis import HealthCheck, settings

FIXTURES = Path(__file__).resolve().parent / "fixtures"
VALID = FIXTURES / "valid"
INVALID = FIXTURES / "invalid"
ROOT = FIXTURES.parents[1]

CI_EXAMPLES = 100
CAMPAIGN_EXAMPLES = 2000
CAMPAIGN_FACTOR = 50
_UNTIMED = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}
settings.register_profile("ci", derandomize=True, max_examples=CI_EXAMPLES, database=None,
                          print_blob=True, **_UNTIMED)
settings.register_profile("dev", derandomize=False, **_UNTIMED)
settings.register_profile("campaign", max_examples=CAMPAIGN_EXAMPLES, derandomize=False,
                          print_blob=True, **_UNTIMED)
settings.load_profile("ci" if os.environ.get("CI", "").lower() in ("true", "1") else "dev")

if os.environ.get("PYTHONDONTWRITEBYTECODE") and not os.environ.get("PYTHONPYCACHEPREFIX"):
    _PYCACHE = tempfile.mkdtemp(prefix="fuzzydsl-tests-pycache-")
    atexit.register(shutil.rmtree, _PYCACHE, ignore_errors=True)
    del os.environ["PYTHONDONTWRITEBYTECODE"]
    os.environ["PYTHONPYCACHEPREFIX"] = _PYCACHE


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under the campaign profile, scale the example counts that tests fix with @settings."""
    if settings.get_current_profile_name() != "campaign":
        return
    for item in items:
        test = getattr(item, "obj", None)
        # hypothesis keeps a test's settings on this attribute (set by @given and @settings).
        own = getattr(test, "_hypothesis_internal_use_settings", None)
        if own is None or getattr(test, "_fuzzydsl_campaign_scaled", False):
            continue
        count = max(CAMPAIGN_EXAMPLES, own.max_examples * CAMPAIGN_FACTOR)
        test._hypothesis_internal_use_settings = settings(  # type: ignore[union-attr]
            own, max_examples=count, database=settings.default.database,
            derandomize=False, **_UNTIMED)
        test._fuzzydsl_campaign_scaled = True  # type: ignore[union-attr]


def fixture_pairs(folder: Path, expected_suffix: str) -> list[tuple[Path, Path]]:
    """Every `NAME.fz` of `folder` beside its `NAME<expected_suffix>`, sorted by name.

    A model without its expected file is a mistake in the fixtures, not a skipped case.
    """
    pairs = []
    for model in sorted(folder.glob("*.fz")):
        expected = model.with_suffix(expected_suffix)
        if not expected.exists():
            raise FileNotFoundError(f"{model.name} has no {expected.name} beside it")
        pairs.append((model, expected))
    return pairs


@dataclass(frozen=True)
class CliRun:
    """What one `fuzzydsl` command did."""

    status: int
    stdout: str
    stderr: str


def run_cli(argv: Sequence[str]) -> CliRun:
    """Run `fuzzydsl.cli.main.main(argv)` in-process, capturing both streams."""
    from fuzzydsl.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main(list(argv))
    return CliRun(status, out.getvalue(), err.getvalue())


def emit_and_import(model: Path, target: Path) -> ModuleType:
    """`fuzzydsl compile MODEL --emit python TARGET`, then TARGET imported as a module."""
    run = run_cli(["compile", str(model), "--emit", "python", str(target)])
    assert run.status == 0, run.stderr
    return import_file(target)


def import_file(path: Path, source: str | None = None) -> ModuleType:
    """The module in `path` (first written with `source` when given), imported by its stem."""
    if source is not None:
        path.write_text(source, encoding="utf-8")
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def points_by_hand(p: Sequence[float], v: float) -> float:
    """A point list (x1, y1, ..., xn, yn) at v, written out: linear between neighbouring
    points, the later point's side at a repeated x, flat outside (fuzzylite's Discrete)."""
    pts = list(zip(p[0::2], p[1::2], strict=True))
    if v < pts[0][0]:
        return pts[0][1]
    k = max(i for i, (px, _) in enumerate(pts) if px <= v)
    if k == len(pts) - 1:
        return pts[k][1]
    (xa, ya), (xb, yb) = pts[k], pts[k + 1]
    return ya + (yb - ya) * (v - xa) / (xb - xa)


def one_output_per_term(terms: Mapping[str, tuple[str, Sequence[float]]]) -> str:
    """A model over x in [0, 10] with one output per term (`weighted_sum` of a consequent 1):
    each output `yNAME` is then that term's membership."""
    lines = "\n".join(f"  {t} = {shape}({', '.join(repr(v) for v in params)})"
                      for t, (shape, params) in terms.items())
    outs = "\n".join(f"output y{t} [0, 1]" for t in terms)
    rules = "\n".join(f"    if x is {t} then y{t} = 1" for t in terms)
    ys = ", ".join(f"y{t}" for t in terms)
    return (f"input x [0, 10] {{\n{lines}\n}}\n{outs}\n\ncontroller c(x) -> ({ys}) {{\n"
            f"  defuzzify weighted_sum\n  default 0\n  rules {{\n{rules}\n  }}\n}}\n")
