"""The GA behind `fuzzydsl tune`: convergence, bounds, determinism, checkpoints, Ctrl-C."""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzydsl.lang.diagnostics import FuzzyDslError
from fuzzydsl.tune import (
    GAResult,
    GASettings,
    GenerationStats,
    dump_settings,
    load_settings,
    parse_settings,
    reflect_into_bounds,
    run_ga,
    save_settings,
)

Cost = Callable[[np.ndarray], np.ndarray]


def shifted_sphere(centre: np.ndarray) -> Cost:
    """Sum of squared distances to `centre`, one cost per row."""
    return lambda pop: ((pop - centre) ** 2).sum(axis=1)


def bounds(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.full(n, -5.0), np.full(n, 5.0)


CENTRE = np.linspace(-3.0, 4.0, 10)


def assert_same(a: GAResult, b: GAResult) -> None:
    assert (a.best == b.best).all()
    assert a.best_cost == b.best_cost
    assert a.history == b.history
    assert a.generations_done == b.generations_done
    assert a.evaluations == b.evaluations
    assert a.interrupted == b.interrupted


class InterruptAt:
    """An evaluate that raises KeyboardInterrupt on call number `k` (0 = generation 0)."""

    def __init__(self, cost: Cost, k: int) -> None:
        self.cost, self.k, self.calls = cost, k, 0

    def __call__(self, pop: np.ndarray) -> np.ndarray:
        if self.calls == self.k:
            raise KeyboardInterrupt
        self.calls += 1
        return self.cost(pop)


# -- convergence -----------------------------------------------------------------------------


@pytest.mark.parametrize("n", [5, 10, 20])
def test_beats_random_search_with_the_same_budget(n: int) -> None:
    lo, hi = bounds(n)
    centre = np.linspace(-3.0, 4.0, n)
    cfg = GASettings(population=20, generations=300, seed=1, elite=2)
    result = run_ga(shifted_sphere(centre), lo, hi, cfg)

    budget = cfg.population * (cfg.generations + 1)
    assert result.evaluations == budget
    samples = np.random.default_rng(1).uniform(lo, hi, size=(budget, n))
    random_best = float(shifted_sphere(centre)(samples).min())
    tolerance = 0.05 * n
    assert result.best_cost < tolerance < random_best
    assert np.abs(result.best - centre).max() < 0.5


def test_default_settings_improve_on_the_initial_best() -> None:
    lo, hi = bounds(10)
    result = run_ga(shifted_sphere(CENTRE), lo, hi, GASettings())
    assert len(result.history) == GASettings().generations + 1
    assert result.best_cost < result.history[0].best_cost / 4


def test_best_so_far_never_gets_worse() -> None:
    lo, hi = bounds(10)
    result = run_ga(shifted_sphere(CENTRE), lo, hi, GASettings(elite=0, seed=3))
    best = [h.best_cost for h in result.history]
    assert best == sorted(best, reverse=True)
    assert result.best_cost == best[-1]
    assert shifted_sphere(CENTRE)(result.best[None, :])[0] == result.best_cost


def test_evaluate_gets_the_whole_population_each_generation() -> None:
    shapes: list[tuple[int, ...]] = []

    def cost(pop: np.ndarray) -> np.ndarray:
        shapes.append(pop.shape)
        return shifted_sphere(CENTRE)(pop)

    run_ga(cost, *bounds(10), GASettings(population=7, generations=5, elite=2))
    assert shapes == [(7, 10)] * 6


def test_nan_costs_rank_worst() -> None:
    def cost(pop: np.ndarray) -> np.ndarray:
        c = shifted_sphere(CENTRE)(pop)
        return np.where(pop[:, 0] > 0, np.nan, c)

    result = run_ga(cost, *bounds(10), GASettings(generations=20))
    assert np.isfinite(result.best_cost)
    assert result.best[0] <= 0


# -- bounds ---------------------------------------------------------------------------------


@st.composite
def bounded_problems(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, GASettings]:
    n = draw(st.integers(1, 6))
    finite = st.floats(-1e3, 1e3, allow_nan=False)
    lo = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    width = np.array(
        draw(st.lists(st.sampled_from([0.0, 1e-9, 0.5, 10.0, 500.0]), min_size=n, max_size=n))
    )
    population = draw(st.integers(2, 8))
    cfg = GASettings(
        population=population,
        generations=draw(st.integers(0, 6)),
        seed=draw(st.integers(0, 2**32)),
        crossover_rate=draw(st.floats(0, 1)),
        crossover_alpha=draw(st.floats(0, 3)),
        mutation_rate=draw(st.floats(0, 1)),
        mutation_scale=draw(st.floats(1e-6, 1)),
        tournament_size=draw(st.integers(1, population)),
        elite=draw(st.integers(0, population - 1)),
    )
    return lo, lo + width, cfg


@settings(max_examples=60, deadline=None)
@given(bounded_problems())
def test_every_individual_stays_within_bounds(
    problem: tuple[np.ndarray, np.ndarray, GASettings],
) -> None:
    lo, hi, cfg = problem
    seen: list[np.ndarray] = []

    def cost(pop: np.ndarray) -> np.ndarray:
        seen.append(pop)
        # A cost that pushes towards the upper bounds, so reflection is exercised.
        return -pop.sum(axis=1)

    result = run_ga(cost, lo, hi, cfg)
    assert len(seen) == cfg.generations + 1
    for pop in seen:
        assert ((pop >= lo) & (pop <= hi)).all()
    assert ((result.best >= lo) & (result.best <= hi)).all()


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-1e6, 1e6),
    st.sampled_from([0.0, 1e-6, 1.0, 37.5, 1e4]),
    st.floats(-1e9, 1e9),
)
def test_reflection_lands_inside_and_keeps_inside_values(lo: float, width: float, x: float) -> None:
    low, high = np.array([lo]), np.array([lo + width])
    y = reflect_into_bounds(np.array([x]), low, high)
    assert low[0] <= y[0] <= high[0]
    if low[0] <= x <= high[0]:
        assert y[0] == x


def test_reflection_mirrors_at_the_violated_bound() -> None:
    lo, hi = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    assert reflect_into_bounds(np.array([-2.0, 13.0]), lo, hi).tolist() == [2.0, 7.0]


# -- determinism and seeding ---------------------------------------------------------------


def test_same_seed_gives_identical_runs_and_other_seeds_differ() -> None:
    cfg = GASettings(generations=15, seed=42)
    first = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg)
    again = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg)
    other = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg.model_copy(update={"seed": 43}))
    assert_same(first, again)
    assert not (first.best == other.best).all()


def test_current_values_seed_generation_zero() -> None:
    current = np.linspace(-1.0, 1.0, 10)
    seen: list[np.ndarray] = []

    def cost(pop: np.ndarray) -> np.ndarray:
        seen.append(pop)
        return shifted_sphere(CENTRE)(pop)

    run_ga(cost, *bounds(10), GASettings(generations=0), current=current)
    assert (seen[0][0] == current).all()
    assert not (seen[0][1:] == current).all(axis=1).any()


def test_several_current_rows_seed_the_first_individuals() -> None:
    current = np.stack([np.full(10, 1.0), np.full(10, -1.0)])
    seen: list[np.ndarray] = []

    def cost(pop: np.ndarray) -> np.ndarray:
        seen.append(pop)
        return shifted_sphere(CENTRE)(pop)

    run_ga(cost, *bounds(10), GASettings(generations=0), current=current)
    assert (seen[0][:2] == current).all()


def test_seeding_can_be_switched_off() -> None:
    current = np.zeros(10)
    cfg = GASettings(generations=0, seed_with_current=False)
    seeded_off = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, current=current)
    unseeded = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg)
    assert_same(seeded_off, unseeded)


def test_with_elitism_the_result_is_never_worse_than_current() -> None:
    current = CENTRE + 0.01
    result = run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), current=current)
    assert result.best_cost <= shifted_sphere(CENTRE)(current[None, :])[0]


def test_current_outside_bounds_is_a_diagnostic() -> None:
    current = np.zeros(10)
    current[3] = 7.0
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), current=current)
    assert err.value.diagnostics[0].code == "T301"
    assert "slot 3" in str(err.value)


def test_bad_bounds_are_rejected() -> None:
    with pytest.raises(FuzzyDslError, match="slot 1"):
        run_ga(shifted_sphere(CENTRE[:2]), [0.0, 2.0], [1.0, 1.0], GASettings())
    with pytest.raises(ValueError, match="shape"):
        run_ga(shifted_sphere(CENTRE[:2]), [0.0, 0.0], [1.0], GASettings())


def test_wrong_cost_shape_is_reported() -> None:
    with pytest.raises(ValueError, match="expected \\(10,\\)"):
        run_ga(lambda pop: pop.sum(), *bounds(3), GASettings())


# -- checkpoint and resume -----------------------------------------------------------------


def test_resume_gives_exactly_the_uninterrupted_result(tmp_path: Path) -> None:
    cfg = GASettings(generations=10, seed=7)
    whole = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, current=np.zeros(10))

    ckpt = tmp_path / "ga.json"
    part = run_ga(
        shifted_sphere(CENTRE),
        *bounds(10),
        cfg.model_copy(update={"generations": 4}),
        current=np.zeros(10),
        checkpoint=ckpt,
    )
    assert part.generations_done == 4
    resumed = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, resume=ckpt, checkpoint=ckpt)
    assert_same(whole, resumed)
    assert json.loads(ckpt.read_text())["generation"] == 10


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 8), st.integers(0, 2**32), st.integers(2, 9), st.integers(0, 1))
def test_resume_from_any_generation_matches(
    stop: int, seed: int, population: int, elite: int
) -> None:
    cfg = GASettings(generations=8, seed=seed, population=population, elite=elite)
    whole = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg)
    with tempfile.TemporaryDirectory() as folder:
        ckpt = Path(folder) / "ga.json"
        run_ga(InterruptAt(shifted_sphere(CENTRE), stop + 1), *bounds(10), cfg, checkpoint=ckpt)
        assert_same(whole, run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, resume=ckpt))


def test_checkpoint_holds_the_complete_state(tmp_path: Path) -> None:
    ckpt = tmp_path / "ga.json"
    cfg = GASettings(generations=3)
    result = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, checkpoint=ckpt)
    doc = json.loads(ckpt.read_text())
    assert doc["generation"] == 3
    assert np.array(doc["population"]).shape == (10, 10)
    assert len(doc["costs"]) == 10
    assert doc["best"] == result.best.tolist()
    assert doc["best_cost"] == result.best_cost
    assert doc["lower"] == [-5.0] * 10
    assert GASettings.model_validate(doc["settings"]) == cfg
    assert doc["rng"]["bit_generator"] == "PCG64"
    assert len(doc["history"]) == 4


def test_resume_with_other_bounds_is_refused(tmp_path: Path) -> None:
    ckpt = tmp_path / "ga.json"
    cfg = GASettings(generations=2)
    run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, checkpoint=ckpt)

    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE[:8]), *bounds(8), cfg, resume=ckpt)
    assert err.value.diagnostics[0].code == "T202"
    assert "10 tunable slots, the model has 8" in str(err.value)

    lo, hi = bounds(10)
    hi[4] = 6.0
    with pytest.raises(FuzzyDslError, match="slot 4"):
        run_ga(shifted_sphere(CENTRE), lo, hi, cfg, resume=ckpt)


def test_resume_with_other_settings_is_refused(tmp_path: Path) -> None:
    ckpt = tmp_path / "ga.json"
    run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=2), checkpoint=ckpt)
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(mutation_rate=0.5), resume=ckpt)
    assert err.value.diagnostics[0].code == "T203"
    assert "mutation_rate=0.1 (now 0.5)" in str(err.value)


@pytest.mark.parametrize(
    "text",
    [
        "",
        "{not json",
        "[1, 2]",
        '{"format": "something else"}',
        '{"format": "fuzzydsl-ga-checkpoint", "version": 1}',
    ],
)
def test_damaged_checkpoint_is_a_diagnostic(tmp_path: Path, text: str) -> None:
    ckpt = tmp_path / "ga.json"
    ckpt.write_text(text)
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), resume=ckpt)
    assert err.value.diagnostics[0].code == "T201"


def test_missing_checkpoint_is_a_diagnostic(tmp_path: Path) -> None:
    with pytest.raises(FuzzyDslError, match="cannot read GA checkpoint"):
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), resume=tmp_path / "none.json")


def test_resume_past_the_last_generation_returns_at_once(tmp_path: Path) -> None:
    ckpt = tmp_path / "ga.json"
    done = run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=5), checkpoint=ckpt)
    calls: list[int] = []

    def cost(pop: np.ndarray) -> np.ndarray:
        calls.append(1)
        return shifted_sphere(CENTRE)(pop)

    again = run_ga(cost, *bounds(10), GASettings(generations=3), resume=ckpt)
    assert calls == []
    assert_same(done, again)


# -- Ctrl-C ---------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1, 3, 6])
def test_interrupt_returns_best_so_far_and_a_resumable_checkpoint(tmp_path: Path, k: int) -> None:
    cfg = GASettings(generations=10, seed=5)
    ckpt = tmp_path / "ga.json"
    interrupted = run_ga(InterruptAt(shifted_sphere(CENTRE), k), *bounds(10), cfg, checkpoint=ckpt)

    assert interrupted.interrupted
    assert interrupted.generations_done == k - 1
    short = run_ga(
        shifted_sphere(CENTRE), *bounds(10), cfg.model_copy(update={"generations": k - 1})
    )
    assert (interrupted.best == short.best).all()
    assert interrupted.best_cost == short.best_cost
    assert interrupted.history == short.history

    assert json.loads(ckpt.read_text())["generation"] == k - 1
    resumed = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, resume=ckpt)
    assert_same(resumed, run_ga(shifted_sphere(CENTRE), *bounds(10), cfg))


def test_interrupt_between_generations(tmp_path: Path) -> None:
    ckpt = tmp_path / "ga.json"
    seen: list[int] = []

    def on_generation(stats: GenerationStats) -> None:
        seen.append(stats.generation)
        if stats.generation == 2:
            raise KeyboardInterrupt

    cfg = GASettings(generations=10)
    result = run_ga(
        shifted_sphere(CENTRE), *bounds(10), cfg, checkpoint=ckpt, on_generation=on_generation
    )
    assert seen == [0, 1, 2]
    assert result.interrupted and result.generations_done == 2
    assert json.loads(ckpt.read_text())["generation"] == 2
    resumed = run_ga(shifted_sphere(CENTRE), *bounds(10), cfg, resume=ckpt)
    assert_same(resumed, run_ga(shifted_sphere(CENTRE), *bounds(10), cfg))


def test_interrupt_in_generation_zero_returns_the_current_values_unscored() -> None:
    current = np.zeros(10)
    result = run_ga(
        InterruptAt(shifted_sphere(CENTRE), 0), *bounds(10), GASettings(), current=current
    )
    assert result.interrupted and not result.evaluated
    assert (result.best == current).all()
    assert result.best_cost == np.inf and result.evaluations == 0


# -- progress reports ----------------------------------------------------------------------


def test_on_generation_reports_every_generation() -> None:
    reports: list[GenerationStats] = []
    result = run_ga(
        shifted_sphere(CENTRE), *bounds(10), GASettings(generations=4), on_generation=reports.append
    )
    assert [r.generation for r in reports] == [0, 1, 2, 3, 4]
    assert [r.best_cost for r in reports] == [h.best_cost for h in result.history]
    assert [r.mean_cost for r in reports] == [h.mean_cost for h in result.history]
    assert (reports[-1].best_individual == result.best).all()
    assert all(r.elapsed >= 0 for r in reports)


# -- settings (YAML) -----------------------------------------------------------------------


def test_settings_round_trip_through_yaml(tmp_path: Path) -> None:
    cfg = GASettings(population=24, generations=7, seed=9, mutation_scale=0.25, elite=3)
    path = tmp_path / "ga.yaml"
    save_settings(path, cfg)
    assert load_settings(path) == cfg
    assert parse_settings(dump_settings(GASettings())) == GASettings()


def test_partial_and_empty_settings_take_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "ga.yaml"
    path.write_text("# paper: 10 individuals\npopulation: 10\ngenerations: 80\n")
    assert load_settings(path) == GASettings(generations=80)
    path.write_text("")
    assert load_settings(path) == GASettings()


def test_malformed_yaml_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "ga.yaml"
    path.write_text("population: 10\ngenerations: [40\nseed: 1\n")
    with pytest.raises(FuzzyDslError) as err:
        load_settings(path)
    diag = err.value.diagnostics[0]
    assert diag.code == "T101"
    assert diag.span is not None and diag.span.file == str(path)
    assert diag.span.line == 3


def test_unknown_key_is_located_and_gets_a_hint(tmp_path: Path) -> None:
    path = tmp_path / "ga.yaml"
    path.write_text("population: 10\n\nmutation_rat: 0.2\n")
    with pytest.raises(FuzzyDslError) as err:
        load_settings(path)
    diag = err.value.diagnostics[0]
    assert diag.code == "T103" and "mutation_rat" in diag.message
    assert diag.span is not None and (diag.span.line, diag.span.column) == (3, 1)
    assert diag.hint == "did you mean 'mutation_rate'?"


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("seed: 1\npopulation: 1\n", 2, "population"),
        ("population: yes\n", 1, "valid integer"),
        ("mutation_rate: 1.5\n", 1, "less than or equal to 1"),
        ("population: 100001\n", 1, "less than or equal to 100000"),  # once a MemoryError
        ("seed: '3'\n", 1, "valid integer"),
        ("seed: 1\nseed: 2\n", 2, "given twice"),
    ],
)
def test_invalid_values_are_located(text: str, line: int, words: str) -> None:
    with pytest.raises(FuzzyDslError) as err:
        parse_settings(text, "ga.yaml")
    diag = err.value.diagnostics[0]
    assert words in diag.message
    assert diag.span is not None and diag.span.line == line


def test_settings_that_contradict_each_other() -> None:
    with pytest.raises(FuzzyDslError, match="elite \\(10\\) must be smaller than population"):
        parse_settings("population: 10\nelite: 10\n")
    with pytest.raises(FuzzyDslError, match="tournament_size"):
        parse_settings("population: 4\ntournament_size: 5\n")


def test_settings_must_be_a_mapping_and_readable(tmp_path: Path) -> None:
    with pytest.raises(FuzzyDslError) as err:
        parse_settings("- population\n- 10\n", "ga.yaml")
    assert err.value.diagnostics[0].code == "T102"
    with pytest.raises(FuzzyDslError) as err:
        load_settings(tmp_path / "missing.yaml")
    assert err.value.diagnostics[0].code == "T104"


# -- tampered checkpoints: every field checked, each refusal names the field -------------


def _saved_checkpoint(tmp_path: Path) -> tuple[Path, dict[str, object]]:
    ckpt = tmp_path / "ga.json"
    run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=2), checkpoint=ckpt)
    return ckpt, json.loads(ckpt.read_text())


def _tampered(doc: dict[str, object], key: str, value: object) -> dict[str, object]:
    return {**doc, key: value}


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("population", "NAN_CELL", "'population'[0][0] must be a finite number, got NaN"),
        ("population", "FAR_CELL", "'population'[0][0] is 1000000000.0, outside the bounds "
         "[-5.0, 5.0] of tunable slot 0"),
        ("population", [[0.0] * 10] * 3, "'population' must be a 10 x 10 list of numbers"),
        ("population", "abc", "'population' must be a 10 x 10 list of numbers"),
        ("best", [float("nan")] * 10, "'best'[0] must be a finite number, got NaN"),
        ("best", [True] * 10, "'best'[0] must be a finite number, got true"),
        ("best", [9.0] * 10, "'best'[0] is 9.0, outside the bounds [-5.0, 5.0] of tunable "
         "slot 0"),
        ("best_cost", float("nan"), "'best_cost' must be a number, got NaN"),
        ("evaluations", float("inf"), "'evaluations' must be a whole number of at least 0, "
         "got Infinity"),
        ("evaluations", -3, "'evaluations' must be a whole number of at least 0, got -3"),
        ("generation", "2", "'generation' must be a whole number of at least 0, got \"2\""),
        ("history", "abc", "'history' must list 3 generations (0 to 2)"),
        ("history", ["ab", "cd", "ef"], "'history'[0] must be [0, best cost, mean cost]"),
        ("settings", "population", "'settings' must be a mapping of GA settings"),
        ("rng", {"bit_generator": "PCG64", "state": "x"},
         "'rng' must be the state of numpy's PCG64 generator"),
        ("lower", [float("inf")] * 10, "'lower'[0] must be a finite number, got Infinity"),
    ],
)
def test_tampered_checkpoint_is_refused_naming_the_field(
    tmp_path: Path, key: str, value: object, message: str
) -> None:
    ckpt, doc = _saved_checkpoint(tmp_path)
    population = [list(row) for row in doc["population"]]  # type: ignore[attr-defined]
    if value == "NAN_CELL":
        population[0][0] = float("nan")
        value = population
    elif value == "FAR_CELL":
        population[0][0] = 1e9
        value = population
    ckpt.write_text(json.dumps(_tampered(doc, key, value)))
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=3), resume=ckpt)
    [diag] = err.value.diagnostics
    assert diag.code == "T201"
    assert diag.message == f"GA checkpoint {ckpt} is damaged: {message}"


def test_checkpoint_evaluations_1e400_is_refused(tmp_path: Path) -> None:
    ckpt, _doc = _saved_checkpoint(tmp_path)
    text = ckpt.read_text()
    start = text.index('"evaluations": ')
    end = text.index(",", start)
    ckpt.write_text(text[:start] + '"evaluations": 1e400' + text[end:])
    with pytest.raises(FuzzyDslError, match="'evaluations' must be a whole number"):
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=3), resume=ckpt)


def test_deeply_nested_or_invalid_checkpoint_json_is_one_message(tmp_path: Path) -> None:
    ckpt = tmp_path / "ga.json"
    ckpt.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), resume=ckpt)
    assert err.value.diagnostics[0].message == (
        f"cannot read GA checkpoint {ckpt}: JSON nested too deeply")
    ckpt.write_text('{\n  "format": x\n}')
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), resume=ckpt)
    assert err.value.diagnostics[0].message == (
        f"cannot read GA checkpoint {ckpt}: line 2 column 13: Expecting value")
    ckpt.write_bytes(b'{"format": "\xff"}')
    with pytest.raises(FuzzyDslError) as err:
        run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(), resume=ckpt)
    assert err.value.diagnostics[0].message == (
        f"cannot read GA checkpoint {ckpt}: it is not UTF-8 text")


def test_an_untampered_checkpoint_still_resumes_exactly(tmp_path: Path) -> None:
    ckpt, doc = _saved_checkpoint(tmp_path)
    ckpt.write_text(json.dumps(doc))  # rewritten by another JSON writer: same values
    resumed = run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=4), resume=ckpt)
    straight = run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=4))
    assert resumed.best.tolist() == straight.best.tolist()
    assert resumed.best_cost == straight.best_cost


@pytest.mark.parametrize(
    ("text", "line", "column", "message"),
    [
        (b"population: 10\n\xff\n", 2, 1, "GA settings file is not valid UTF-8: byte 0xff "
         "cannot be read as text"),
        (b"a: " + b"[" * 50_000 + b"]" * 50_000 + b"\n", 1, 67,
         "YAML nested more than 64 levels deep"),
        (b"population: 10\nseed: \x00\n", 2, 7, "character U+0000 is not allowed in YAML"),
        (b"mutation_scale: .inf\n", 1, 17, "GA setting 'mutation_scale': Input should be a "
         "finite number"),
        (b"crossover_alpha: .inf\n", 1, 18, "GA setting 'crossover_alpha': Input should be a "
         "finite number"),
    ],
)
def test_unreadable_settings_files_are_positioned(
    tmp_path: Path, text: bytes, line: int, column: int, message: str
) -> None:
    path = tmp_path / "ga.yaml"
    path.write_bytes(text)
    with pytest.raises(FuzzyDslError) as err:
        load_settings(path)
    [diag] = err.value.diagnostics
    assert diag.message == message
    assert diag.span is not None and (diag.span.line, diag.span.column) == (line, column)


def test_settings_misspelt_key_never_suggests_itself_and_1e_3_is_a_number() -> None:
    with pytest.raises(FuzzyDslError) as err:
        parse_settings("mutaton_scale: 1e-3\n", "ga.yaml")
    assert err.value.diagnostics[0].hint == "did you mean 'mutation_scale'?"
    assert parse_settings("mutation_scale: 1e-3\n").mutation_scale == 0.001


def test_settings_duplicates_at_once_with_other_errors() -> None:
    with pytest.raises(FuzzyDslError) as err:
        parse_settings("seed: 1\nseed: 2\npopulation: yes\n", "ga.yaml")
    assert [(d.code, d.span.line if d.span else 0) for d in err.value.diagnostics] == [
        ("T105", 2), ("T103", 3)]


_CHECKPOINT_TEXT: list[str] = []


def _checkpoint_text() -> str:
    if not _CHECKPOINT_TEXT:
        with tempfile.TemporaryDirectory() as tmp:
            ckpt = Path(tmp) / "ga.json"
            run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=1),
                   checkpoint=ckpt)
            _CHECKPOINT_TEXT.append(ckpt.read_text())
    return _CHECKPOINT_TEXT[0]


@settings(deadline=None, max_examples=120)
@given(st.floats(0, 1), st.integers(0, 6),
       st.text(alphabet='[]{}:,."-0123456789eE NaInfitybrl\\', max_size=6))
def test_mutated_checkpoints_resume_or_give_one_message(
    where: float, cut: int, insert: str
) -> None:
    text = _checkpoint_text()
    at = int(where * (len(text) - 1))
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / "ga.json"
        ckpt.write_text(text[:at] + insert + text[at + cut:])
        try:
            result = run_ga(shifted_sphere(CENTRE), *bounds(10), GASettings(generations=2),
                            resume=ckpt)
        except FuzzyDslError as exc:
            assert exc.diagnostics[0].code in ("T201", "T202", "T203")
            return
    lo, hi = bounds(10)
    assert np.all((result.best >= lo) & (result.best <= hi))


@settings(deadline=None, max_examples=150)
@given(st.text(max_size=60))
def test_any_settings_text_loads_or_gives_located_errors(text: str) -> None:
    try:
        parse_settings(text, "ga.yaml")
    except FuzzyDslError as exc:
        assert exc.diagnostics
