"""Every backend takes a shape's formula from its registry entry, never from its position.

A scratch shape (`scratch_ramp`) is registered at the front of the registry, which shifts every
built-in shape's position; each backend must still evaluate every shape as its formula
says (the numba writer once picked formulas by position, and a `gauss` term then computed
`gauss_sd`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import import_file, one_output_per_term, points_by_hand

import fuzzydsl
from fuzzydsl.backends.emit_python import emit_module
from fuzzydsl.backends.selection import numba_available
from fuzzydsl.lang.membership import SHAPES, Shape, _ordered
from fuzzydsl.lang.operators import Defuzzifier, TNorm

Array = np.ndarray


def scratch_ramp(x: Array, a: Array, b: Array) -> Array:
    """0 below a, 1 above b, linear between."""
    return np.clip((x - a) / (b - a), 0.0, 1.0)


RAMP = Shape("scratch_ramp", 99, ("a", "b"), scratch_ramp, (_ordered("ab"),), "linear from a to b",
             "{mu} = _clamp(({x} - {a}) / ({b} - {a}), 0.0, 1.0)")

TERMS = {  # term name: (shape, parameters)
    "G": ("gauss", (5.0, 2.0)),
    "GS": ("gauss_sd", (5.0, 2.0)),
    "TR": ("tri", (1.0, 4.0, 8.0)),
    "TP": ("trap", (0.0, 2.0, 5.0, 9.0)),
    "B": ("bell", (2.0, 2.0, 5.0)),
    "S": ("sigmoid", (1.5, 5.0)),
    "P": ("singleton", (5.0,)),
    "R": ("rect", (3.0, 7.0)),
    "RA": ("scratch_ramp", (2.0, 8.0)),
    # a point list (variadic: its row is padded to the longest), and fuzzylite 8's arcs
    "PL": ("points", (1.0, 0.0, 3.0, 1.0, 3.0, 0.5, 6.0, 0.25, 8.0, 0.0)),
    "PS": ("points", (2.0, 1.0, 7.0, 0.0)),
    "AR": ("arc", (6.0, 2.0)),
    "SE": ("semi_ellipse", (3.0, 9.0)),
}


def _by_hand(name: str, x: Array) -> Array:
    """Each shape's membership, written out independently of fuzzydsl."""
    shape, p = TERMS[name]
    if shape == "gauss":
        return np.exp(-(((x - p[0]) / p[1]) ** 2))
    if shape == "gauss_sd":
        return np.exp(-((x - p[0]) ** 2) / (2 * p[1] ** 2))
    if shape in ("tri", "trap"):
        a, b, c, d = p if shape == "trap" else (p[0], p[1], p[1], p[2])
        return np.array([0.0 if v <= a or v >= d else 1.0 if b <= v <= c
                         else (v - a) / (b - a) if v < b else (d - v) / (d - c) for v in x])
    if shape == "bell":
        return 1.0 / (1.0 + np.abs((x - p[2]) / p[0]) ** (2 * p[1]))
    if shape == "sigmoid":
        return 1.0 / (1.0 + np.exp(-p[0] * (x - p[1])))
    if shape == "singleton":
        return (x == p[0]).astype(float)
    if shape == "rect":
        return ((x >= p[0]) & (x <= p[1])).astype(float)
    if shape == "points":
        return np.array([points_by_hand(p, v) for v in x])
    if shape == "arc":  # a circle of radius |e - s| about (e, 0); 1 past e
        s, e = p
        return np.array([1.0 if (v - e) * (e - s) > 0 else 0.0 if (v - s) * (e - s) < 0
                         else math.sqrt((e - s) ** 2 - (v - e) ** 2) / abs(e - s) for v in x])
    if shape == "semi_ellipse":
        s, e = p
        c, r = (s + e) / 2, (e - s) / 2
        return np.array([math.sqrt(r * r - (v - c) ** 2) / r if s <= v <= e else 0.0
                         for v in x])
    return np.clip((x - p[0]) / (p[1] - p[0]), 0.0, 1.0)


def _model_text() -> str:
    """One output per term, `weighted_sum` with consequent 1: each output is the membership."""
    return one_output_per_term(TERMS)


@pytest.fixture(scope="module")
def ramp_first() -> Iterator[fuzzydsl.CompiledController]:
    """The test model compiled with `ramp` registered before every built-in shape (for the
    module's tests: a backend reads the registry when it writes or runs code)."""
    with SHAPES.extended(RAMP, first=True):
        assert next(iter(SHAPES)) == "scratch_ramp"
        yield fuzzydsl.compile(fuzzydsl.load("shapes.fz", text=_model_text())).controller()


XS = np.concatenate([np.linspace(-1.0, 11.0, 241), [2.0, 3.0, 4.0, 5.0, 7.0, 8.0, 9.0],
                     np.nextafter(3.0, [-np.inf, np.inf])])


def _expected() -> Array:
    return np.stack([_by_hand(t, np.clip(XS, 0.0, 10.0)) for t in TERMS], axis=1)


def test_codes_are_the_entries_not_positions(ramp_first: fuzzydsl.CompiledController) -> None:
    plan = ramp_first.plan
    assert [SHAPES.by_code(c).name for c in plan.term_shape.tolist()] == [
        s for s, _ in TERMS.values()]
    assert SHAPES.by_code(0).name == "gauss" and SHAPES["scratch_ramp"].code == 99


def test_numpy_evaluator(ramp_first: fuzzydsl.CompiledController) -> None:
    got = ramp_first.evaluate_array(XS[:, None])
    np.testing.assert_allclose(got, _expected(), rtol=1e-12, atol=1e-300)


def test_emitted_python(ramp_first: fuzzydsl.CompiledController, tmp_path: Path) -> None:
    source = emit_module("shapes.fz", [ramp_first.plan], [], [], [])
    reference = ramp_first.evaluate_array(XS[:, None])
    module = import_file(tmp_path / "gen_shapes.py", source)
    out = module.c(XS)
    got = np.stack([out[f"y{t}"] for t in TERMS], axis=1)
    np.testing.assert_array_equal(got, reference)  # the same NumPy code, copied
    np.testing.assert_allclose(got, _expected(), rtol=1e-12, atol=1e-300)


@pytest.mark.skipif(not numba_available(), reason="numba is not installed")
def test_numba(ramp_first: fuzzydsl.CompiledController) -> None:
    from fuzzydsl.backends.numba import compile_controller_kernel
    from fuzzydsl.backends.numba.codegen import controller_module

    source = controller_module(ramp_first.plan)
    kernel = compile_controller_kernel(ramp_first.plan)
    reference = ramp_first.evaluate_array(XS[:, None])
    # gauss is exp(-z^2) and gauss_sd exp(-z^2 / 2), whatever their positions
    assert "mu_0 = math.exp(-(z * z))" in source
    assert "mu_1 = math.exp(-0.5 * (z * z))" in source
    got = kernel(XS[:, None], None)
    np.testing.assert_allclose(got, reference, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(got, _expected(), rtol=1e-12, atol=1e-300)


def test_operator_codes_are_enums(ramp_first: fuzzydsl.CompiledController) -> None:
    plan = ramp_first.plan
    assert plan.defuzz_code is Defuzzifier.WEIGHTED_SUM and plan.and_code is TNorm.PRODUCT
    assert [d.spelling for d in Defuzzifier][:2] == ["weighted_average", "weighted_sum"]
    assert math.isclose(SHAPES["gauss_sd"].exp_scale or 0.0, -0.5)


def test_c(ramp_first: fuzzydsl.CompiledController, tmp_path: Path) -> None:
    """The C target spells each entry's scalar form (translated), whatever its position."""
    import ctypes
    import shutil
    import subprocess

    from fuzzydsl.backends.emit_c import emit_c

    cc = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) on PATH")
    model = fuzzydsl.load("shapes.fz", text=_model_text())
    src = emit_c(model.ir, "shapes.fz", ramp_first.plan, [], [], name="shapes")
    (tmp_path / "shapes.h").write_text(src.header, encoding="utf-8")
    (tmp_path / "shapes.c").write_text(src.source, encoding="utf-8")
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared",
                    "-fPIC", "-o", "shapes.so", "shapes.c", "-lm"], cwd=tmp_path, check=True)
    lib = ctypes.CDLL(str(tmp_path / "shapes.so"))
    out = np.zeros(len(TERMS))
    got = []
    for x in XS:
        xin = np.array([x])
        assert lib.shapes_eval(xin.ctypes.data_as(ctypes.c_void_p),
                               out.ctypes.data_as(ctypes.c_void_p)) == 0
        got.append(out.copy())
    np.testing.assert_allclose(np.array(got), ramp_first.evaluate_array(XS[:, None]),
                               rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(np.array(got), _expected(), rtol=1e-12, atol=1e-300)
