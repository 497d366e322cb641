"""plot: pictures are written (PNG and SVG), atomically; surfaces match the evaluator."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzydsl import api
from fuzzydsl.cli import main
from fuzzydsl.plot import PlotError, format_of, surface_grid, term_curves

ROOT = Path(__file__).resolve().parent.parent
TARGET = str(ROOT / "models" / "target_flc.fz")
HIERARCHY = str(ROOT / "models" / "khepera_hierarchy.fz")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("what", ["mf", "surface"])
def test_png_and_svg_are_written(tmp_path: Path, what: str) -> None:
    png, svg = tmp_path / "a.png", tmp_path / "a.svg"
    assert main(["plot", TARGET, "--what", what, "-o", str(png)]) == 0
    assert main(["plot", TARGET, "--what", what, "-o", str(svg)]) == 0
    assert png.read_bytes().startswith(PNG_MAGIC) and png.stat().st_size > 10_000
    text = svg.read_text()
    assert "<svg" in text and text.rstrip().endswith("</svg>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "a.svg"]


def test_existing_picture_is_replaced_with_force_only(tmp_path: Path) -> None:
    out = tmp_path / "s.png"
    out.write_bytes(b"old")
    args = ["plot", TARGET, "--what", "surface", "--3d", "--output", "VL", "-o", str(out)]
    assert main(args) == 2
    assert out.read_bytes() == b"old"
    assert main([*args, "--force"]) == 0
    assert out.read_bytes().startswith(PNG_MAGIC)


def test_graph_is_delegated(tmp_path: Path) -> None:
    out = tmp_path / "g.svg"
    assert main(["plot", HIERARCHY, "--what", "graph", "-o", str(out)]) == 0
    assert "<svg" in out.read_text()
    assert main(["plot", TARGET, "--what", "graph", "-o", str(out), "--force"]) == 2


def test_bad_requests(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plot", TARGET, "-o", str(tmp_path / "x.jpg")]) == 2
    assert "must be a .png or .svg" in capsys.readouterr().err
    assert main(["plot", HIERARCHY, "--what", "surface", "--controller", "flc_left",
                 "-o", str(tmp_path / "x.png")]) == 2
    assert "needs exactly 2" in capsys.readouterr().err
    assert main(["plot", TARGET, "--variable", "nope", "-o", str(tmp_path / "x.png")]) == 2
    assert not list(tmp_path.iterdir())
    with pytest.raises(PlotError):
        format_of("a.pdf")


def test_curves_are_the_membership_functions() -> None:
    var = api.load(TARGET).ir.variables["phi"]
    x, curves = term_curves(var, points=7)
    assert x[0] == pytest.approx(-math.pi / 2) and x[-1] == pytest.approx(math.pi / 2)
    z = next(t for t in var.terms if t.name == "Z")
    assert z.shape == "gauss"
    centre, sigma = (p.value for p in z.params)
    expected = [math.exp(-(((v - centre) / sigma) ** 2)) for v in x]
    assert curves["Z"] == pytest.approx(expected, rel=1e-12)


def test_surface_is_the_controller_output() -> None:
    compiled = api.compile(api.load(TARGET))
    x1, x2, z, out = surface_grid(compiled, "target", "VL", points=5)
    assert out == "VL"
    direct = compiled.controllers["target"].evaluate(d=x1[3], phi=x2[1])["VL"][0]
    assert z[3, 1] == pytest.approx(direct, rel=1e-12)
    assert np.all(np.isfinite(z))
