"""Every model through every backend, against the NumPy evaluator (like lark's `_TO_TEST`).

One test function, one case per (model, controller or system, backend); ids read
`models/target_flc.fz:target-python`. The models: every bundled model that defines a
controller or system (models/**/*.fz), every valid fixture (tests/fixtures/valid/*.fz)
and every Mamdani combination (2 implications x 3 aggregations x 5 defuzzifiers, as
variants of tests/fixtures/formats/mamdani.fz). The backends:

- `numpy`: the evaluator itself, the batch cut into chunks of 1, 7 and the rest, and a
  shared slot vector given as one row per sample (its vectorised paths agree);
- `python`: the module `fuzzydsl compile --emit python` writes, imported and called;
- `numba`: the kernels of `backend="numba"`.

Each case evaluates 300 seeded points (85 % inside each input universe, the rest up to
25 % beyond either end, plus rows with a NaN input), with the model's slot values, one
random slot vector and one random slot row per sample. Results must have NaN in the same
places and agree to 1e-12 relative (absolute 1e-12 times the largest magnitude, since
sums of mixed signs cancel).

Numba compiles one kernel in about 2.5 s, so the numba column is a covering subset,
about 15 kernels: every system (the graph kernel compiles the controllers it
instantiates), every controller that no system of its model instantiates, and 6 Mamdani
combinations that take each implication, aggregation and defuzzifier at least once (the
same texts as tests/test_numba_backend.py, so the two files share kernels through the
disk cache). Skipped on numba: controllers inside a system (compiled as part of it), the
models in models/variants/tuned/ (their originals with other numbers), and 24 Mamdani
combinations, all of which run on `numpy` and `python`.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from conftest import FIXTURES, ROOT, VALID, emit_and_import

import fuzzydsl
from fuzzydsl.backends.nan_policy import NanInputError
from fuzzydsl.backends.selection import numba_available, system_evaluator_for
from fuzzydsl.lang import ir
from fuzzydsl.lang.slots import SlotTable

BACKENDS = ("numpy", "python", "numba")
IMPLICATIONS = ("min", "product")
AGGREGATIONS = ("max", "sum", "probor")
DEFUZZIFIERS = ("centroid", "bisector", "mom", "som", "lom")
# Each implication, aggregation and defuzzifier at least once (tests/test_numba_backend.py).
NUMBA_MAMDANI = {("min", "max", "centroid"), ("min", "sum", "bisector"),
                 ("min", "probor", "mom"), ("product", "max", "som"),
                 ("product", "sum", "lom"), ("product", "probor", "bisector")}
MAMDANI = FIXTURES / "formats" / "mamdani.fz"
N_POINTS = 300
# Rows 0-2 hold a NaN input: with the `error` policy every backend must refuse them alike,
# with `ignore` (the Mamdani variants) or `default` they are compared like the others.
NAN_ROWS = slice(0, 3)


def mamdani_variant(implication: str, aggregation: str, defuzzify: str) -> str:
    """mamdani.fz with the controller's three operators replaced, and NaN inputs ignored
    (so that the rows with a NaN are evaluated, not refused)."""
    text = (MAMDANI.read_text(encoding="utf-8")
            .replace("implication min", f"implication {implication}")
            .replace("aggregation max", f"aggregation {aggregation}")
            .replace("defuzzify centroid", f"defuzzify {defuzzify}\n  nan ignore"))
    assert f"implication {implication}" in text and f"defuzzify {defuzzify}" in text
    return text


@dataclass(frozen=True)
class Source:
    """A model to run: a file, or a text written to `name` in a scratch folder."""

    label: str
    path: Path | None = None
    text: str | None = None


def _sources() -> list[Source]:
    files = [*sorted((ROOT / "models").rglob("*.fz")), *sorted(VALID.glob("*.fz"))]
    found = [Source(str(p.relative_to(ROOT)), path=p) for p in files]
    found += [Source(f"mamdani[{i}-{a}-{d}]", text=mamdani_variant(i, a, d))
              for i, a, d in itertools.product(IMPLICATIONS, AGGREGATIONS, DEFUZZIFIERS)]
    return found


SOURCES = {s.label: s for s in _sources()}


def _load(source: Source, folder: Path) -> fuzzydsl.LoadedModel:
    if source.path is not None:
        return fuzzydsl.load(source.path)
    return fuzzydsl.load(folder / "variant.fz", text=source.text)


@functools.cache
def _ir(label: str) -> ir.Model:
    return _load(SOURCES[label], MAMDANI.parent).ir


def _declarations(source: Source) -> list[tuple[str, str]]:
    """(kind, name) of each controller and system of the model's IR."""
    model = _ir(source.label)
    return [*(("controller", n) for n in model.controllers),
            *(("system", n) for n in model.systems)]


def _on_numba(source: Source, kind: str, name: str) -> bool:
    """The covering subset the module docstring describes."""
    if source.text is not None:
        combo = tuple(source.label.removeprefix("mamdani[").removesuffix("]").split("-"))
        return combo in NUMBA_MAMDANI
    if "variants/tuned" in source.label:
        return False
    if kind == "system":
        return True
    model = _ir(source.label)
    used = {i.controller for s in model.systems.values() for i in s.instances}
    return name not in used


def _cases() -> list[Any]:
    cases = []
    for source in SOURCES.values():
        for kind, name in _declarations(source):
            for backend in BACKENDS:
                marks = []
                if backend == "numba":
                    if not numba_available():
                        marks.append(pytest.mark.skip(reason="numba is not installed"))
                    elif not _on_numba(source, kind, name):
                        continue
                cases.append(pytest.param(source.label, kind, name, backend, marks=marks,
                                          id=f"{source.label}:{name}-{backend}"))
    return cases


# ---- inputs, slots and the comparison -----------------------------------------------------


def _points(rng: np.random.Generator, lo: float, hi: float, shape: tuple[int, ...]
            ) -> np.ndarray:
    """85 % inside [lo, hi], the rest up to 25 % of its width beyond either end."""
    width = hi - lo
    x = rng.uniform(lo, hi, shape)
    outside = rng.random(shape) < 0.15
    x[outside] = rng.uniform(lo - 0.25 * width, hi + 0.25 * width, shape)[outside]
    return x


def _universe(model: ir.Model, var: str) -> tuple[float, float]:
    v = model.variables[var]
    return v.lo.value, v.hi.value


def controller_inputs(model: ir.Model, name: str, seed: int) -> np.ndarray:
    """(N, inputs) in port order; a few rows with one NaN input."""
    rng = np.random.default_rng(seed)
    ports = model.controllers[name].inputs
    x = np.stack([_points(rng, *_universe(model, p.var), (N_POINTS,)) for p in ports], axis=1)
    x[NAN_ROWS, 0] = np.nan
    return x


def system_inputs(model: ir.Model, name: str, seed: int) -> dict[str, Any]:
    """{input: (N,) or (N, k)} over each port's universe; a few rows with a NaN."""
    rng = np.random.default_rng(seed)
    out = {}
    for p in model.systems[name].inputs:
        shape = (N_POINTS,) if p.count is None else (N_POINTS, p.count[1] - p.count[0] + 1)
        out[p.name] = _points(rng, *_universe(model, p.var), shape)
    first = model.systems[name].inputs[0].name
    out[first][NAN_ROWS] = np.nan
    return out


def slot_sets(table: SlotTable, seed: int) -> list[np.ndarray | None]:
    """The model's own values, a random vector and a random row per sample, in bounds."""
    if not len(table):
        return [None]
    rng = np.random.default_rng(seed)
    return [None, rng.uniform(table.lower, table.upper),
            rng.uniform(table.lower, table.upper, (N_POINTS, len(table)))]


def agree(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """Same NaN positions; equal to 1e-12 relative to the largest magnitude elsewhere."""
    got, want = np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64)
    assert got.shape == want.shape, what
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=f"{what}: NaN")
    scale = max(1.0, float(np.max(np.abs(np.nan_to_num(want)), initial=0.0)))
    np.testing.assert_allclose(np.nan_to_num(got), np.nan_to_num(want), rtol=1e-12,
                               atol=1e-12 * scale, err_msg=what)


# ---- the backends -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("matrix")


@pytest.fixture(scope="module")
def compiled(folder: Path) -> dict[str, fuzzydsl.CompiledModel]:
    """Each model compiled once for the module, loaded on first use."""

    class Lazy(dict):
        def __missing__(self, label: str) -> fuzzydsl.CompiledModel:
            self[label] = fuzzydsl.compile(_load(SOURCES[label], folder / _slug(label)))
            return self[label]

    return Lazy()


@pytest.fixture(scope="module")
def emitted(folder: Path) -> dict[str, ModuleType]:
    """Each model's `compile --emit python` module, written and imported on first use."""

    class Lazy(dict):
        def __missing__(self, label: str) -> ModuleType:
            self[label] = _emit(SOURCES[label], folder / _slug(label))
            return self[label]

    return Lazy()


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label)


def _emit(source: Source, where: Path) -> ModuleType:
    where.mkdir(parents=True, exist_ok=True)
    path = source.path
    if path is None:
        path = where / "variant.fz"
        path.write_text(source.text or "", encoding="utf-8")
    return emit_and_import(path, where / f"gen_{_slug(source.label)}.py")


# The numpy column: chunks of the batch, one of a single sample.
CHUNKS = (slice(0, 1), slice(1, 8), slice(8, None))


def _rows(slots: np.ndarray | None, chunk: slice) -> np.ndarray | None:
    """The slots of a chunk, always as one row per sample (a shared vector repeated)."""
    if slots is None:
        return None
    if slots.ndim == 1:
        slots = np.tile(slots, (N_POINTS, 1))
    return slots[chunk]


def _controller_on(backend: str, ctrl: fuzzydsl.CompiledController, name: str, module: Any,
                   x: np.ndarray, slots: np.ndarray | None) -> np.ndarray:
    if backend == "python":
        out = getattr(module, name)(*x.T, slots=slots)
        return np.stack([out[o] for o in ctrl.outputs], axis=1)
    if backend == "numba":
        return ctrl.evaluate_array(x, slots, backend="numba")
    return np.concatenate([ctrl.evaluate_array(x[c], _rows(slots, c)) for c in CHUNKS])


def _system_on(backend: str, model: fuzzydsl.CompiledModel, ports: list[str], name: str,
               module: Any, inputs: dict[str, Any], slots: np.ndarray | None
               ) -> dict[str, np.ndarray]:
    graph = model.systems[name]
    if backend == "python":
        return dict(getattr(module, name)(*(inputs[p] for p in ports), slots=slots))
    if backend == "numba":
        return system_evaluator_for(graph, "numba")(slots, **inputs)
    parts = [graph.evaluate(_rows(slots, c), **{k: v[c] for k, v in inputs.items()})
             for c in CHUNKS]
    return {out: np.concatenate([p[out] for p in parts]) for out in parts[0]}


@pytest.mark.parametrize(("label", "kind", "name", "backend"), _cases())
def test_backend_agrees_with_numpy(label: str, kind: str, name: str, backend: str,
                                   compiled: dict[str, fuzzydsl.CompiledModel],
                                   emitted: dict[str, ModuleType]) -> None:
    model = compiled[label]
    module = emitted[label] if backend == "python" else None
    seed = sum(map(ord, f"{label}:{name}"))
    if backend == "python":
        assert module is not None and model.slots.names == module.SLOTS
    for k, slots in enumerate(slot_sets(model.slots, seed)):
        what = f"{label}:{name} on {backend}, slots {['model', 'vector', 'rows'][k]}"
        if kind == "controller":
            ctrl = model.controllers[name]
            x = controller_inputs(_ir(label), name, seed)
            if _ir(label).controllers[name].nan == "error":
                # The NaN rows must be refused alike; then compared with 0 in place of NaN.
                with pytest.raises(ValueError):
                    _controller_on(backend, ctrl, name, module, x, slots)
                x = np.nan_to_num(x, nan=0.0)
                agree(_controller_on(backend, ctrl, name, module, x, slots),
                      ctrl.evaluate_array(x, slots), what)
                continue
            agree(_controller_on(backend, ctrl, name, module, x, slots),
                  ctrl.evaluate_array(x, slots), what)
        else:
            inputs = system_inputs(_ir(label), name, seed)
            ports = [p.name for p in _ir(label).systems[name].inputs]
            try:
                want = model.systems[name].evaluate(slots, **inputs)
            except NanInputError:
                with pytest.raises(ValueError):
                    _system_on(backend, model, ports, name, module, inputs, slots)
                inputs = {p: np.nan_to_num(v, nan=0.0) for p, v in inputs.items()}
                want = model.systems[name].evaluate(slots, **inputs)
                got = _system_on(backend, model, ports, name, module, inputs, slots)
                assert sorted(got) == sorted(want), what
                for out in want:
                    agree(got[out], want[out], f"{what}, output {out}")
                continue
            got = _system_on(backend, model, ports, name, module, inputs, slots)
            assert sorted(got) == sorted(want), what
            for out in want:
                agree(got[out], want[out], f"{what}, output {out}")


def test_matrix_covers_every_operator_on_numba() -> None:
    """The numba subset takes each implication, aggregation and defuzzifier."""
    for position, options in enumerate((IMPLICATIONS, AGGREGATIONS, DEFUZZIFIERS)):
        assert {combo[position] for combo in NUMBA_MAMDANI} == set(options)
    labels = {c.values[0] for c in _cases() if c.values[3] == "numba"}
    assert {f"mamdani[{'-'.join(c)}]" for c in NUMBA_MAMDANI} <= labels
