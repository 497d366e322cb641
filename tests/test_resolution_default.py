"""A Mamdani output without `resolution N` is discretised at DEFAULT_RESOLUTION points."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fuzzydsl import api
from fuzzydsl.cli.main import main
from fuzzydsl.lang.ir import DEFAULT_RESOLUTION

MODEL = """\
input x [0, 1] {
  A B = tri_partition()
}
output y [0, 1]{resolution} {
  LO HI = tri_partition()
}

controller k(x) -> (y) {
  kind mamdani
  default 0
  rules {
    if x is A then y is LO
    if x is B then y is HI
  }
}
"""


def _compiled(tmp_path: Path, name: str, resolution: str) -> api.CompiledModel:
    path = tmp_path / name
    path.write_text(MODEL.replace("{resolution}", resolution))
    return api.compile(api.load(path))


def test_the_default_is_an_explicit_resolution_100(tmp_path: Path) -> None:
    assert DEFAULT_RESOLUTION == 100
    bare = _compiled(tmp_path, "bare.fz", "")
    given = _compiled(tmp_path, "given.fz", " resolution 100")
    grid = bare.controllers["k"].plan.out_grid[0]
    assert grid.size == 100 and grid[0] == 0.005 and grid[-1] == 0.995
    x = np.linspace(-0.1, 1.1, 57)[:, None]
    np.testing.assert_array_equal(bare.controllers["k"].evaluate_array(x),
                                  given.controllers["k"].evaluate_array(x))


def test_export_writes_the_default(tmp_path: Path) -> None:
    path = tmp_path / "bare.fz"
    path.write_text(MODEL.replace("{resolution}", ""))
    out = tmp_path / "bare.fll"
    assert main(["export", str(path), "-o", str(out)]) == 0
    assert "  defuzzifier: Centroid 100\n" in out.read_text()
