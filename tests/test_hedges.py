"""Hedges (issue 19): `very`, `somewhat`, `seldom`, `extremely`, `any` and `not` in rule
conditions, composed right to left.

Each hedge against its formula written here and against pyfuzzylite's own `hedge.py` on a
dense grid; every chain through the language (a term whose degree is x itself, so each
output is the chain at x); the fixture
tests/fixtures/valid/hedges.fz (which the backend matrix and the C tests run on every
backend) exported to FLL and evaluated by pyfuzzylite; the FLL, FCL and .fz round trips.
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import VALID
from peer_support import peer_python, requires_peer, run_peer

import fuzzydsl
from fuzzydsl.formats import FormatError, export_model, import_model
from fuzzydsl.lang import hedges
from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.review.fz_print import EXACT

FORMULAS: dict[str, tuple[str, Callable[[float], float]]] = {
    # ours: (fuzzylite class, formula)
    "not": ("Not", lambda m: 1.0 - m),
    "very": ("Very", lambda m: m * m),
    "somewhat": ("Somewhat", math.sqrt),
    "seldom": ("Seldom", lambda m: math.sqrt(m / 2) if m <= 0.5 else 1 - math.sqrt((1 - m) / 2)),
    "extremely": ("Extremely", lambda m: 2 * m * m if m <= 0.5 else 1 - 2 * (1 - m) ** 2),
}
GRID = np.linspace(0.0, 1.0, 401)  # holds 0.5 exactly, where seldom and extremely switch
CHAINS = [("very", "not"), ("not", "very"), ("somewhat", "somewhat"), ("seldom", "extremely"),
          ("extremely", "not", "seldom"), ("not", "not"), ("very", "very", "very")]
HEDGES_FZ = VALID / "hedges.fz"


def _chain(words: tuple[str, ...], m: float) -> float:
    for w in reversed(words):
        m = FORMULAS[w][1](m)
    return m


@pytest.mark.parametrize("name", list(FORMULAS))
def test_formula(name: str) -> None:
    want = np.array([FORMULAS[name][1](float(m)) for m in GRID])
    np.testing.assert_allclose(hedges.hedged((name,), GRID), want, rtol=1e-15, atol=1e-15)


def test_any_is_one_even_for_nan_and_then_the_hedges_before_it() -> None:
    m = np.array([0.0, 0.3, np.nan])
    np.testing.assert_array_equal(hedges.hedged(("any",), m), [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(hedges.hedged(("not", "any"), m), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(hedges.hedged(("very", "any"), m), [1.0, 1.0, 1.0])
    assert np.isnan(hedges.hedged(("extremely",), m)[2])  # NaN stays NaN, as fuzzylite's


@requires_peer
def test_as_pyfuzzylite_hedges() -> None:
    """pyfuzzylite's own classes on the same grid, bit for bit."""
    python = peer_python()
    assert python is not None
    script = ("import json, sys, numpy as np, fuzzylite as fl\n"
              "m = np.array(json.loads(sys.argv[1]))\n"
              "print(json.dumps({n: np.asarray(getattr(fl, n)().hedge(m)).tolist()"
              " for n in sys.argv[2:]}))\n")
    names = [cls for cls, _ in FORMULAS.values()] + ["Any"]
    out = subprocess.run([str(python), "-I", "-c", script, json.dumps(GRID.tolist()), *names],
                         capture_output=True, text=True, check=True, timeout=300)
    theirs = json.loads(out.stdout)
    for name, (cls, _) in FORMULAS.items():
        np.testing.assert_array_equal(hedges.hedged((name,), GRID), np.array(theirs[cls]),
                                      err_msg=name)
    np.testing.assert_array_equal(hedges.hedged(("any",), GRID), np.array(theirs["Any"]))


def _chains_model() -> str:
    """x in [0, 1] with one term ID whose degree is x; output y<k> is chain k of ID."""
    outs = "\n".join(f"output y{k} [0, 1]" for k in range(len(CHAINS)))
    rules = "\n".join(f"    if x is {' '.join(c)} ID then y{k} = 1" for k, c in enumerate(CHAINS))
    ys = ", ".join(f"y{k}" for k in range(len(CHAINS)))
    return (f"input x [0, 1] {{\n  ID = tri(0, 1, 1)\n}}\n{outs}\n\ncontroller c(x) -> ({ys}) "
            f"{{\n  defuzzify weighted_sum\n  default 0\n  rules {{\n{rules}\n  }}\n}}\n")


def test_chains_through_the_language(tmp_path: Path) -> None:
    path = tmp_path / "chains.fz"
    path.write_text(_chains_model(), encoding="utf-8")
    ctrl = fuzzydsl.compile(fuzzydsl.load(path)).controller()
    got = ctrl.evaluate(x=GRID)
    for k, chain in enumerate(CHAINS):
        want = np.array([_chain(chain, float(m)) for m in GRID])
        np.testing.assert_allclose(got[f"y{k}"], want, rtol=1e-14, atol=1e-15, err_msg=chain)


def test_the_ir_keeps_the_hedges_as_written() -> None:
    model = fuzzydsl.load(HEDGES_FZ).ir
    rules = model.controllers["sugeno_hedges"].rule_blocks[0].rules
    first = rules[0].condition.model_dump()
    assert first["args"][0] == {"op": "is", "port": "x", "term": "LOW", "args": [],
                                "hedges": ["extremely"]}
    # a leading `not` is the negation it always was; the rest stay hedges
    assert rules[2].condition.model_dump()["args"][0] == {
        "op": "not", "port": None, "term": None,
        "args": ({"op": "is", "port": "x", "term": "HIGH", "args": [], "hedges": ["somewhat"]},)}
    assert rules[2].condition.model_dump()["args"][1] == {
        "op": "any", "port": "z", "term": None, "args": []}
    # without hedges a dump reads as before hedges existed
    plain = fuzzydsl.load(VALID / "mamdani.fz").ir
    assert "hedges" not in json.dumps(plain.model_dump(mode="json"))


def test_printed_model_reads_back_equal(tmp_path: Path) -> None:
    model = fuzzydsl.load(HEDGES_FZ).ir
    printed = EXACT.model(model)
    assert "x is very not LOW" in printed and "x is not any" in printed
    again = fuzzydsl.load(tmp_path / "printed.fz", text=printed).ir
    assert again == model


def test_fll_and_fcl_round_trips(tmp_path: Path) -> None:
    loaded = fuzzydsl.load(HEDGES_FZ)
    model = fuzzydsl.compile(loaded)
    rng = np.random.default_rng(3)
    x, z = rng.uniform(0, 10, 500), rng.uniform(0, 1, 500)
    # FCL has no einstein_product: the Sugeno controller goes through FLL only.
    for name, fmt in [("sugeno_hedges", "fll"), ("mamdani_hedges", "fll"),
                      ("mamdani_hedges", "fcl")]:
        text = export_model(loaded, fmt, controller=name)
        if name == "sugeno_hedges":
            assert "if x is very not LOW or z is seldom POS" in text
            assert "x is not any or z is not extremely POS" in text
        if fmt == "fcl":
            assert "x IS EXTREMELY NOT HIGH OR z IS VERY POS" in text
        fz = import_model(tmp_path / f"{name}.{fmt}", fmt, text=text)
        back = fuzzydsl.compile(fuzzydsl.load(tmp_path / f"{name}.fz", text=fz))
        want = model.controllers[name].evaluate_array(np.stack([x, z], axis=1))
        got = back.controller().evaluate_array(np.stack([x, z], axis=1))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=(name, fmt))


@requires_peer
@pytest.mark.parametrize("name", ["sugeno_hedges", "mamdani_hedges"])
def test_as_pyfuzzylite_controllers(name: str, tmp_path: Path) -> None:
    loaded = fuzzydsl.load(HEDGES_FZ)
    path = tmp_path / f"{name}.fll"
    path.write_text(export_model(loaded, "fll", controller=name), encoding="utf-8")
    x, z = (g.ravel() for g in np.meshgrid(np.linspace(0, 10, 41), np.linspace(0, 1, 41)))
    peer = run_peer(path, {"x": x, "z": z})
    ours = fuzzydsl.compile(loaded).controllers[name].evaluate(x=x, z=z)
    for out, value in ours.items():
        np.testing.assert_allclose(value, peer[out], rtol=0, atol=1e-9, err_msg=(name, out))


def test_any_reads_no_input_under_nan_ignore(tmp_path: Path) -> None:
    """fuzzylite's `any` is 1 whatever the input, NaN too: the rule is not dropped."""
    text = HEDGES_FZ.read_text(encoding="utf-8").replace(
        "  kind mamdani\n", "  kind mamdani\n  nan ignore\n")
    ctrl = fuzzydsl.compile(fuzzydsl.load(tmp_path / "h.fz", text=text)).controllers[
        "mamdani_hedges"]
    # z is NaN and x lies where no other rule fires: only `x is any` (weight 0.1) fires.
    y = ctrl.evaluate(x=np.array([9.0, np.nan]), z=np.array([np.nan, 0.5]))["y"]
    assert np.all(np.isfinite(y))


@pytest.mark.parametrize(("rule", "message"), [
    ("if x is very UNKNOWN then u = UP", "'UNKNOWN' is not a term of 'x'"),
    ("if w is any then u = UP", "'w' is not an input of controller 'sugeno_hedges'"),
])
def test_positioned_errors(rule: str, message: str, tmp_path: Path) -> None:
    text = HEDGES_FZ.read_text(encoding="utf-8").replace(
        "if x is extremely LOW and z is very very NEG then u = DOWN", rule)
    with pytest.raises(FuzzyDslError) as err:
        fuzzydsl.load(tmp_path / "h.fz", text=text)
    d = err.value.diagnostics[0]
    assert message in d.message and d.span is not None and d.span.line == 26


# fuzzylite 6's FisExporter output for the rules below (`fuzzylite -i E.fll -of fis`):
# the hedge as a fraction of the term index, one leading `not` as the sign, `any` 0.99.
FUZZYLITE_FIS_RULES = {
    "1.010000000 , 1.000000000 (1.000000000) : 1": "x is seldom A",
    "2.050000000 , 1.000000000 (1.000000000) : 1": "x is somewhat B",
    "-2.010000000 , 1.000000000 (1.000000000) : 1": "x is not seldom B",
    "-1.300000000 , 1.000000000 (1.000000000) : 1": "x is not extremely A",
    "2.400000000 , 1.000000000 (1.000000000) : 1": "x is very very B",
    "-0.990000000 , 1.000000000 (1.000000000) : 1": "x is not any",
    "0.990000000 , 1.000000000 (0.5) : 1": "x is any",
}
FIS_HEAD = ("[System]\nName='h'\nType='sugeno'\nNumInputs=1\nNumOutputs=1\nNumRules=7\n"
            "AndMethod='min'\nOrMethod='max'\nImpMethod='prod'\nAggMethod='sum'\n"
            "DefuzzMethod='wtaver'\n\n[Input1]\nName='x'\nRange=[0 1]\nNumMFs=2\n"
            "MF1='A':'trimf',[0 1 1]\nMF2='B':'trimf',[0 0 1]\n\n[Output1]\nName='y'\n"
            "Range=[0 1]\nNumMFs=1\nMF1='c':'constant',[1]\n\n[Rules]\n")


def test_fis_hedge_fractions_read_and_written(tmp_path: Path) -> None:
    text = FIS_HEAD + "\n".join(FUZZYLITE_FIS_RULES) + "\n"
    fz = import_model(tmp_path / "h.fis", "fis", text=text, out_path=tmp_path / "h.fz")
    for cond in FUZZYLITE_FIS_RULES.values():
        assert f"if {cond} then" in fz
    loaded = fuzzydsl.load(tmp_path / "h.fz", text=fz)
    rules = export_model(loaded, "fis").split("[Rules]\n", 1)[1].splitlines()
    assert rules == ["1.01, 1 (1) : 1", "2.05, 1 (1) : 1", "-2.01, 1 (1) : 1",
                     "-1.3, 1 (1) : 1", "2.4, 1 (1) : 1", "-0.99, 1 (1) : 1",
                     "0.99, 1 (0.5) : 1"]


def test_fis_refuses_the_hedges_it_cannot_write(tmp_path: Path) -> None:
    loaded = fuzzydsl.load(HEDGES_FZ)
    with pytest.raises(FormatError, match="FIS writes no hedges 'extremely not'"):
        export_model(loaded, "fis", controller="mamdani_hedges")
