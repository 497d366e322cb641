"""`fuzzydsl graph`: DOT text and pictures of the hierarchy (Fig. 9)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import ArrowStyle
from matplotlib.text import Annotation

from fuzzydsl.api import load
from fuzzydsl.cli.main import main
from fuzzydsl.review.graph_draw import figure, layout, picture

HIERARCHY = Path(__file__).resolve().parents[1] / "models" / "khepera_hierarchy.fz"


def test_dot_collapsed_has_one_sensor_node(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["graph", str(HIERARCHY), "--format", "dot"]) == 0
    dot = capsys.readouterr().out
    assert dot.startswith('digraph "khepera" {')
    assert '"inst:sensor" [label="sensor\\nsensor x8", shape=box];' in dot
    assert '"inst:sensor" -> "inst:left" [label="I0"];' in dot
    assert '"inst:free" -> "sig:VR" [label="ItR"];' in dot
    assert '"in:d_o" -> "inst:sensor" [label="d_o"];' in dot


def test_dot_expanded_wires_each_sensor(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["graph", str(HIERARCHY), "--format", "dot", "--expand"]) == 0
    dot = capsys.readouterr().out
    for i in range(1, 9):
        assert f'"in:d_o[{i}]" -> "inst:sensor[{i}]"' in dot
    assert '"inst:sensor[3]" -> "inst:left" [label="I0"];' in dot
    assert '"inst:sensor[4]" -> "inst:left"' not in dot  # C4 feeds FLC 10, not FLC 9
    assert '"inst:sensor[4]" -> "inst:right" [label="I0"];' in dot


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_picture_files(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"g{suffix}"
    assert main(["graph", str(HIERARCHY), "-o", str(out)]) == 0
    data = out.read_bytes()
    assert data.startswith(b"\x89PNG") if suffix == ".png" else b"<svg" in data[:2000]


def test_model_without_system_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    target = HIERARCHY.parent / "target_flc.fz"
    assert main(["graph", str(target), "--format", "dot"]) == 2
    assert "no system to draw" in capsys.readouterr().err


def _segment_distance(p: tuple[float, float], a: tuple[float, float],
                      b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def test_edges_pass_between_the_boxes_they_do_not_join() -> None:
    pic = picture(load(HIERARCHY).ir, "khepera")
    lay = layout(pic)
    assert set(lay.routes) == {(s, d) for s, d, _ in pic.edges}
    for (src, dst), points in lay.routes.items():
        assert points[0] == lay.pos[src] and points[-1] == lay.pos[dst]
        # One point per layer: a long edge bends at each layer it crosses, between nodes.
        assert [x for x, _ in points] == [lay.pos[src][0] + 3.0 * k
                                          for k in range(len(points))]
        for node, centre in lay.pos.items():
            if node in (src, dst):
                continue
            for a, b in itertools.pairwise(points):
                assert _segment_distance(centre, a, b) > 0.3, (src, dst, node)


def test_arrows_end_on_the_box_edges() -> None:
    pic = picture(load(HIERARCHY).ir, "khepera")
    lay = layout(pic)
    fig = figure(pic)
    fig.canvas.draw()
    (ax,) = fig.axes
    boxes = {}
    for t in ax.texts:
        patch = t.get_bbox_patch()
        if patch is not None and tuple(t.get_position()) in lay.pos.values():
            boxes[tuple(t.get_position())] = patch.get_window_extent()
    heads = [(a, a.arrow_patch) for a in ax.texts
             if isinstance(a, Annotation) and a.arrow_patch is not None
             and isinstance(a.arrow_patch.get_arrowstyle(), ArrowStyle.CurveFilledB)]
    assert len(heads) == len(lay.routes)
    for a, arrow in heads:
        box = boxes[tuple(a.xy)]
        cx, cy = (box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2
        vertices = np.asarray(arrow.get_path().vertices, dtype=float)
        tip = min(vertices, key=lambda v: math.dist(v, (cx, cy)))
        # Outside the box, and within 5 px of it (the 1 pt shrink, the rounded corners).
        outside = max(box.x0 - tip[0], tip[0] - box.x1, box.y0 - tip[1], tip[1] - box.y1)
        assert 0.0 <= outside < 5.0
