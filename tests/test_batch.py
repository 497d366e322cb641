"""Input-name checks, YAML spans, and the single-sample path of CompiledController.evaluate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.api import CompiledController
from fuzzydsl.compiler.batch import check_input_names
from fuzzydsl.lang.diagnostics import Span

MODELS = Path(__file__).resolve().parent.parent / "models"


@pytest.fixture(scope="module")
def target() -> CompiledController:
    return fuzzydsl.compile(fuzzydsl.load(MODELS / "target_flc.fz")).controller("target")


def test_names_that_match_pass() -> None:
    assert check_input_names(("d", "phi"), {"phi": 1.0, "d": 2.0}, "controller 'c'") is None


def test_missing_and_unknown_names_are_listed() -> None:
    with pytest.raises(ValueError) as info:
        check_input_names(("d", "phi"), {"d": 1.0, "psi": 2.0, "x": 3.0}, "system 's'")
    assert str(info.value) == "system 's' takes inputs d, phi; missing phi; unknown psi, x"


def test_controller_names_its_missing_input(target: CompiledController) -> None:
    with pytest.raises(ValueError, match=r"^controller 'target' takes inputs d, phi; missing phi$"):
        target.evaluate(d=1.0)


def test_span_from_marks_is_one_based_and_never_empty() -> None:
    doc = "a: 1\nbb: \n"
    root = yaml.compose(doc)
    assert isinstance(root, yaml.MappingNode)
    key, value = root.value[1]
    span = Span.from_marks("f.yaml", key.start_mark, key.end_mark)
    assert (span.line, span.column, span.end_line, span.end_column) == (2, 1, 2, 3)
    assert doc[span.start:span.end] == "bb"
    # An empty value has no width in YAML; a span still covers one character.
    empty = Span.from_marks("f.yaml", value.start_mark, value.end_mark)
    assert value.start_mark.index == value.end_mark.index
    assert empty.end == empty.start + 1


@settings(max_examples=60, deadline=None)
@given(d=st.floats(-100.0, 800.0), phi=st.floats(-2.0, 2.0),
       kind=st.sampled_from(["float", "float64", "float32", "int"]))
def test_scalars_equal_one_row_arrays(target: CompiledController, d: float, phi: float,
                                      kind: str) -> None:
    convert = {"float": float, "float64": np.float64, "float32": np.float32,
               "int": lambda v: int(v)}[kind]
    ds, phis = convert(d), convert(phi)
    got = target.evaluate(d=ds, phi=phis)
    want = target.evaluate_array(np.array([[np.float64(ds), np.float64(phis)]]))
    assert list(got) == list(target.outputs)
    for o, name in enumerate(target.outputs):
        assert got[name].shape == (1,)
        assert got[name].dtype == np.float64
        assert np.array_equal(got[name], want[:, o], equal_nan=True)


def test_scalars_broadcast_with_arrays(target: CompiledController) -> None:
    phi = np.array([-0.5, 0.0, 0.5])
    got = target.evaluate(d=120.0, phi=phi)
    want = target.evaluate_array(np.stack([np.full(3, 120.0), phi], axis=1))
    for o, name in enumerate(target.outputs):
        assert np.array_equal(got[name], want[:, o])
