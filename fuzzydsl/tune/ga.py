"""Real-coded genetic algorithm (paper, section III.D) minimising a batched cost over bounded slots.

An individual is one float per tunable slot (eq. 9: the rule consequents y_i then z_i); the GA
knows nothing of models or simulations, only bounds and a cost to minimise.

Operators, in the order one generation applies them:

- **elitism**: the `elite` lowest-cost individuals are copied unchanged;
- **tournament selection**: each parent is the cheapest of `tournament_size` individuals drawn
  uniformly with replacement (ties go to the first drawn);
- **BLX-alpha crossover** (Eshelman and Schaffer, 1993): with probability `crossover_rate` a pair
  of parents gives two children, each gene drawn uniformly from the parents' interval widened by
  `crossover_alpha` times its width on both sides (0.5 by default, the usual choice), otherwise
  the parents are copied. Chosen over SBX for having one intuitive parameter, and over arithmetic
  crossover because it can leave the parents' hull, so a small population does not collapse;
- **bounded gaussian mutation**: each gene, with probability `mutation_rate`, moves by a normal
  step of standard deviation `mutation_scale` times its slot's range;
- **reflection**: a gene outside its bounds is folded back in (mirror at the violated bound),
  which keeps the distribution near a bound smooth where clipping would pile genes onto it.

`evaluate` always receives the whole population, shape (P, S), elites included, so the caller
can simulate it as one batch; an elite's cost is measured again rather than trusted.

All randomness comes from one `numpy.random.Generator` seeded by `settings.seed` and consumed the
same way whatever the values, so a seed gives bit-identical runs and a checkpoint (which holds the
generator's state) resumes to exactly the result of an uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import ValidationError

from fuzzydsl.files.atomic import write_text_atomic
from fuzzydsl.lang.diagnostics import DiagnosticSink, FuzzyDslError
from fuzzydsl.lang.loader import Unreadable, read_source, why_unreadable
from fuzzydsl.lang.wording import plural
from fuzzydsl.tune.settings import GASettings

CHECKPOINT_FORMAT = "fuzzydsl-ga-checkpoint"
CHECKPOINT_VERSION = 1

# Settings that may change between a checkpoint and its resumption without changing the result
# of the generations already run: how many to run, and how generation 0 was seeded.
RESUMABLE_CHANGES = frozenset({"generations", "seed_with_current"})

Evaluate = Callable[[np.ndarray], npt.ArrayLike]
"""Costs, shape (P,), of a whole population, shape (P, S); NaN counts as the worst cost."""


@dataclass(frozen=True)
class HistoryEntry:
    """One generation's record: best cost found so far and this generation's mean cost."""

    generation: int
    best_cost: float
    mean_cost: float


@dataclass(frozen=True, eq=False)
class GenerationStats:
    """What `on_generation` receives after each generation is evaluated and checkpointed."""

    generation: int
    best_cost: float
    mean_cost: float
    best_individual: np.ndarray
    elapsed: float  # seconds since this call of run_ga started (a resumed run restarts at 0)


@dataclass(frozen=True, eq=False)
class GAResult:
    """The outcome of `run_ga`; `best` is the cheapest individual ever evaluated."""

    best: np.ndarray
    best_cost: float
    history: list[HistoryEntry]
    generations_done: int  # generations bred after generation 0 (history has one more entry)
    interrupted: bool
    evaluations: int  # individuals evaluated, over resumed runs too

    @property
    def evaluated(self) -> bool:
        """False only when Ctrl-C came before generation 0 finished: `best` is then unscored."""
        return bool(self.history)


@dataclass(frozen=True, eq=False)
class _State:
    """Everything a generation leaves behind; with the generator's state, all a resume needs."""

    generation: int
    population: np.ndarray
    costs: np.ndarray
    best: np.ndarray
    best_cost: float
    history: tuple[HistoryEntry, ...]
    evaluations: int


def run_ga(
    evaluate: Evaluate,
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    settings: GASettings,
    *,
    current: npt.ArrayLike | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    resume: str | os.PathLike[str] | None = None,
    on_generation: Callable[[GenerationStats], None] | None = None,
) -> GAResult:
    """Minimise `evaluate` within [lower, upper]; Ctrl-C returns the best so far, interrupted."""
    lo, hi = _check_bounds(lower, upper)
    started = time.monotonic()
    rng = np.random.default_rng(settings.seed)
    state: _State | None = None
    first: np.ndarray | None = None
    if resume is not None:
        state = _load_checkpoint(Path(resume), lo, hi, settings, rng)
    else:
        first = _initial_population(rng, lo, hi, settings, current)

    def commit(new: _State) -> None:
        if checkpoint is not None:
            write_text_atomic(checkpoint, _checkpoint_text(new, rng, settings, lo, hi))
        if on_generation is not None:
            on_generation(_stats(new, started))

    try:
        if state is None:
            assert first is not None
            state = _scored(None, first, _evaluate(evaluate, first))
            commit(state)
        elif on_generation is not None:
            # Report the generation resumed from, so a progress display starts where it stands.
            on_generation(_stats(state, started))
        while state.generation < settings.generations:
            children = _breed(rng, state.population, state.costs, lo, hi, settings)
            state = _scored(state, children, _evaluate(evaluate, children))
            commit(state)
    except KeyboardInterrupt:
        # The checkpoint on disk is the last one written in full (atomic writes), so it resumes.
        if state is None:
            assert first is not None
            return _unscored_result(first)
        return _result(state, interrupted=True)
    return _result(state, interrupted=False)


def _check_bounds(lower: npt.ArrayLike, upper: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array(lower, dtype=np.float64)
    hi = np.array(upper, dtype=np.float64)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise ValueError(
            f"lower and upper must be equal 1-D shapes (S,), got {lo.shape}, {hi.shape}"
        )
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise _error("T302", "every tunable slot needs finite bounds for the GA")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise _error("T302", f"tunable slot {i} has lower bound {lo[i]} above upper bound {hi[i]}")
    return lo, hi


def _initial_population(
    rng: np.random.Generator,
    lo: np.ndarray,
    hi: np.ndarray,
    settings: GASettings,
    current: npt.ArrayLike | None,
) -> np.ndarray:
    """Generation 0: uniform within bounds; rows 0.. replaced by the current values if asked."""
    # Drawn whatever the seeding, so the random stream does not depend on `current`.
    population = rng.uniform(lo, hi, size=(settings.population, lo.size))
    if current is not None and settings.seed_with_current:
        seeds = _check_current(current, lo, hi, settings.population)
        population[: len(seeds)] = seeds
    return population


def _check_current(
    current: npt.ArrayLike, lo: np.ndarray, hi: np.ndarray, population: int
) -> np.ndarray:
    seeds = np.array(current, dtype=np.float64)
    if seeds.ndim == 1:
        seeds = seeds[None, :]
    if seeds.ndim != 2 or seeds.shape[1] != lo.size or not 1 <= len(seeds) <= population:
        raise ValueError(
            f"current must have shape ({lo.size},) or (K, {lo.size}) with K <= {population}, "
            f"got {np.shape(current)}"
        )
    outside = ~((seeds >= lo) & (seeds <= hi))
    if outside.any():
        row, slot = (int(k) for k in np.argwhere(outside)[0])
        raise _error(
            "T301",
            f"current value {seeds[row, slot]} of tunable slot {slot} lies outside its bounds "
            f"[{lo[slot]}, {hi[slot]}]",
            hint="widen the bounds or change the value before tuning",
        )
    return seeds


def _evaluate(evaluate: Evaluate, population: np.ndarray) -> np.ndarray:
    """Costs of the population in one batch; NaN becomes +inf so it ranks worst, not randomly."""
    # A copy: whatever the callee does to its argument, the GA state (and determinism) is safe.
    costs = np.array(evaluate(population.copy()), dtype=np.float64)
    if costs.shape != (len(population),):
        raise ValueError(f"evaluate returned shape {costs.shape}, expected ({len(population)},)")
    return np.where(np.isnan(costs), np.inf, costs)


def _scored(previous: _State | None, population: np.ndarray, costs: np.ndarray) -> _State:
    """The state after `population` was evaluated, with the running best updated."""
    i = int(np.argmin(costs))
    if previous is None or costs[i] < previous.best_cost:
        best, best_cost = population[i].copy(), float(costs[i])
    else:
        best, best_cost = previous.best, previous.best_cost
    with np.errstate(invalid="ignore"):  # inf - inf when costs hold both signs of infinity
        mean = float(np.mean(costs))
    generation = 0 if previous is None else previous.generation + 1
    history = (() if previous is None else previous.history) + (
        HistoryEntry(generation, best_cost, mean),
    )
    done = 0 if previous is None else previous.evaluations
    return _State(generation, population, costs, best, best_cost, history, done + len(population))


def _breed(
    rng: np.random.Generator,
    population: np.ndarray,
    costs: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    settings: GASettings,
) -> np.ndarray:
    """The next generation: elites, then children by tournament, BLX-alpha and mutation."""
    order = np.argsort(costs, kind="stable")
    elites = population[order[: settings.elite]]
    n_children = len(population) - settings.elite
    n_pairs = (n_children + 1) // 2
    mothers = population[_tournament(rng, costs, n_pairs, settings.tournament_size)]
    fathers = population[_tournament(rng, costs, n_pairs, settings.tournament_size)]
    children = _blx_crossover(
        rng, mothers, fathers, settings.crossover_rate, settings.crossover_alpha
    )[:n_children]
    children = _mutate(rng, children, hi - lo, settings.mutation_rate, settings.mutation_scale)
    return np.vstack([elites, reflect_into_bounds(children, lo, hi)])


def _tournament(rng: np.random.Generator, costs: np.ndarray, count: int, size: int) -> np.ndarray:
    """Indices of `count` winners, each the cheapest of `size` contestants."""
    contestants = rng.integers(0, len(costs), size=(count, size))
    winner = np.argmin(costs[contestants], axis=1)
    return contestants[np.arange(count), winner]


def _blx_crossover(
    rng: np.random.Generator, a: np.ndarray, b: np.ndarray, rate: float, alpha: float
) -> np.ndarray:
    """Two children per pair of parents, shape (2 * pairs, S): first children, then second."""
    low, high = np.minimum(a, b), np.maximum(a, b)
    reach = alpha * (high - low)
    width = high - low + 2.0 * reach
    first = low - reach + rng.random(a.shape) * width
    second = low - reach + rng.random(a.shape) * width
    crossed = (rng.random(len(a)) < rate)[:, None]
    return np.vstack([np.where(crossed, first, a), np.where(crossed, second, b)])


def _mutate(
    rng: np.random.Generator, x: np.ndarray, ranges: np.ndarray, rate: float, scale: float
) -> np.ndarray:
    """Gaussian steps of sigma `scale * range` on the genes picked with probability `rate`."""
    picked = rng.random(x.shape) < rate
    step = rng.standard_normal(x.shape) * (scale * ranges)
    return np.where(picked, x + step, x)


def reflect_into_bounds(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """`x` with each out-of-bounds gene mirrored back into [lo, hi] (folded as often as needed)."""
    width = hi - lo
    safe = np.where(width > 0, width, 1.0)
    folded = np.mod(x - lo, 2.0 * safe)
    mirrored = lo + np.where(folded > safe, 2.0 * safe - folded, folded)
    mirrored = np.where(width > 0, mirrored, lo)
    outside = (x < lo) | (x > hi)
    # The clip only absorbs rounding in the fold; genes already inside are returned untouched.
    return np.where(outside, np.clip(mirrored, lo, hi), x)


def _stats(state: _State, started: float) -> GenerationStats:
    mean = state.history[-1].mean_cost
    return GenerationStats(
        state.generation, state.best_cost, mean, state.best.copy(), time.monotonic() - started
    )


def _result(state: _State, *, interrupted: bool) -> GAResult:
    return GAResult(
        best=state.best.copy(),
        best_cost=state.best_cost,
        history=list(state.history),
        generations_done=state.generation,
        interrupted=interrupted,
        evaluations=state.evaluations,
    )


def _unscored_result(first: np.ndarray) -> GAResult:
    """Ctrl-C during generation 0: individual 0 (the current values when seeded), unscored."""
    return GAResult(
        best=first[0].copy(),
        best_cost=float("inf"),
        history=[],
        generations_done=0,
        interrupted=True,
        evaluations=0,
    )


def _checkpoint_text(
    state: _State, rng: np.random.Generator, settings: GASettings, lo: np.ndarray, hi: np.ndarray
) -> str:
    """The complete GA state as JSON, one top-level key per line so it diffs and reads well."""
    # Python's float repr round-trips exactly; infinities are written as JSON's `Infinity`.
    doc: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "settings": settings.model_dump(mode="json"),
        "lower": lo.tolist(),
        "upper": hi.tolist(),
        "generation": state.generation,
        "evaluations": state.evaluations,
        "best_cost": state.best_cost,
        "best": state.best.tolist(),
        "costs": state.costs.tolist(),
        "population": state.population.tolist(),
        "history": [[h.generation, h.best_cost, h.mean_cost] for h in state.history],
        "rng": rng.bit_generator.state,
    }
    body = ",\n".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in doc.items())
    return "{\n" + body + "\n}\n"


def _load_checkpoint(
    path: Path, lo: np.ndarray, hi: np.ndarray, settings: GASettings, rng: np.random.Generator
) -> _State:
    """The state saved in `path`, checked against the run; sets `rng` to the saved state.

    Every field is checked for its type, shape, finiteness and bounds: a tampered checkpoint
    is refused with the field's name rather than resumed into cells of 1e9 or a traceback.
    """
    try:
        # read_source, not Path.read_text: a named pipe with no writer would block for ever.
        text = read_source(path).decode("utf-8")
    except (Unreadable, OSError) as exc:
        raise _error("T201", f"cannot read GA checkpoint {path}: {why_unreadable(exc)}") from None
    except UnicodeDecodeError:
        raise _error("T201", f"cannot read GA checkpoint {path}: it is not UTF-8 text") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _error("T201", f"cannot read GA checkpoint {path}: line {exc.lineno} column "
                     f"{exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise _error("T201", f"cannot read GA checkpoint {path}: JSON nested too deeply") from None
    if not isinstance(doc, dict) or doc.get("format") != CHECKPOINT_FORMAT:
        raise _error("T201", f"{path} is not a fuzzydsl GA checkpoint")
    if doc.get("version") != CHECKPOINT_VERSION:
        raise _error(
            "T201",
            f"GA checkpoint {path} has version {_shown(doc.get('version'))}, "
            f"this fuzzydsl reads version {CHECKPOINT_VERSION}",
        )
    try:
        saved_settings = _settings_field(doc)
        saved_lo, saved_hi = _vector(doc, "lower"), _vector(doc, "upper")
        _check_same_run(path, saved_lo, saved_hi, saved_settings, lo, hi, settings)
        state = _state_from_doc(doc, settings.population, lo, hi)
        _set_rng(rng, doc.get("rng"))
    except _Damaged as exc:
        raise _error("T201", f"GA checkpoint {path} is damaged: {exc}") from None
    return state


class _Damaged(Exception):
    """One field of a checkpoint is missing or wrong; the message names it."""


def _shown(value: Any) -> str:
    """A value for a message, cut short: a tampered field may be a megabyte long."""
    text = json.dumps(value)  # as the file spells it: NaN, Infinity, true
    return text if len(text) <= 40 else text[:37] + "..."


def _field(doc: dict[str, Any], key: str) -> Any:
    if key not in doc:
        raise _Damaged(f"'{key}' is missing")
    return doc[key]


def _whole(doc: dict[str, Any], key: str) -> int:
    value = _field(doc, key)
    if type(value) is not int or value < 0:  # bool is an int subclass: excluded on purpose
        raise _Damaged(f"'{key}' must be a whole number of at least 0, got {_shown(value)}")
    return value


def _cost(value: Any, what: str, *, nan: bool = False) -> float:
    """A cost: a number, infinite allowed (a failed run costs +inf), NaN only where asked."""
    if type(value) not in (int, float) or (not nan and value != value):
        raise _Damaged(f"{what} must be a number, got {_shown(value)}")
    try:
        return float(value)
    except OverflowError:  # JSON holds integers of any length; a cost is a float
        raise _Damaged(f"{what} must be a number, got {_shown(value)}") from None


def _numbers(doc: dict[str, Any], key: str, shape: tuple[int, ...], *, finite: bool) -> np.ndarray:
    """A (nested) list of numbers of exactly `shape`."""
    value = _field(doc, key)
    wanted = " x ".join(map(str, shape))
    rows = value if len(shape) == 2 else [value]
    width = shape[-1]
    if not isinstance(value, list) or (len(shape) == 2 and len(value) != shape[0]) or not all(
        isinstance(row, list) and len(row) == width for row in rows
    ):
        raise _Damaged(f"'{key}' must be a {wanted} list of numbers")
    for r, row in enumerate(rows):
        for c, x in enumerate(row):
            if type(x) not in (int, float) or x != x or (finite and not _finite(x)):
                where = f"[{r}][{c}]" if len(shape) == 2 else f"[{c}]"
                kind = "finite number" if finite else "number"
                raise _Damaged(f"'{key}'{where} must be a {kind}, got {_shown(x)}")
    return np.array(value, dtype=np.float64)


def _finite(x: float) -> bool:
    """Finite as a float: JSON's 400-digit integer is no number a slot can hold."""
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _vector(doc: dict[str, Any], key: str) -> np.ndarray:
    """A list of finite numbers of any length (the slot count is compared afterwards)."""
    value = _field(doc, key)
    return _numbers(doc, key, (len(value) if isinstance(value, list) else 0,), finite=True)


def _within(key: str, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    outside = np.argwhere((x < lo) | (x > hi))
    if outside.size:
        *row, slot = (int(k) for k in outside[0])
        where = f"[{row[0]}][{slot}]" if row else f"[{slot}]"
        raise _Damaged(f"'{key}'{where} is {float(x[tuple(outside[0])])!r}, outside the "
                       f"bounds [{float(lo[slot])!r}, {float(hi[slot])!r}] of tunable slot {slot}")


def _settings_field(doc: dict[str, Any]) -> GASettings:
    value = _field(doc, "settings")
    if not isinstance(value, dict):
        raise _Damaged("'settings' must be a mapping of GA settings")
    try:
        return GASettings.model_validate(value)
    except ValidationError as exc:
        err = exc.errors()[0]
        name = ".".join(str(p) for p in err.get("loc", ()))
        message = str(err.get("msg", "invalid")).removeprefix("Value error, ")
        raise _Damaged(f"'settings'{f' {name}' if name else ''}: {message}") from None


def _set_rng(rng: np.random.Generator, state: Any) -> None:
    bit = rng.bit_generator
    expected = type(bit).__name__
    if not isinstance(state, dict) or state.get("bit_generator") != expected:
        raise _Damaged(f"'rng' must be the state of numpy's {expected} generator")
    try:
        bit.state = state
    except (TypeError, ValueError, KeyError, OverflowError):
        raise _Damaged(f"'rng' must be the state of numpy's {expected} generator") from None


def _check_same_run(
    path: Path,
    saved_lo: np.ndarray,
    saved_hi: np.ndarray,
    saved: GASettings,
    lo: np.ndarray,
    hi: np.ndarray,
    settings: GASettings,
) -> None:
    hint = "start a fresh run without resume, or resume with the model the checkpoint came from"
    if saved_lo.shape != lo.shape or saved_hi.shape != hi.shape:
        raise _error(
            "T202",
            f"GA checkpoint {path} has {saved_lo.size} tunable slots, the model has {lo.size}",
            hint=hint,
        )
    differ = np.flatnonzero((saved_lo != lo) | (saved_hi != hi))
    if differ.size:
        i = int(differ[0])
        more = f" (and {plural(differ.size - 1, 'more slot')})" if differ.size > 1 else ""
        raise _error(
            "T202",
            f"GA checkpoint {path} has bounds [{saved_lo[i]}, {saved_hi[i]}] for tunable "
            f"slot {i}, the model has [{lo[i]}, {hi[i]}]{more}",
            hint=hint,
        )
    old, new = saved.model_dump(), settings.model_dump()
    changed = [k for k in old if k not in RESUMABLE_CHANGES and old[k] != new[k]]
    if changed:
        listed = ", ".join(f"{k}={old[k]!r} (now {new[k]!r})" for k in changed)
        raise _error(
            "T203",
            f"GA checkpoint {path} was made with {listed}",
            hint="a resumed run must use the same settings; only 'generations' may change",
        )


def _state_from_doc(
    doc: dict[str, Any], population: int, lo: np.ndarray, hi: np.ndarray
) -> _State:
    slots = lo.size
    pop = _numbers(doc, "population", (population, slots), finite=True)
    _within("population", pop, lo, hi)
    best = _numbers(doc, "best", (slots,), finite=True)
    _within("best", best, lo, hi)
    costs = _numbers(doc, "costs", (population,), finite=False)
    best_cost = _cost(_field(doc, "best_cost"), "'best_cost'")
    generation = _whole(doc, "generation")
    evaluations = _whole(doc, "evaluations")
    raw = _field(doc, "history")
    if not isinstance(raw, list) or len(raw) != generation + 1:
        raise _Damaged(f"'history' must list {plural(generation + 1, 'generation')} "
                       f"(0 to {generation})")
    history = []
    for g, entry in enumerate(raw):
        if not isinstance(entry, list) or len(entry) != 3 or type(entry[0]) is not int \
                or entry[0] != g:
            raise _Damaged(f"'history'[{g}] must be [{g}, best cost, mean cost]")
        history.append(HistoryEntry(g, _cost(entry[1], f"'history'[{g}] best cost"),
                                    # mean of +inf and -inf costs: NaN in a genuine run
                                    _cost(entry[2], f"'history'[{g}] mean cost", nan=True)))
    if history[-1].best_cost != best_cost:
        raise _Damaged("'best_cost' differs from the last generation's best in 'history'")
    return _State(
        generation=generation,
        population=pop,
        costs=costs,
        best=best,
        best_cost=best_cost,
        history=tuple(history),
        evaluations=evaluations,
    )


def _error(code: str, message: str, hint: str | None = None) -> FuzzyDslError:
    sink = DiagnosticSink()
    sink.error(code, message, None, hint)
    return FuzzyDslError(sink.sorted())
