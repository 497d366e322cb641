"""Tuning constraints (`tie`, `monotone`, `ordered`): every decoded individual keeps them,
the errors are positioned, and tuned values written back reload under the same constraints.

The invariants are checked on the decoded slot values laid back into their tables by name,
by loops written here, not through the relations `fuzzydsl.lang.constraints` derives.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURES, ROOT, fixture_pairs, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzzydsl
from fuzzydsl.lang import constraints
from fuzzydsl.lang.checks import coverage
from fuzzydsl.lang.constraints import slot_constraints
from fuzzydsl.review.fmt import format_checked
from fuzzydsl.tune.genome import search_space
from fuzzydsl.tune.splice import tuned_texts, written_value

CONSTRAINT_FIXTURES = FIXTURES / "constraints"
TIED = ROOT / "models" / "variants" / "tied" / "khepera_hierarchy.fz"
LO, HI = 0.0, 20.0


@st.composite
def tied_tables(draw: st.DrawFn) -> tuple[str, list[list[float]], list[list[bool]], bool]:
    """A model with T2 tied to T1 mirrored in b, both monotone in a (and maybe in b),
    partly tunable: the text, T1's starting values, which cells are slots, and whether
    the b axis is constrained too."""
    rows, cols = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    base, dr, dc = draw(st.integers(1, 3)), draw(st.integers(0, 2)), draw(st.integers(0, 2))
    values = [[float(base + i * dr + j * dc) for j in range(cols)] for i in range(rows)]
    tunable = [[draw(st.booleans()) for _ in range(cols)] for _ in range(rows)]
    along_b = draw(st.booleans())
    a_names = [f"A{i}" for i in range(rows)]
    b_names = [f"B{j}" for j in range(cols)]

    def grid(name: str, mirrored: bool) -> str:
        lines = [f"table {name}(a, b) bounds [{LO:g}, {HI:g}] {{",
                 "  a \\ b | " + " ".join(b_names)]
        for i in range(rows):
            js = range(cols - 1, -1, -1) if mirrored else range(cols)
            cells = [f"{values[i][j]:g}{'~' if tunable[i][j] else ''}" for j in js]
            lines.append(f"  {a_names[i]} | " + " ".join(cells))
        return "\n".join([*lines, "}"])

    text = "\n".join([
        f"input a [0, 1] {{ {' '.join(a_names)} = tri_partition() }}",
        f"input b [0, 1] {{ {' '.join(b_names)} = tri_partition() }}",
        "output y [0, 100]",
        grid("T1", False), grid("T2", True),
        "controller k(a, b) -> (y) {\n  default 0\n  y = table T1\n}",
        "tie T2(p, q) = T1(p, -q)",
        "monotone T1 along a nondecreasing" + (", b nondecreasing" if along_b else ""),
        "monotone T2 along a nondecreasing" + (", b nonincreasing" if along_b else ""),
        "",
    ])
    return text, values, tunable, along_b


def _cells(model: fuzzydsl.LoadedModel, values: dict[str, float], rows: int, cols: int,
           start: list[list[float]]) -> dict[str, np.ndarray]:
    """T1 and T2 as grids: a decoded value where a cell is a slot, else its fixed value."""
    out = {}
    for table in ("T1", "T2"):
        g = np.empty((rows, cols))
        for i in range(rows):
            for j in range(cols):
                name = f"{table}[A{i},B{j}]"
                fixed = start[i][j] if table == "T1" else start[i][cols - 1 - j]
                g[i, j] = values.get(name, fixed)
        out[table] = g
    return out


# Each example loads a model: 30 of them keep the test fast.
@settings(max_examples=30)
@given(tied_tables(), st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_decoded_individuals_keep_ties_mirrors_and_monotone_exactly(
        case: tuple[str, list[list[float]], list[list[bool]], bool], seed: int,
        population: int) -> None:
    text, start, _, along_b = case
    model = fuzzydsl.load("tied.fz", text=text)
    slots = model.slots
    space = search_space(slot_constraints(model.ir, slots), slots, list(range(len(slots))))
    rows, cols = len(start), len(start[0])
    rng = np.random.default_rng(seed)
    # Genes anywhere, even outside their bounds (CMA-ES may propose such): still feasible.
    genes = rng.uniform(space.lower - 5, space.upper + 5, size=(population, len(space.lower)))
    if len(space.lower):
        genes[0] = space.genes(slots.values[space.indices])
    decoded = space.values(genes)
    for row in decoded:
        named = {slots.slots[i].name: float(v) for i, v in zip(space.indices, row, strict=True)}
        grids = _cells(model, named, rows, cols, start)
        t1, t2 = grids["T1"], grids["T2"]
        assert np.array_equal(t2, t1[:, ::-1])  # the mirror, exactly
        assert (np.diff(t1, axis=0) >= 0).all() and (np.diff(t2, axis=0) >= 0).all()
        if along_b:
            assert (np.diff(t1, axis=1) >= 0).all() and (np.diff(t2, axis=1) <= 0).all()
        assert ((t1 >= LO) & (t1 <= HI)).all()
    if len(space.lower):  # the model's own values decode to themselves
        assert np.array_equal(decoded[0], slots.values[space.indices])


@settings(max_examples=30)
@given(tied_tables(), st.integers(0, 2**32 - 1))
def test_tuned_values_written_back_reload_under_the_constraints(
        case: tuple[str, list[list[float]], list[list[bool]], bool], seed: int) -> None:
    text, *_ = case
    model = fuzzydsl.load("tied.fz", text=text)
    slots = model.slots
    space = search_space(slot_constraints(model.ir, slots), slots, list(range(len(slots))))
    if not space.indices:
        return
    genes = np.random.default_rng(seed).uniform(space.lower, space.upper)
    best = space.value(genes)
    tuned = tuned_texts(slots, list(best), space.indices, {"tied.fz": text})
    again = fuzzydsl.load("tied.fz", text=tuned.texts["tied.fz"])  # raises if one is broken
    assert again.ir.constraints == model.ir.constraints
    for i, v in zip(space.indices, best, strict=True):
        s = slots.slots[i]
        assert again.slots.values[again.slots.index(s.name)] == written_value(v, s.lo, s.hi)


def _decoded(model: fuzzydsl.LoadedModel, seed: int) -> list[dict[str, float]]:
    """Eight individuals of genes drawn anywhere (even outside their bounds, as CMA-ES may
    propose them), decoded to every slot's value by name."""
    slots = model.slots
    space = search_space(slot_constraints(model.ir, slots), slots, list(range(len(slots))))
    genes = np.random.default_rng(seed).uniform(space.lower - 1, space.upper + 1,
                                                size=(8, len(space.lower)))
    return [{slots.slots[i].name: float(val) for i, val in zip(space.indices, row, strict=True)}
            for row in space.values(genes)]


ORDERED = """
input x [0, 1] {
  A = gauss(0.1 tunable [0, 0.3], 0.25 tunable [0.2, 0.4])
  B = gauss(0.5 tunable [0.2, 0.8], 0.25 tunable [0.2, 0.4])
  C = gauss_sd(0.9 tunable [0.7, 1], 0.15 tunable [0.12, 0.3])
}
ordered x
"""


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1))
def test_an_ordered_partition_stays_in_order_positive_and_covering(seed: int) -> None:
    decoded = _decoded(fuzzydsl.load("ordered.fz", text=ORDERED), seed)
    x = np.linspace(0, 1, 2001)
    for v in decoded:
        centres = [v["x.A.a"], v["x.B.a"], v["x.C.mean"]]
        widths = [v["x.A.sigma"], v["x.B.sigma"], v["x.C.sd"]]
        assert centres == sorted(centres) and min(widths) > 0
        mu = np.max([np.exp(-((x - centres[0]) / widths[0]) ** 2),
                     np.exp(-((x - centres[1]) / widths[1]) ** 2),
                     np.exp(-((x - centres[2]) ** 2) / (2 * widths[2] ** 2))], axis=0)
        assert mu.min() >= 1e-3


def test_the_cover_level_is_the_coverage_checks() -> None:
    assert constraints.THRESHOLD == coverage.THRESHOLD


def test_the_reach_of_a_gaussian_is_where_it_falls_to_the_level() -> None:
    for shape, reach in constraints.GAUSSIAN_REACH.items():
        mu = math.exp(-reach**2) if shape == "gauss" else math.exp(-reach**2 / 2)
        assert mu == pytest.approx(coverage.THRESHOLD)


@pytest.mark.parametrize(("model", "expected"), fixture_pairs(CONSTRAINT_FIXTURES, ".err"),
                         ids=lambda p: p.stem)
def test_impossible_constraints_are_positioned_errors(model: Path, expected: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(CONSTRAINT_FIXTURES)
    run = run_cli(["compile", model.name])
    assert run.status == 2
    assert run.stderr == expected.read_text(encoding="utf-8")


def test_the_paper_tables_tie_as_printed() -> None:
    """Table II is Table I mirrored in phi, cell by cell, in the paper: the tie loads, gives
    35 genes for the 70 cells, and the untouched tables decode to themselves."""
    model = fuzzydsl.load(TIED)
    slots = model.slots
    space = search_space(slot_constraints(model.ir, slots), slots,
                         slots.select(["VR[*", "VL[*"]))
    assert (len(space.indices), len(space.lower)) == (70, 35)
    current = slots.values[space.indices]
    assert np.array_equal(space.value(space.genes(current)), current)


def test_an_unconstrained_selection_searches_the_slots_themselves() -> None:
    model = fuzzydsl.load(ROOT / "models" / "khepera_hierarchy.fz")
    slots = model.slots
    chosen = slots.select(["VR[*", "VL[*"])
    space = search_space(slot_constraints(model.ir, slots), slots, chosen)
    assert space.genome is None and space.indices == chosen
    assert np.array_equal(space.lower, slots.lower[chosen])


def test_fmt_prints_the_constraints_back() -> None:
    messy = ("import \"lib/base.fz\"\ntie   A( p,q )=B(p , - q)\ntie A[ LO , N ]=A[LO,Z]\n"
             "monotone A along a nondecreasing ,b nondecreasing\nordered   a\n")
    tidy = ("import \"lib/base.fz\"\ntie A(p, q) = B(p, -q)\ntie A[LO,N] = A[LO,Z]\n"
            "monotone A along a nondecreasing, b nondecreasing\nordered a\n")
    assert format_checked(messy) == tidy
    assert format_checked(tidy) == tidy


def test_tune_searches_the_genes_and_writes_every_tied_cell(tmp_path: Path) -> None:
    # The target controller alone (it reads the tied tables) on one short free run: fast.
    (tmp_path / "scen.yaml").write_text("defaults: {t_max: 20}\nscenarios:\n"
                                        "  - {name: left, start: [0, 0], heading: 0, "
                                        "target: [250, 200]}\n")
    out = tmp_path / "target_flc.fz"
    run = run_cli(["tune", str(TIED.with_name("target_flc.fz")), "--scenarios",
                   str(tmp_path / "scen.yaml"), "--generations", "2", "--population", "4",
                   "--seed", "2", "--backend", "numpy", "-o", str(out)])
    assert run.status == 0, run.stderr
    assert "the optimiser searches 35 genes for these 70 slots" in run.stderr
    tuned = fuzzydsl.load(out)  # the tuned file keeps its constraints
    vr = np.array([[tuned.slots.values[tuned.slots.index(f"VR[{d},{p}]")]
                    for p in ("NL", "NM", "NS", "Z", "PS", "PM", "PL")]
                   for d in ("VS", "S", "M", "L", "VL")])
    vl = np.array([[tuned.slots.values[tuned.slots.index(f"VL[{d},{p}]")]
                    for p in ("NL", "NM", "NS", "Z", "PS", "PM", "PL")]
                   for d in ("VS", "S", "M", "L", "VL")])
    assert np.array_equal(vl, vr[:, ::-1])
    assert (np.diff(vr, axis=0) >= 0).all()
    assert "tie VL(d, phi) = VR(d, -phi)" in (tmp_path / "rules" / "velocity.fz").read_text()


def test_diff_shows_the_constraints_a_model_adds() -> None:
    run = run_cli(["diff", str(ROOT / "models" / "khepera_hierarchy.fz"), str(TIED)])
    added = [line.split("  (")[0] for line in run.stdout.splitlines() if line.startswith("+ ")]
    assert added == ["+ constraint: tie VL(d, phi) = VR(d, -phi)",
                     "+ constraint: monotone VR along d nondecreasing",
                     "+ constraint: monotone VL along d nondecreasing"]


FEET = """
input x [0, 10] {
  L = trap(-1, 0, 2 tunable [1.5, 3], 5 tunable [4, 6])
  M = tri(2 tunable [1, 2.5], 5 tunable [4, 6], 8 tunable [7, 9])
  H = trap(5 tunable [4, 6], 8 tunable [7, 9], 10, 11)
}
ordered x
"""


def _trap(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """A trapezoid written out: rising a..b, 1 on [b, c], falling c..d."""
    rise = np.where(x >= b, 1.0, (x - a) / (b - a) if b > a else 0.0)
    fall = np.where(x <= c, 1.0, (d - x) / (d - c) if d > c else 0.0)
    return np.clip(np.minimum(rise, fall), 0.0, 1.0)


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1))
def test_an_ordered_triangle_partition_keeps_its_points_in_order_and_covers(seed: int) -> None:
    decoded = _decoded(fuzzydsl.load("feet.fz", text=FEET), seed)
    x = np.linspace(0, 10, 2001)
    for v in decoded:
        terms = [(-1.0, 0.0, v["x.L.c"], v["x.L.d"]),
                 (v["x.M.a"], v["x.M.b"], v["x.M.b"], v["x.M.c"]),
                 (v["x.H.a"], v["x.H.b"], 10.0, 11.0)]
        for t in terms:
            assert list(t) == sorted(t) and t[3] > t[0]  # own points in order, width > 0
        for k in range(4):  # each point right of the same point of the term before
            assert [t[k] for t in terms] == sorted(t[k] for t in terms)
        mu = np.max([_trap(x, *t) for t in terms], axis=0)
        assert mu.min() >= 0.5 - 1e-12  # neighbours cross at 0.5 or above


CENTRED = """
input x [0, 10] {
  LOW = sigmoid(-2 tunable [-3, -1.5], 2 tunable [1, 3])
  MID = bell(2 tunable [1.5, 2.5], 2 tunable [1, 3], 5 tunable [4, 6])
  HIGH = sigmoid(2 tunable [1.5, 3], 8 tunable [7, 9])
}
ordered x
"""


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1))
def test_an_ordered_bell_and_sigmoid_partition_stays_in_order_and_covering(seed: int) -> None:
    decoded = _decoded(fuzzydsl.load("centred.fz", text=CENTRED), seed)
    x = np.linspace(0, 10, 2001)
    for v in decoded:
        centres = [v["x.LOW.c"], v["x.MID.c"], v["x.HIGH.c"]]
        assert centres == sorted(centres)
        assert v["x.LOW.a"] < 0 < v["x.HIGH.a"] and v["x.MID.a"] > 0 and v["x.MID.b"] > 0
        mu = np.max([1 / (1 + np.exp(-v["x.LOW.a"] * (x - centres[0]))),
                     1 / (1 + np.abs((x - centres[1]) / v["x.MID.a"]) ** (2 * v["x.MID.b"])),
                     1 / (1 + np.exp(-v["x.HIGH.a"] * (x - centres[2])))], axis=0)
        assert mu.min() >= 1e-3
