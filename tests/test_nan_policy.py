"""NaN inputs follow each controller's declared policy (`nan error | default | ignore`), the same
on every backend, against outputs computed here from the membership formulas by hand."""

from __future__ import annotations

import json
import math
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from peer_support import requires_peer, run_peer
from reference_shapes import trap, tri

import fuzzydsl
from fuzzydsl.api import CompiledModel
from fuzzydsl.backends.emit_python import emit_module
from fuzzydsl.backends.nan_policy import NanInputError
from fuzzydsl.backends.selection import numba_available, system_evaluator_for
from fuzzydsl.formats import export_model, import_model

F64 = NDArray[np.float64]
NAN = math.nan

# Two inputs; rule 1 reads d, rules 2 and 3 read e, rule 4 reads both.
TERMS = {
    "tri": ("N = tri(0, 0, 1)  F = trap(0.5, 1, 2, 2)",
            "N = tri(0, 0, 1.2)  F = tri(0, 1, 2)"),
    "gauss": ("N = gauss(0, 0.6)  F = gauss(2, 0.8)",
              "N = gauss(0, 0.7)  F = gauss(1.5, 0.5)"),
}
SUGENO_RULES = """    if d is N then v = 0.25
    if e is F then v = 1.0
    if e is not N then v = 0.5
    if d is F and e is N then v = 2"""
MAMDANI_RULES = SUGENO_RULES.replace("v = 0.25", "v is A").replace("v = 1.0", "v is B") \
    .replace("v = 0.5", "v is B").replace("v = 2", "v is C")
RESOLUTION = 200


def model_text(shapes: str, kind: str, policy: str | None, rules: str | None = None) -> str:
    d_terms, e_terms = TERMS[shapes]
    out_terms = "{ A = tri(0, 0.25, 0.5)  B = tri(0.5, 1, 1.5)  C = tri(1.5, 2, 2) }"
    output = (f"output v [0, 2] resolution {RESOLUTION} {out_terms}" if kind == "mamdani"
              else "output v [0, 2]")
    body = rules if rules is not None else (MAMDANI_RULES if kind == "mamdani"
                                            else SUGENO_RULES)
    return f"""input d [0, 2] {{ {d_terms} }}
input e [0, 2] {{ {e_terms} }}
{output}
controller c(d, e) -> (v) {{
  kind {kind}
  default 1.5
{f"  nan {policy}" if policy else ""}
  rules {{
{body}
  }}
}}
"""


def build(tmp_path: Path, text: str) -> CompiledModel:
    return fuzzydsl.compile(fuzzydsl.load(tmp_path / "m.fz", text=text))


# ---- the formulas, written out again ---------------------------------------------------------


def gauss(x: float, a: float, s: float) -> float:
    return math.exp(-(((x - a) / s) ** 2))


MU: dict[str, Callable[[float, float], tuple[float, float, float, float]]] = {
    "tri": lambda d, e: (tri(d, 0, 0, 1), trap(d, 0.5, 1, 2, 2), tri(e, 0, 0, 1.2),
                         tri(e, 0, 1, 2)),
    "gauss": lambda d, e: (gauss(d, 0, 0.6), gauss(d, 2, 0.8), gauss(e, 0, 0.7),
                           gauss(e, 1.5, 0.5)),
}
READS = [("d",), ("e",), ("e",), ("d", "e")]
CONSEQUENT = [0.25, 1.0, 0.5, 2.0]
OUT_TERM = [0, 1, 1, 2]  # A, B, B, C
OUT_SETS = [(0, 0.25, 0.5), (0.5, 1, 1.5), (1.5, 2, 2)]


def expected(shapes: str, kind: str, policy: str, d: float, e: float) -> float:
    """One sample by hand: firing strengths, rules dropped by the policy, then the output."""
    nan = {"d": math.isnan(d), "e": math.isnan(e)}
    if policy == "default" and any(nan.values()):
        return 1.5
    dn, df, en, ef = MU[shapes](0.0 if nan["d"] else d, 0.0 if nan["e"] else e)
    fire = [dn, ef, 1.0 - en, df * en]
    fire = [0.0 if any(nan[i] for i in reads) else f for f, reads in zip(fire, READS, strict=True)]
    if kind == "sugeno":
        den = sum(fire)
        return sum(f * c for f, c in zip(fire, CONSEQUENT, strict=True)) / den if den > 0 else 1.5
    grid = [(k + 0.5) * 2.0 / RESOLUTION for k in range(RESOLUTION)]
    sets = list(zip(fire, OUT_TERM, strict=True))
    agg = [max(min(f, tri(g, *OUT_SETS[t])) for f, t in sets) for g in grid]
    area = sum(agg)
    return sum(g * a for g, a in zip(grid, agg, strict=True)) / area if area > 0 else 1.5


# ---- the backends ------------------------------------------------------------------------------


def emitted(compiled: CompiledModel) -> types.ModuleType:
    plans = [c.plan for c in compiled.controllers.values()]
    source = emit_module("m.fz", plans, list(compiled.systems.values()), [], [])
    module = types.ModuleType("generated")
    exec(compile(source, "generated", "exec"), module.__dict__)  # our own generated code
    return module


def run(backend: str, compiled: CompiledModel, x: F64) -> F64:
    if backend == "python":
        return emitted(compiled).c(x[:, 0], x[:, 1])["v"][:, None]
    return compiled.controller().evaluate_array(x, backend=backend)


BACKENDS = ["numpy", "python",
            pytest.param("numba", marks=pytest.mark.skipif(not numba_available(),
                                                           reason="numba is not installed"))]
SAMPLES = np.array([[NAN, 0.3], [0.4, NAN], [NAN, NAN], [0.2, 0.8], [1.3, 0.1], [NAN, 1.9]])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", ["sugeno", "mamdani"])
@pytest.mark.parametrize("shapes", ["tri", "gauss"])
@pytest.mark.parametrize("policy", ["default", "ignore"])
def test_policy_gives_the_hand_computed_outputs(tmp_path: Path, backend: str, kind: str,
                                                shapes: str, policy: str) -> None:
    compiled = build(tmp_path, model_text(shapes, kind, policy))
    got = run(backend, compiled, SAMPLES)[:, 0]
    want = [expected(shapes, kind, policy, d, e) for d, e in SAMPLES]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    assert 1.5 in want and len(set(np.round(want, 9))) > 2  # defaults and real averages


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", ["sugeno", "mamdani"])
@pytest.mark.parametrize("shapes", ["tri", "gauss"])
@pytest.mark.parametrize("declared", [None, "error"])
def test_error_policy_names_the_input_and_first_sample(tmp_path: Path, backend: str,
                                                       kind: str, shapes: str,
                                                       declared: str | None) -> None:
    compiled = build(tmp_path, model_text(shapes, kind, declared))
    x = np.array([[0.5, 0.5], [0.2, 0.7], [0.1, NAN], [NAN, 0.3]])
    error = ValueError if backend == "python" else NanInputError
    message = ("controller 'c': input 'e' is NaN at sample 2 (declare `nan default` or "
               "`nan ignore` in the controller to accept NaN inputs)")
    with pytest.raises(error) as exc:
        run(backend, compiled, x)
    assert str(exc.value) == message
    if isinstance(exc.value, NanInputError):
        assert (exc.value.input, exc.value.index) == ("e", 2)
    finite = run(backend, compiled, x[:2])[:, 0]  # without NaN, nothing changes
    np.testing.assert_allclose(finite, [expected(shapes, kind, "error", d, e) for d, e in x[:2]],
                               rtol=1e-12)


@pytest.mark.parametrize("shapes", ["tri", "gauss"])
def test_membership_of_nan_is_never_one(tmp_path: Path, shapes: str) -> None:
    """The bug this policy replaced: a NaN met the trapezoid's shoulders as full membership."""
    from fuzzydsl.lang.membership import gauss as gauss_formula
    from fuzzydsl.lang.membership import trap as trap_formula
    from fuzzydsl.lang.membership import tri as tri_formula

    nan = np.array([NAN])
    for mu in (tri_formula(nan, 0.0, 0.0, 1.0), trap_formula(nan, 0.0, 0.0, 1.0, 1.0),
               trap_formula(nan, 0.0, 0.5, 0.5, 1.0), gauss_formula(nan, 0.0, 1.0)):
        assert mu[0] != 1.0  # NaN or 0
    module = emitted(build(tmp_path, model_text(shapes, "sugeno", None)))
    assert module._tri(nan, 0.0, 0.0, 1.0)[0] == 0.0
    assert module._trap(nan, 0.0, 0.0, 1.0, 1.0)[0] == 0.0


def test_ir_keeps_the_default_policy_out_of_dumps(tmp_path: Path) -> None:
    for policy, dumped in ((None, None), ("error", None), ("default", "default"),
                           ("ignore", "ignore")):
        ctrl = fuzzydsl.load(tmp_path / "m.fz", text=model_text("tri", "sugeno", policy)
                             ).ir.controllers["c"]
        assert ctrl.model_dump().get("nan_policy", None) == dumped
        assert ("nan_policy" in ctrl.model_dump()) == (dumped is not None)
        assert ctrl.nan == (policy or "error")


def test_fmt_and_diff_show_the_policy(tmp_path: Path) -> None:
    a, b = tmp_path / "a.fz", tmp_path / "b.fz"
    a.write_text(model_text("tri", "sugeno", None).replace("default 1.5\n", "default 1.5\n"
                                                           "  nan    ignore\n"))
    b.write_text(model_text("tri", "sugeno", "default"))
    fmt = run_cli(["fmt", str(a)])
    assert fmt.status == 0 and "\n  nan ignore\n" in fmt.stdout
    diff = run_cli(["diff", str(a), str(b)])
    assert diff.status == 1
    assert "~ controller c: nan: ignore -> default" in diff.stdout


# ---- ignore = the controller without the input's rules ------------------------------------------

CONDITIONS = ["d is N", "d is F", "e is N", "e is F", "d is not F", "e is not N"]


@st.composite
def rule_sets(draw: st.DrawFn) -> list[tuple[str, str, float]]:
    """Rules as (condition text, how it joins, consequent value)."""
    rules = []
    for _ in range(draw(st.integers(1, 6))):
        atoms = draw(st.lists(st.sampled_from(CONDITIONS), min_size=1, max_size=3))
        join = draw(st.sampled_from([" and ", " or "]))
        rules.append((join.join(atoms), join, draw(st.floats(0, 2))))
    return rules


@settings(max_examples=30, deadline=None)
@given(rules=rule_sets(), e=st.floats(0, 2), shapes=st.sampled_from(["tri", "gauss"]),
       kind=st.sampled_from(["sugeno", "mamdani"]))
def test_ignore_equals_removing_the_inputs_rules(tmp_path_factory: pytest.TempPathFactory,
                                                 rules: list[tuple[str, str, float]],
                                                 e: float, shapes: str, kind: str) -> None:
    tmp = tmp_path_factory.mktemp("prop")

    def text(keep: list[tuple[str, str, float]]) -> str:
        lines = [f"    if {cond} then " + (f"v is {'ABC'[min(2, int(val))]}" if kind == "mamdani"
                                             else f"v = {val!r}") for cond, _, val in keep]
        return model_text(shapes, kind, "ignore", "\n".join(lines))

    without_d = [r for r in rules if "d is" not in r[0]]
    whole = build(tmp, text(rules))
    x = np.array([[NAN, e]])
    for backend in ("numpy", "python"):
        got = run(backend, whole, x)
        if without_d:
            want = run(backend, build(tmp, text(without_d)), np.array([[0.7, e]]))
        else:
            want = np.array([[1.5]])  # no rule left: the default
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


# ---- systems and the CLI ------------------------------------------------------------------------

SYSTEM = """
system s(a: d, b: e) -> (out: v) {
  u[i] = c(a, b) for i in 1..2
  w = c(a / b, b)
  out = u[2].v + w.v
}
"""


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not numba_available(), reason="numba is not installed"))])
@pytest.mark.parametrize("policy", [None, "default", "ignore"])
def test_a_nan_made_inside_a_system_follows_the_readers_policy(tmp_path: Path, backend: str,
                                                               policy: str | None) -> None:
    compiled = build(tmp_path, model_text("tri", "sugeno", policy) + SYSTEM)
    f = system_evaluator_for(compiled.systems["s"], backend)
    a, b = np.array([0.4, 0.0, 0.3]), np.array([0.5, 0.0, 0.8])  # 0 / 0 in sample 1
    if policy is None:
        with pytest.raises(NanInputError) as exc:
            f(a=a, b=b)
        assert str(exc.value).startswith("system 's', node w (controller 'c'): input 'd' is "
                                         "NaN at sample 1 (")
        return
    got = f(a=a, b=b)["out"]
    want = [expected("tri", "sugeno", "error", x, y)
            + expected("tri", "sugeno", policy, x / y if y else NAN, y)
            for x, y in zip(a, b, strict=True)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_emitted_system_follows_the_policy(tmp_path: Path) -> None:
    module = emitted(build(tmp_path, model_text("tri", "sugeno", "ignore") + SYSTEM))
    with np.errstate(invalid="ignore"):
        got = module.s(np.array([0.4, 0.0]), np.array([0.5, 0.0]))["out"]
    want = [expected("tri", "sugeno", "error", 0.4, 0.5)
            + expected("tri", "sugeno", "ignore", 0.8, 0.5),
            expected("tri", "sugeno", "error", 0.0, 0.0)
            + expected("tri", "sugeno", "ignore", NAN, 0.0)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_explain_nan_under_error_is_one_line_and_exit_2() -> None:
    model = Path(__file__).parents[1] / "models" / "target_flc.fz"
    run = run_cli(["explain", str(model), "--input", "d=nan", "--input", "phi=0.2"])
    assert run.status == 2
    assert run.stdout == ""
    assert run.stderr == ("fuzzydsl: error: controller 'target': input 'd' is NaN at sample 0 "
                          "(declare `nan default` or `nan ignore` in the controller to accept "
                          "NaN inputs)\n")


def test_explain_under_ignore_shows_only_the_kept_rules(tmp_path: Path) -> None:
    path = tmp_path / "m.fz"
    path.write_text(model_text("gauss", "sugeno", "ignore"))
    run = run_cli(["explain", str(path), "--input", "d=nan", "--input", "e=1", "--all", "--json"])
    assert run.status == 0
    report = json.loads(run.stdout)["nodes"][0]
    fired = {r["index"] for r in report["rules"] if r["strength"] > 0}
    assert fired == {1, 2}  # the rules reading only e
    assert report["outputs"]["v"] == pytest.approx(expected("gauss", "sugeno", "ignore", NAN, 1))


# ---- fuzzylite: what `ignore` matches, and what import writes ------------------------------------


@requires_peer
@pytest.mark.parametrize("kind", ["sugeno", "mamdani"])
@pytest.mark.parametrize("shapes", ["tri", "gauss"])
def test_ignore_gives_pyfuzzylites_outputs(tmp_path: Path, kind: str, shapes: str) -> None:
    loaded = fuzzydsl.load(tmp_path / "m.fz", text=model_text(shapes, kind, "ignore"))
    fll = tmp_path / "m.fll"
    fll.write_text(export_model(loaded, "fll"))
    cols = {"d": SAMPLES[:, 0], "e": SAMPLES[:, 1]}
    ours = fuzzydsl.compile(loaded).controller().evaluate(**cols)["v"]
    np.testing.assert_allclose(ours, run_peer(fll, cols)["v"], rtol=1e-9, atol=1e-9)


@requires_peer
@pytest.mark.parametrize(("name", "policy"), [("hand_sugeno", "default"),
                                              ("hand_mamdani", "ignore")])
def test_imported_engines_declare_fuzzylites_nan_behaviour(tmp_path: Path, name: str,
                                                           policy: str) -> None:
    """A first-order engine: fuzzylite's Linear term multiplies every input, so any NaN makes
    the output NaN, then its default; otherwise the rules reading the NaN are dropped."""
    source = Path(__file__).parent / "fixtures" / "formats" / f"{name}.fll"
    out = tmp_path / f"{name}.fz"
    text = import_model(source, out_path=out)
    assert f"\n  nan {policy}\n" in text
    ctrl = fuzzydsl.compile(fuzzydsl.load(out, text=text)).controller()
    rng = np.random.default_rng(3)
    cols = {}
    for j, var in enumerate(ctrl.inputs):
        v = rng.uniform(ctrl.plan.input_lo[j], ctrl.plan.input_hi[j], 60)
        v[j::3] = NAN  # NaN in each input in turn, and rows without
        cols[var] = v
    ours, peer = ctrl.evaluate(**cols), run_peer(source, cols)
    for output, values in ours.items():
        np.testing.assert_allclose(values, peer[output], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("policy", ["default", "ignore"])
def test_per_sample_slots_reach_the_nan_rows(tmp_path: Path, backend: str, policy: str) -> None:
    """A tunable default, one slot row per sample: each NaN row takes its own row's value."""
    text = model_text("tri", "sugeno", policy).replace("default 1.5", "default 1.5 tunable [0, 2]")
    compiled = build(tmp_path, text)
    x = np.array([[NAN, NAN], [0.2, 0.8], [NAN, 0.3], [NAN, NAN]])
    rows = np.array([[0.1], [0.2], [0.3], [0.4]])
    if backend == "python":
        got = emitted(compiled).c(x[:, 0], x[:, 1], slots=rows)["v"]
    else:
        got = compiled.controller().evaluate_array(x, rows, backend=backend)[:, 0]
    third = 0.3 if policy == "default" else expected("tri", "sugeno", policy, NAN, 0.3)
    want = [0.1, expected("tri", "sugeno", policy, 0.2, 0.8), third, 0.4]
    np.testing.assert_allclose(got, want, rtol=1e-12)


FIRST_ORDER = """    if d is N then v = 0.5 * e + 0.25
    if e is F then v = 1.0
    if e is N then v = 0.75 * d"""


@pytest.mark.parametrize("backend", BACKENDS)
def test_ignore_drops_a_first_order_rule_whose_consequent_reads_the_nan(tmp_path: Path,
                                                                        backend: str) -> None:
    compiled = build(tmp_path, model_text("tri", "sugeno", "ignore", FIRST_ORDER))
    x = np.array([[0.2, NAN], [NAN, 0.8], [0.2, 0.8]])
    got = run(backend, compiled, x)[:, 0]

    def by_hand(d: float, e: float) -> float:
        rules = [(tri(d, 0, 0, 1), 0.5 * e + 0.25, ("d", "e")),
                 (tri(e, 0, 1, 2), 1.0, ("e",)),
                 (tri(e, 0, 0, 1.2), 0.75 * d, ("e", "d"))]
        nan = {"d": math.isnan(d), "e": math.isnan(e)}
        kept = [(w, z) for w, z, reads in rules if not any(nan[i] for i in reads)]
        den = sum(w for w, _ in kept)
        return sum(w * z for w, z in kept) / den if den > 0 else 1.5

    # (0.2, NaN): every rule reads e, so none is left; (NaN, 0.8): rule 2 alone.
    want = [by_hand(d, e) for d, e in x]
    assert want[:2] == [1.5, 1.0]
    np.testing.assert_allclose(got, want, rtol=1e-12)
