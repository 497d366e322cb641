"""The shapes added for fuzzylite's and MATLAB's terms (issue 19), on every backend.

Each shape is checked against its definition written out here sample by sample, on the
NumPy evaluator, the emitted Python module and numba (one kernel for all of them), and
against pyfuzzylite through an FLL export, on a dense grid.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import import_file, one_output_per_term
from peer_support import requires_peer, run_peer

import fuzzydsl
from fuzzydsl.backends.emit_python import emit_module
from fuzzydsl.backends.selection import numba_available
from fuzzydsl.formats import export_model, import_model
from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.lang.membership import SHAPES

TERMS = {  # term name: (shape, parameters), over x in [0, 10]
    "Z": ("zshape", (2.0, 8.0)),
    "S": ("sshape", (2.0, 8.0)),
    "PI": ("pishape", (1.0, 4.0, 5.0, 9.0)),
    "RU": ("ramp", (2.5, 7.5)),
    "RD": ("ramp", (7.5, 2.5)),
    "CO": ("cosine", (5.0, 6.0)),
    "CU": ("concave", (4.0, 6.0)),
    "CD": ("concave", (6.0, 4.0)),
    "SP": ("spike", (5.0, 4.0)),
    "BR": ("binary", (4.0, 1.0)),
    "BL": ("binary", (6.0, -1.0)),
    "PS": ("psigmoid", (3.0, 3.0, -2.0, 7.0)),
    "DS": ("dsigmoid", (3.0, 3.0, 2.0, 7.0)),
    "G2": ("gauss2", (4.0, 1.0, 6.0, 2.0)),
}

XS = np.concatenate([np.linspace(0.0, 10.0, 1001), [2.5, 4.0, 6.0, 7.5]])


def _sig(v: float, a: float, c: float) -> float:
    return 1.0 / (1.0 + math.exp(-a * (v - c)))


def _one(shape: str, p: tuple[float, ...], v: float) -> float:
    """A shape's membership at v, from fuzzylite's and MATLAB's definitions."""
    if shape in ("zshape", "sshape"):
        a, b = p
        if v <= a:
            s = 0.0
        elif v <= (a + b) / 2:
            s = 2 * ((v - a) / (b - a)) ** 2
        elif v <= b:
            s = 1 - 2 * ((v - b) / (b - a)) ** 2
        else:
            s = 1.0
        return s if shape == "sshape" else 1.0 - s
    if shape == "pishape":
        return _one("sshape", p[:2], v) * _one("zshape", p[2:], v)
    if shape == "ramp":
        s, e = p
        return min(1.0, max(0.0, (v - s) / (e - s)))
    if shape == "cosine":
        c, w = p
        return 0.5 * (1 + math.cos(2 * math.pi * (v - c) / w)) if abs(v - c) <= w / 2 else 0.0
    if shape == "concave":
        i, e = p
        if (i < e and v >= e) or (i > e and v <= e):
            return 1.0
        return (e - i) / (2 * e - i - v) if i < e else (i - e) / (i - 2 * e + v)
    if shape == "spike":
        c, w = p
        return math.exp(-abs(10 * (v - c) / w))
    if shape == "binary":
        s, d = p
        return 1.0 if (d > 0 and v >= s) or (d < 0 and v <= s) else 0.0
    if shape == "psigmoid":
        return _sig(v, p[0], p[1]) * _sig(v, p[2], p[3])
    if shape == "dsigmoid":
        return abs(_sig(v, p[0], p[1]) - _sig(v, p[2], p[3]))
    assert shape == "gauss2"
    m1, s1, m2, s2 = p
    left = math.exp(-((v - m1) ** 2) / (2 * s1 ** 2)) if v < m1 else 1.0
    return left * (math.exp(-((v - m2) ** 2) / (2 * s2 ** 2)) if v > m2 else 1.0)


def _expected() -> np.ndarray:
    return np.array([[_one(s, p, float(v)) for s, p in TERMS.values()] for v in XS])


def _model_text(names: list[str] | None = None) -> str:
    """One output per term, `weighted_sum` of consequent 1: each output is its membership."""
    return one_output_per_term({t: TERMS[t] for t in (list(TERMS) if names is None else names)})


@pytest.fixture(scope="module")
def loaded() -> fuzzydsl.LoadedModel:
    return fuzzydsl.load("terms.fz", text=_model_text())


@pytest.fixture(scope="module")
def controller(loaded: fuzzydsl.LoadedModel) -> fuzzydsl.CompiledController:
    return fuzzydsl.compile(loaded).controller()


def test_every_new_shape_is_covered() -> None:
    assert {s for s, _ in TERMS.values()} == {
        "zshape", "sshape", "pishape", "ramp", "cosine", "concave", "spike", "binary",
        "psigmoid", "dsigmoid", "gauss2"}
    assert all(s in SHAPES for s, _ in TERMS.values())


def test_numpy_evaluator(controller: fuzzydsl.CompiledController) -> None:
    got = controller.evaluate_array(XS[:, None])
    np.testing.assert_allclose(got, _expected(), rtol=1e-12, atol=1e-15)


def test_emitted_python(controller: fuzzydsl.CompiledController, tmp_path: Path) -> None:
    module = import_file(tmp_path / "gen_terms.py",
                         emit_module("terms.fz", [controller.plan], [], [], []))
    out = module.c(XS)
    got = np.stack([out[f"y{t}"] for t in TERMS], axis=1)
    np.testing.assert_array_equal(got, controller.evaluate_array(XS[:, None]))


@pytest.mark.skipif(not numba_available(), reason="numba is not installed")
def test_numba(controller: fuzzydsl.CompiledController) -> None:
    from fuzzydsl.backends.numba import compile_controller_kernel

    kernel = compile_controller_kernel(controller.plan)
    np.testing.assert_allclose(kernel(XS[:, None], None), _expected(), rtol=1e-12, atol=1e-15)


def test_nan_input_is_never_membership_one() -> None:
    x = np.array([[math.nan]])
    for shape, p in TERMS.values():
        mu = SHAPES[shape].formula(x, *[np.array([v]) for v in p])
        assert mu[0, 0] != 1.0, shape


@pytest.mark.parametrize(("term", "message"), [
    ("zshape(5, 5)", "invalid zshape parameters: a must be < b (got 5, 5)"),
    ("sshape(6, 2)", "invalid sshape parameters: a must be < b (got 6, 2)"),
    ("pishape(1, 2, 4, 3)", "invalid pishape parameters: c must be < d (got 4, 3)"),
    ("ramp(3, 3)", "invalid ramp parameters: start must differ from end (both 3)"),
    ("cosine(5, 0)", "invalid cosine parameters: width must be > 0 (got 0)"),
    ("concave(2, 2)", "invalid concave parameters: inflection must differ from end (both 2)"),
    ("spike(5, -1)", "invalid spike parameters: width must be > 0 (got -1)"),
    ("binary(5, 0)", "invalid binary parameters: direction must be > 0 or < 0 (got 0)"),
    ("gauss2(1, 1, 2, 0)", "invalid gauss2 parameters: sd2 must be > 0 (got 0)"),
])
def test_invalid_parameters_are_positioned_errors(term: str, message: str) -> None:
    text = f"input x [0, 10] {{\n  A = {term}\n}}\n"
    with pytest.raises(FuzzyDslError) as info:
        fuzzydsl.load("bad.fz", text=text)
    [d] = info.value.diagnostics
    assert d.span is not None
    assert (d.code, d.message, d.span.line, d.span.column) == ("membership", message, 2, 3)


def test_fll_round_trip(loaded: fuzzydsl.LoadedModel, controller: fuzzydsl.CompiledController,
                        tmp_path: Path) -> None:
    fll = export_model(loaded, "fll")
    for kind in ("ZShape 2 8", "PiShape 1 4 5 9", "Ramp 7.5 2.5", "Binary 6 -inf",
                 "Binary 4 inf", "SigmoidProduct 3 3 -2 7", "GaussianProduct 4 1 6 2"):
        assert kind in fll
    fz = import_model(tmp_path / "terms.fll", "fll", text=fll)
    back = fuzzydsl.compile(fuzzydsl.load(str(tmp_path / "back.fz"), text=fz)).controller()
    np.testing.assert_allclose(back.evaluate_array(XS[:, None]),
                               controller.evaluate_array(XS[:, None]), rtol=1e-12, atol=0)


def test_fis_round_trip(loaded: fuzzydsl.LoadedModel, controller: fuzzydsl.CompiledController,
                        tmp_path: Path) -> None:
    """MATLAB's names: zmf, smf, pimf, psigmf, dsigmf, gauss2mf (the rest has none)."""
    matlab = {"zshape", "sshape", "pishape", "psigmoid", "dsigmoid", "gauss2"}
    keep = [t for t, (s, _) in TERMS.items() if s in matlab]
    small = fuzzydsl.load("matlab.fz", text=_model_text(keep))
    fis = export_model(small, "fis")
    assert "'gauss2mf',[1 4 2 6]" in fis and "'pimf',[1 4 5 9]" in fis
    fz = import_model(tmp_path / "m.fis", "fis", text=fis)
    back = fuzzydsl.compile(fuzzydsl.load(str(tmp_path / "back.fz"), text=fz)).controller()
    ours = controller.evaluate_array(XS[:, None])[:, [list(TERMS).index(t) for t in keep]]
    # FIS stores no default: where no rule fires the import reads the range's middle
    np.testing.assert_allclose(back.evaluate_array(XS[:, None]),
                               np.where(ours == 0.0, 0.5, ours), rtol=1e-12)


@requires_peer
def test_as_pyfuzzylite(loaded: fuzzydsl.LoadedModel, controller: fuzzydsl.CompiledController,
                        tmp_path: Path) -> None:
    path = tmp_path / "terms.fll"
    path.write_text(export_model(loaded, "fll"), encoding="utf-8")
    peer = run_peer(path, {"x": XS})
    ours = controller.evaluate_array(XS[:, None])
    for o, t in enumerate(TERMS):
        theirs = np.nan_to_num(peer[f"y{t}"], nan=0.0)  # fuzzylite: NaN where none fired
        np.testing.assert_allclose(ours[:, o], theirs, rtol=0, atol=1e-12, err_msg=t)
