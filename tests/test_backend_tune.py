"""`tune` with the same seed reaches the same best individual on both backends."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from fuzzydsl.backends.selection import numba_available
from fuzzydsl.cli.main import main

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(not numba_available(),
                                reason="numba is not installed (pip install '.[fast]')")

SCENARIOS = """
defaults: {t_max: 30}
scenarios:
  - {name: ahead, start: [0, 0], heading: 0, target: [250, 150]}
  - {name: behind, start: [0, 0], heading: pi, target: [200, -50], obstacles: [[100, 60]]}
"""


def test_same_seed_same_best_on_numpy_and_numba(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    # Run from inside the copy: the numba kernels' comments name each rule's file as seen
    # from the working folder, so the same relative name keeps one cached kernel for
    # every test (and session) instead of compiling anew for each temporary folder.
    monkeypatch.chdir(tmp_path)
    shutil.copy(ROOT / "models" / "khepera_hierarchy.fz", tmp_path)
    shutil.copy(ROOT / "models" / "target_flc.fz", tmp_path)
    shutil.copytree(ROOT / "models" / "rules", tmp_path / "rules")
    (tmp_path / "s.yaml").write_text(SCENARIOS)
    outs = {}
    for backend in ("numpy", "numba"):
        report = tmp_path / f"{backend}.json"
        assert main(["tune", str(tmp_path / "khepera_hierarchy.fz"), "--scenarios",
                     str(tmp_path / "s.yaml"), "--generations", "2", "--population", "4",
                     "--seed", "3", "--backend", backend, "--slots", "VR[S,*", "VL[S,*",
                     "-o", str(tmp_path / backend / "k.fz"), "--report", str(report)]) == 0
        outs[backend] = json.loads(report.read_text())
    tuned = {b: (tmp_path / b / "rules" / "velocity.fz").read_text() for b in outs}
    assert tuned["numpy"] == tuned["numba"]
    assert outs["numpy"]["best_fitness"] == pytest.approx(outs["numba"]["best_fitness"],
                                                          rel=1e-9)
    for a, b in zip(outs["numpy"]["scenarios"], outs["numba"]["scenarios"], strict=True):
        assert (a["reached"], a["collided"]) == (b["reached"], b["collided"])
        assert a["J_after"] == pytest.approx(b["J_after"], rel=1e-9)
