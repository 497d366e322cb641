"""Invariants no golden file can cover: output ranges, batching, and garbage in."""

from __future__ import annotations

import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, VALID, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.lang import ir, parser
from fuzzydsl.lang.diagnostics import FuzzyDslError, render_all
from fuzzydsl.review.fz_print import condition_text

TARGET = ROOT / "models" / "target_flc.fz"
SHORT = settings(max_examples=40, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def target() -> fuzzydsl.CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(TARGET))


@pytest.fixture(scope="module")
def gauss_table() -> fuzzydsl.CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(VALID / "gauss_table.fz"))


finite = st.floats(-2000, 2000, allow_nan=False)
samples = st.lists(st.tuples(finite, st.floats(-3, 3)), min_size=1, max_size=20)
unit_vectors = st.lists(st.floats(0, 1), min_size=70, max_size=70)


# ---- outputs stay within the consequents' range ----------------------------------------


@SHORT
@given(xs=samples, u=unit_vectors)
def test_target_outputs_within_cell_values(target: fuzzydsl.CompiledModel,
                                           xs: list[tuple[float, float]], u: list[float]) -> None:
    slots = target.slots
    vector = slots.lower + np.asarray(u) * (slots.upper - slots.lower)
    y = target.controller("target").evaluate_array(np.asarray(xs), vector)
    for o, table in enumerate(("VR", "VL")):
        cells = vector[[i for i, n in enumerate(slots.names) if n.startswith(f"{table}[")]]
        assert len(cells) == 35
        assert np.all(y[:, o] >= cells.min() - 1e-9)
        assert np.all(y[:, o] <= cells.max() + 1e-9)


@SHORT
@given(xs=samples, u=st.lists(st.lists(st.floats(0, 1), min_size=70, max_size=70),
                              min_size=1, max_size=1))
def test_per_sample_slots_stay_within_their_own_cells(
        target: fuzzydsl.CompiledModel, xs: list[tuple[float, float]], u: list[list[float]]
) -> None:
    slots = target.slots
    per = slots.lower + np.asarray(u * len(xs)) * (slots.upper - slots.lower)
    per[:, :35] *= np.linspace(0.1, 1, len(xs))[:, None]  # rows differ from each other
    y = target.controller("target").evaluate_array(np.asarray(xs), per)
    assert np.all(y[:, 0] >= per[:, :35].min(axis=1) - 1e-9)
    assert np.all(y[:, 0] <= per[:, :35].max(axis=1) + 1e-9)


@SHORT
@given(xs=samples, u=st.tuples(st.floats(0, 1), st.floats(0, 1)))
def test_labelled_cells_and_constants_bound_the_output(
        gauss_table: fuzzydsl.CompiledModel, xs: list[tuple[float, float]],
        u: tuple[float, float]) -> None:
    slots = gauss_table.slots
    vector = slots.lower + np.asarray(u) * (slots.upper - slots.lower)
    slow, fast_cell = vector[slots.index("speed.SLOW")], vector[slots.index("V[MID,Z]")]
    values = np.array([0.0, slow, 60.0, fast_cell])  # STOP, SLOW, FAST, the tunable cell
    x = np.asarray(xs) * np.array([0.4, 1.0])
    y = gauss_table.controller("drive").evaluate_array(x, vector)[:, 0]
    assert np.all(y >= values.min() - 1e-9)
    assert np.all(y <= values.max() + 1e-9)


# ---- a batch equals each sample evaluated alone ----------------------------------------

BATCH_MODELS = [TARGET, *(VALID / f"{n}.fz" for n in
                          ("gauss_table", "shapes_rules", "mamdani", "tables_1d_3d"))]


@pytest.mark.parametrize("model", BATCH_MODELS, ids=[m.stem for m in BATCH_MODELS])
def test_batch_equals_one_at_a_time(model: Path) -> None:
    compiled = fuzzydsl.compile(fuzzydsl.load(model))
    rng = np.random.default_rng(3)
    for ctrl in compiled.controllers.values():
        lo, hi = ctrl.plan.input_lo, ctrl.plan.input_hi
        x = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), size=(64, len(lo)))
        batch = ctrl.evaluate_array(x)
        alone = np.vstack([ctrl.evaluate_array(row[None, :]) for row in x])
        np.testing.assert_allclose(batch, alone, rtol=1e-12, atol=1e-12)


# ---- garbage in: only FuzzyDslError comes out ----------------------------------------


@pytest.fixture(scope="module")
def scratch() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="fuzzydsl-garbage-") as folder:
        yield Path(folder)


def _load_text(text: str, path: Path) -> bool:
    """Load `text` as the file `path`: True when it is a valid model."""
    try:
        fuzzydsl.load(path, text=text)
    except FuzzyDslError as exc:
        assert exc.diagnostics, "an error without a diagnostic"
        rendered = render_all(exc.diagnostics)
        assert ": error: " in rendered
        return False
    return True


def _cli_on(data: bytes, path: Path) -> None:
    """The CLI on a file of `data`: status 0 or 2, and never a traceback."""
    path.write_bytes(data)
    run = run_cli(["compile", str(path)])
    assert run.status in (0, 2)
    assert "Traceback" not in run.stderr
    if run.status == 2:
        assert ": error: " in run.stderr


GRAMMAR = (Path(parser.__file__).parent / "fz.lark").read_text(encoding="utf-8")
KEYWORDS = sorted(set(re.findall(r'"([^"\\]+)"', GRAMMAR)))
WORDS = [*KEYWORDS, "\\", "\n", "~", ".", "x", "A", "B", "0", "1.5", "-2", "pi", "gauss",
         "tri", "trap", "gauss_partition", "tri_partition", '"lib/sensor.fz"', "# note\n",
         "mm", "speed", "tunable", "[0, 1]"]


@SHORT
@given(data=st.binary(max_size=400))
def test_random_bytes(scratch: Path, data: bytes) -> None:
    _cli_on(data, scratch / "bytes.fz")


@SHORT
@given(words=st.lists(st.sampled_from(WORDS), max_size=60))
def test_token_soup(scratch: Path, words: list[str]) -> None:
    text = " ".join(words)
    _load_text(text, VALID / "soup.fz")
    _cli_on(text.encode("utf-8"), scratch / "soup.fz")


TRUNCATABLE = [TARGET, *sorted(VALID.glob("*.fz"))]


@SHORT
@given(model=st.sampled_from(TRUNCATABLE), cut=st.floats(0, 1))
def test_truncated_models(model: Path, cut: float) -> None:
    text = model.read_text(encoding="utf-8")
    # The truncation replaces the file in its own folder, so its imports still resolve.
    _load_text(text[: int(cut * len(text))], model)


@SHORT
@given(model=st.sampled_from(TRUNCATABLE), at=st.floats(0, 1),
       junk=st.text(max_size=8))
def test_spliced_junk(model: Path, at: float, junk: str) -> None:
    text = model.read_text(encoding="utf-8")
    k = int(at * len(text))
    _load_text(text[:k] + junk + text[k:], model)


@pytest.mark.parametrize("text", [
    "x" * 10_000_000,
    "# " + "é" * 3_000_000 + "\ninput",
    'import "' + "a" * 1_000_000,
    "input x [0, 1] {\n A = gauss(0, " + "(" * 10_000 + "1" + ")" * 10_000 + ")\n}\n",
    "input x [0, 1] {\n A = gauss(0, " + "-" * 50_000 + "1)\n}\n",
    "input x [0, 1] {\n A = gauss(0, 2 ^ 2 ^ 2 ^ 2 ^ 2 ^ 2 ^ 2)\n}\n",
    "output y [0, 1]\nsystem s(u: y) -> (v: y) {\n v = " + "-" * 5_000 + "u\n}\n",
    "output y [0, 1]\nsystem s(u: y) -> (v: y) {\n v = u" + " ^ u" * 5_000 + "\n}\n",
    "input x [0, 1] {\n A = gauss(0, 1)\n}\noutput y [0, 1]\ncontroller k(x) -> (y) {\n"
    " default 0\n rules { if " + " or ".join(["x is A"] * 3_000) + " then y = x"
    + " + x" * 3_000 + " }\n}\n",
    "\ufeff\x00",
    "",
], ids=["10MB-line", "long-comment", "long-string", "deep-brackets", "deep-unary",
         "overflow", "deep-system-unary", "deep-system-power", "deep-rule",
         "nul", "empty"])
def test_hostile_texts(text: str) -> None:
    _load_text(text, VALID / "hostile.fz")


def test_hostile_file_through_the_cli(scratch: Path) -> None:
    _cli_on(b"input x [0, 1] {\n A = gauss(0, " + b"1 + " * 5_000 + b"1)\n}\n",
            scratch / "long.fz")
    _cli_on(b"\xff\xfe" + b"input" * 10, scratch / "latin.fz")


def test_token_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(parser, "MAX_TOKENS", 50)
    text = "input x [0, 1] {\n A = gauss(0, " + "1 + " * 100 + "1)\n}\n"
    with pytest.raises(FuzzyDslError) as exc:
        fuzzydsl.load(VALID / "long.fz", text=text)
    assert "more than 50 tokens" in exc.value.diagnostics[0].message


# ---- rule conditions print as .fz text that reads back as the same tree --------------------

LEAVES = st.builds(lambda p, t: ir.IsCond(port=p, term=t),
                   st.sampled_from(["temp", "hum"]), st.sampled_from(["low", "high"]))
CONDITIONS = st.recursive(
    LEAVES,
    lambda inner: st.one_of(
        st.builds(lambda a: ir.NotCond(args=(a,)), inner),
        st.builds(lambda cls, args: cls(args=args), st.sampled_from([ir.AndCond, ir.OrCond]),
                  st.lists(inner, min_size=2, max_size=3))),
    max_leaves=8)


def flattened(c: ir.Condition) -> ir.Condition:
    """What lowering makes of a tree: and-in-and and or-in-or merged, `not is` kept."""
    if isinstance(c, ir.IsCond):
        return c
    if isinstance(c, ir.NotCond):
        return ir.NotCond(args=(flattened(c.args[0]),))
    args = [b for a in c.args for b in ([flattened(a)] if type(a) is not type(c)
                                        else flattened(a).args)]
    return type(c)(args=args)


@given(CONDITIONS)
@settings(max_examples=150, deadline=None)
def test_condition_text_reads_back(cond: ir.Condition) -> None:
    """condition_text (diff output, the importers' .fz writer) parses back to the tree:
    its parentheses are the ones precedence needs (or < and < not)."""
    text = (
        "input temp [0, 1] {\n  low = tri(0, 0, 1)\n  high = tri(0, 1, 1)\n}\n"
        "input hum [0, 1] {\n  low = tri(0, 0, 1)\n  high = tri(0, 1, 1)\n}\n"
        "output y [0, 1]\n"
        "controller c(temp, hum) -> (y) {\n  default 0\n"
        f"  rules {{\n    if {condition_text(cond)} then y = 1\n  }}\n}}\n")
    model = fuzzydsl.load("cond.fz", text=text)
    assert model.ir.controllers["c"].rule_blocks[0].rules[0].condition == flattened(cond)
