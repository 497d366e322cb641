"""The `--emit python` module computes what the in-process evaluator computes."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from conftest import ROOT, VALID, emit_and_import, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl

MODELS = [ROOT / "models" / "target_flc.fz", *sorted(VALID.glob("*.fz"))]


def _emit(model: Path, folder: Path) -> ModuleType:
    """Emit `model` through the CLI into `folder` and import the generated module."""
    return emit_and_import(model, folder / f"gen_{model.stem}.py")


def _inputs(compiled: fuzzydsl.CompiledController, rng: np.random.Generator, n: int
            ) -> np.ndarray:
    """Inputs spread over (and a little beyond) each input universe."""
    lo, hi = compiled.plan.input_lo, compiled.plan.input_hi
    span = hi - lo
    return rng.uniform(lo - 0.1 * span, hi + 0.1 * span, size=(n, len(lo)))


@pytest.fixture(scope="module")
def emitted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[ModuleType, object]]:
    folder = tmp_path_factory.mktemp("emitted")
    return {m.stem: (_emit(m, folder), fuzzydsl.compile(fuzzydsl.load(m))) for m in MODELS}


@pytest.mark.parametrize("name", [m.stem for m in MODELS])
def test_controllers_match_the_evaluator(name: str, emitted: dict) -> None:
    module, compiled = emitted[name]
    rng = np.random.default_rng(7)
    assert compiled.slots.names == module.SLOTS
    assert pytest.approx(list(compiled.slots.values)) == module.SLOT_VALUES
    for cname, ctrl in compiled.controllers.items():
        x = _inputs(ctrl, rng, 200)
        fn = getattr(module, cname)
        want = ctrl.evaluate_array(x)
        got = fn(*x.T)
        for o, oname in enumerate(ctrl.outputs):
            np.testing.assert_allclose(got[oname], want[:, o], rtol=1e-12, atol=1e-12)
        if len(compiled.slots):
            lo, hi = compiled.slots.lower, compiled.slots.upper
            shared = rng.uniform(lo, hi)
            per = rng.uniform(lo, hi, size=(len(x), len(lo)))
            for slots in (shared, per):
                want = ctrl.evaluate_array(x, slots)
                got = fn(*x.T, slots=slots)
                for o, oname in enumerate(ctrl.outputs):
                    np.testing.assert_allclose(got[oname], want[:, o], rtol=1e-12, atol=1e-12)


def test_scalar_inputs_give_one_sample(emitted: dict) -> None:
    module, compiled = emitted["target_flc"]
    got = module.target(120.0, 0.3)
    want = compiled.controllers["target"].evaluate(d=120.0, phi=0.3)
    assert got["VR"].shape == (1,)
    np.testing.assert_allclose(got["VR"], want["VR"], rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(rows=st.lists(st.tuples(st.floats(-1, 11), st.floats(-1, 11), st.floats(-1, 11),
                          st.floats(-1, 11), st.floats(-5, 15), st.floats(0, 1)),
                min_size=1, max_size=6))
def test_system_matches_the_graph_evaluator(rows: list[tuple[float, ...]],
                                            emitted: dict) -> None:
    module, compiled = emitted["system"]
    data = np.asarray(rows)
    d, bias, gain = data[:, :4], data[:, 4], data[:, 5:6]
    for slots in (None, gain):
        want = compiled.systems["guard"].evaluate(slots, d=d, bias=bias)
        got = module.guard(d, bias, slots=slots)
        for name in ("total", "worst"):
            np.testing.assert_allclose(got[name], want[name], rtol=1e-12, atol=1e-12)


def test_emit_refuses_to_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "out.py"
    target.write_text("# the user's file\n", encoding="utf-8")
    run = run_cli(["compile", str(VALID / "mamdani.fz"), "--emit", "python", str(target)])
    assert run.status == 2
    assert "pass --force" in run.stderr
    assert target.read_text(encoding="utf-8") == "# the user's file\n"
    forced = run_cli(["compile", str(VALID / "mamdani.fz"), "--emit", "python", str(target),
                      "--force"])
    assert forced.status == 0
    assert "def cooler(temp, *, slots=None):" in target.read_text(encoding="utf-8")


SCALAR_ARGS = """input dist [0, 10] m {
  NEAR FAR = tri_partition()
}
output danger [0, 1]
output total [-1, 4]

controller sensor(dist) -> (danger) {
  default 0
  rules {
    if dist is NEAR then danger = 1
    if dist is FAR then danger = 0
  }
}

system mix(a: dist, b: dist) -> (total: total) {
  s = sensor(a)
  t = sensor(b)
  total = max(0.25, min(s.danger, t.danger, 0.75)) - min(0, b - 5) / 10
}
"""


def test_min_and_max_take_scalars(tmp_path: Path) -> None:
    """`max(0.25, signal)` mixes a number with (N,) signals; checked against NumPy."""
    model = tmp_path / "mix.fz"
    model.write_text(SCALAR_ARGS, encoding="utf-8")
    module = _emit(model, tmp_path)
    a = np.array([0.0, 2.0, 5.0, 9.0])
    b = np.array([1.0, 4.0, 8.0, 10.0])
    near_a, near_b = np.clip(1 - a / 10, 0, 1), np.clip(1 - b / 10, 0, 1)  # NEAR: tri(-10, 0, 10)
    want = np.maximum(0.25, np.minimum(np.minimum(near_a, near_b), 0.75)) - np.minimum(
        0, b - 5) / 10
    np.testing.assert_allclose(module.mix(a, b)["total"], want, rtol=1e-12)
