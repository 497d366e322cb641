"""The calibrated and tuned hierarchies reproduce the J values docs/reproduction.md reports
(`fuzzydsl run --json`, to 1e-9 mm), and the claims made for them hold on their own runs."""

from __future__ import annotations

import json
from typing import Any

import pytest
from conftest import ROOT, run_cli

# `fuzzydsl run MODEL --json` on models/scenarios/paper.yaml, full precision (mm).
CALIBRATED = {"ix-1": 393.640194905867, "ix-2": 463.8744581943413, "ix-3": 346.4681504018752,
              "x-1": 476.3190296164923, "x-2": 520.8801640263026, "x-3": 439.4903220309665,
              "x-4": 503.5141057895447}


def _run(model: str) -> dict[str, dict[str, Any]]:
    run = run_cli(["run", str(ROOT / model), "--json"])
    assert run.status == 0, run.stderr
    return {r["name"]: r for r in json.loads(run.stdout)["scenarios"]}


def test_the_calibrated_model_reproduces_its_documented_J_within_3_percent() -> None:
    rows = _run("models/khepera_calibrated.fz")
    assert rows.keys() == CALIBRATED.keys()
    for name, r in rows.items():
        assert r["reached"] and not r["collided"], name
        assert r["J"] == pytest.approx(CALIBRATED[name], abs=1e-9), name
        before = r["paper_J_before"]
        assert abs(r["J"] - before) / before < 0.03, name  # the calibration's goal


# models/variants/best, the same way (docs/reproduction.md, section 7).
BEST = {"ix-1": 366.68876269560667, "ix-2": 435.2643411626734, "ix-3": 328.3984699740433,
        "x-1": 436.1500270812236, "x-2": 457.2536595019684, "x-3": 396.6993123498507,
        "x-4": 436.336406929607}


def test_the_best_model_reproduces_its_documented_J_and_its_claims_hold() -> None:
    rows = _run("models/variants/best/khepera_calibrated.fz")
    assert rows.keys() == BEST.keys()
    for name, r in rows.items():
        assert r["reached"] and not r["collided"], name
        assert r["J"] == pytest.approx(BEST[name], abs=1e-9), name
        assert r["min_clearance"] >= 5.0, name
    # The claims of the docs: the paper's "after" beaten on all seven, and a mean
    # J / shortest of at most 1.03 (the ratio recomputed from J and the yardstick).
    below = {n for n, r in rows.items() if r["J"] <= r["paper_J_after"]}
    assert below == set(BEST)
    ratios = [r["J"] / r["J_shortest"] for r in rows.values()]
    assert sum(ratios) / len(ratios) <= 1.03
