"""plot: pictures are written (PNG and SVG), atomically; surfaces match the evaluator."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzydsl import api
from fuzzydsl.cli.main import main
from fuzzydsl.review.explain import explain_controller
from fuzzydsl.review.plot import (
    PlotError,
    format_of,
    plot_memberships,
    plot_output_set,
    plot_surface,
    section,
    surface_grid,
    term_curves,
)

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
    for at, message in [
        ("I9=1", "--at I9: controller 'flc_left' has no such input (inputs: I1, I2, I3)"),
        ("I1", "--at 'I1': expected INPUT=NUMBER, e.g. --at d=150"),
        ("I1=nan", "--at 'I1=nan': expected INPUT=NUMBER, e.g. --at d=150"),
    ]:
        assert main(["plot", HIERARCHY, "--what", "surface", "--controller", "flc_left",
                     "--at", at, "-o", str(tmp_path / "x.png")]) == 2
        assert capsys.readouterr().err == f"fuzzydsl plot: error: {message}\n"
    assert main(["plot", TARGET, "--what", "surface", "--at", "d=1", "--at", "phi=0",
                 "-o", str(tmp_path / "x.png")]) == 2
    assert "leave one or two free" in capsys.readouterr().err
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


def test_three_inputs_hold_the_third_at_its_midpoint_and_say_so() -> None:
    model = api.load(HIERARCHY)
    compiled = api.compile(model)
    plan = compiled.controllers["flc_left"].plan
    sec = section(compiled, "flc_left", points=5, model=model.ir)
    mid = 0.5 * (plan.input_lo[2] + plan.input_hi[2])
    assert sec.free == ("I1", "I2") and sec.fixed == {"I3": mid} and sec.midpoints == ("I3",)
    direct = compiled.controllers["flc_left"].evaluate(I1=sec.axes[0][1], I2=sec.axes[1][4],
                                                       I3=mid)["I"][0]
    assert sec.z[1, 4] == pytest.approx(direct, rel=1e-12)
    held = section(compiled, "flc_left", at={"I1": 0.5}, points=5)
    assert held.free == ("I2", "I3") and held.fixed == {"I1": 0.5} and not held.midpoints
    fig = plot_surface(compiled, "flc_left", model=model.ir)
    assert fig.axes[0].get_title() == f"flc_left: I(I1, I2) at I3 = {mid:g} (midpoint)"


def test_one_free_input_draws_the_response_curve_with_units() -> None:
    model = api.load(TARGET)
    compiled = api.compile(model)
    fig = plot_surface(compiled, "target", "VR", at={"phi": 0.25}, model=model.ir)
    (ax,) = fig.axes
    (line,) = ax.get_lines()
    x, y = (np.asarray(v, dtype=float) for v in line.get_data())
    direct = compiled.controllers["target"].evaluate(d=x[7], phi=0.25)["VR"][0]
    assert y[7] == pytest.approx(direct, rel=1e-12)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("d [mm]", "VR [mm/s]")
    assert ax.get_title() == "target: VR(d) at phi = 0.25"


@pytest.mark.parametrize("three_d", [False, True])
def test_surfaces_have_units_and_a_colorbar(three_d: bool) -> None:
    model = api.load(TARGET)
    fig = plot_surface(api.compile(model), "target", "VL", three_d, model=model.ir)
    main_ax, bar = fig.axes
    assert (main_ax.get_xlabel(), main_ax.get_ylabel()) == ("d [mm]", "phi [rad]")
    assert bar.get_ylabel() == "VL [mm/s]"
    if three_d:
        assert main_ax.get_zlabel() == "VL [mm/s]"  # type: ignore[attr-defined]


def test_edge_labels_sit_inside_the_panel() -> None:
    fig = plot_memberships(api.load(TARGET).ir, ["d"])
    (ax,) = fig.axes
    aligned = {t.get_text(): t.get_horizontalalignment() for t in ax.texts}
    assert aligned == {"VS": "left", "S": "center", "M": "center", "L": "center",
                       "VL": "right"}
    fig.canvas.draw()
    box = ax.get_window_extent()
    for t in ax.texts:
        extent = t.get_window_extent()
        assert box.x0 <= extent.x0 and extent.x1 <= box.x1 and extent.y1 <= box.y1


def test_explain_picture_is_the_aggregated_set(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    fixture = ROOT / "tests" / "fixtures" / "valid" / "mamdani.fz"
    model = api.load(fixture)
    compiled = api.compile(model)
    fig = plot_output_set(compiled, "cooler", [33.0], model=model.ir)
    (ax,) = fig.axes
    (filled,) = ax.collections
    want = explain_controller(compiled.controllers["cooler"].plan, [33.0]).output_sets[0]
    top = np.asarray(filled.get_paths()[0].vertices, dtype=float)[:, 1]
    assert float(top.max()) == pytest.approx(want.peak)
    value = compiled.controllers["cooler"].evaluate(temp=33.0)["fan"][0]
    vertical = [line for line in ax.get_lines() if line.get_label() == f"output {value:.4g}"]
    assert len(vertical) == 1
    legend = ax.get_legend()
    assert legend is not None
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[:3] == ["output terms", "HIGH at 0.650", "LOW at 0.350"]
    out = tmp_path / "e.png"
    assert main(["plot", str(fixture), "--what", "explain", "--input", "temp=33",
                 "-o", str(out)]) == 0
    assert out.read_bytes().startswith(PNG_MAGIC)
    other = tmp_path / "other.png"  # an existing -o would be refused before the check
    assert main(["plot", TARGET, "--what", "explain", "--input", "d=1", "--input", "phi=0",
                 "-o", str(other)]) == 2
    assert capsys.readouterr().err.endswith(
        "fuzzydsl plot: error: the model has no Mamdani controller: --what explain draws "
        "output fuzzy sets\n")
    assert main(["plot", str(fixture), "--what", "explain", "-o", str(other)]) == 2
    assert "missing temp" in capsys.readouterr().err
