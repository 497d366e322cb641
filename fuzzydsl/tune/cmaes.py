"""CMA-ES beside the paper's GA, through the `cma` package (the `[cmaes]` extra).

The same contract as `run_ga`: minimise a batched cost within [lower, upper], one call per
generation for the whole population, seeded and bit-reproducible, Ctrl-C keeps the best
found so far, a checkpoint after every generation, and the same result type, so `tune`
reports either method alike. CMA-ES searches the unit cube (each slot scaled by its
bounds, which `cma` keeps by its boundary transform), starting at the model's values (or
the centre with `seed_with_current: false`) with a step of a quarter of each range.

A checkpoint is JSON, never a pickle (a checkpoint is a file a user may be handed): the
seed, the settings and every generation's costs. Resuming replays the run: CMA-ES is a
deterministic function of its seed and the costs it was told, so asking and telling the
stored costs again rebuilds its state without evaluating anything; the first point of the
last generation, stored beside the costs, checks that the replay is exact.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..files.atomic import write_text_atomic
from ..lang.diagnostics import Diagnostic, FuzzyDslError, Severity
from ..lang.loader import Unreadable, read_source
from .ga import RESUMABLE_CHANGES, Evaluate, GAResult, GenerationStats, HistoryEntry
from .settings import GASettings

SIGMA0 = 0.25  # of each slot's range
WORST = 1e300
CHECKPOINT_KIND = "fuzzydsl-cmaes-checkpoint"


def cma_module() -> Any:
    """The `cma` package, or a clear error naming the extra that brings it."""
    try:
        import cma
    except ModuleNotFoundError:
        raise FuzzyDslError([Diagnostic(
            Severity.ERROR, "T401", "--method cmaes needs the cma package: "
            "pip install '.[cmaes]' (or use --method ga)", None)]) from None
    return cma


def _error(code: str, message: str) -> FuzzyDslError:
    return FuzzyDslError([Diagnostic(Severity.ERROR, code, message, None)])


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """cma's own notes (flat fitness, a step size grown large) are not the user's errors."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with np.errstate(all="ignore"):
            yield


def _options(settings: GASettings, n: int) -> dict[str, Any]:
    # cma reads seed 0 as "from the clock": shift by one so every seed is reproducible.
    return {"seed": settings.seed + 1, "popsize": settings.population, "bounds": [0.0, 1.0],
            "verbose": -9, "maxiter": 10**9, "tolfun": 0.0, "tolflatfitness": 10**9,
            "tolfunhist": 0.0, "tolx": 0.0, "tolstagnation": 10**9, "CMA_diagonal": n > 200}


def run_cmaes(evaluate: Evaluate, lower: npt.ArrayLike, upper: npt.ArrayLike,
              settings: GASettings, *, current: npt.ArrayLike | None = None,
              checkpoint: str | os.PathLike[str] | None = None,
              resume: str | os.PathLike[str] | None = None,
              on_generation: Callable[[GenerationStats], None] | None = None) -> GAResult:
    """Minimise `evaluate` within [lower, upper] with CMA-ES, `settings.generations` + 1
    generations of `settings.population` (the GA's evaluation budget)."""
    cma = cma_module()
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    span = np.where(hi > lo, hi - lo, 1.0)
    n = len(lo)
    if settings.seed_with_current and current is not None:
        x0 = np.clip((np.asarray(current, dtype=np.float64) - lo) / span, 0.0, 1.0)
    else:
        x0 = np.full(n, 0.5)
    with _quiet():
        es = cma.CMAEvolutionStrategy(x0.tolist(), SIGMA0, _options(settings, n))
    costs_log: list[list[float]] = []
    best, best_cost = lo + x0 * span, math.inf
    history: list[HistoryEntry] = []
    evaluations = 0
    if resume is not None:
        saved = _load(resume, settings, lo, hi, x0)
        u = np.empty((0, n))
        with _quiet():
            for f in saved["costs"]:
                u = np.asarray(es.ask(), dtype=np.float64)
                es.tell(list(u), f)
        if saved["costs"] and u[0].tolist() != saved["last_first"]:
            raise _error("T203", f"checkpoint '{resume}' does not replay exactly here")
        costs_log = saved["costs"]
        best, best_cost = np.asarray(saved["best"]), float(saved["best_cost"])
        history = [HistoryEntry(**h) for h in saved["history"]]
        evaluations = int(saved["evaluations"])
    started = time.monotonic()
    interrupted = False
    try:
        while len(costs_log) < settings.generations + 1:
            with _quiet():
                u = np.asarray(es.ask(), dtype=np.float64)
            x = lo + u * span
            # NaN is the worst cost, as in the GA; cma is told a huge finite one instead.
            f = np.asarray(evaluate(x), dtype=np.float64)
            f = np.where(np.isnan(f) | (f == np.inf), WORST, f)
            with _quiet():
                es.tell(list(u), [float(v) for v in f])
            costs_log.append([float(v) for v in f])
            evaluations += len(f)
            k = int(np.argmin(f))
            if f[k] < best_cost:
                best, best_cost = x[k].copy(), float(f[k])
            history.append(HistoryEntry(len(history), best_cost, float(np.mean(f))))
            if checkpoint is not None:
                _save(checkpoint, settings, lo, hi, x0, costs_log, best, best_cost, history,
                      evaluations, u[0])
            if on_generation is not None:
                on_generation(GenerationStats(history[-1].generation, best_cost,
                                              history[-1].mean_cost, best.copy(),
                                              time.monotonic() - started))
    except KeyboardInterrupt:
        interrupted = True
    return GAResult(best, best_cost, history, max(0, len(history) - 1), interrupted,
                    evaluations)


def _save(path: str | os.PathLike[str], settings: GASettings, lo: np.ndarray,
          hi: np.ndarray, x0: np.ndarray, costs: list[list[float]], best: np.ndarray,
          best_cost: float, history: list[HistoryEntry], evaluations: int,
          last_first: np.ndarray) -> None:
    cma = cma_module()
    state = {"kind": CHECKPOINT_KIND, "cma": cma.__version__,
             "settings": settings.model_dump(), "lower": lo.tolist(), "upper": hi.tolist(),
             "x0": x0.tolist(), "costs": costs, "best": best.tolist(), "best_cost": best_cost,
             "history": [{"generation": h.generation, "best_cost": h.best_cost,
                          "mean_cost": h.mean_cost} for h in history],
             "evaluations": evaluations, "last_first": last_first.tolist()}
    write_text_atomic(path, json.dumps(state) + "\n")


def _load(path: str | os.PathLike[str], settings: GASettings, lo: np.ndarray,
          hi: np.ndarray, x0: np.ndarray) -> dict[str, Any]:
    """A checkpoint's contents, every field checked; a T2xx error otherwise."""
    name = Path(path)
    try:
        # read_source, not Path.read_text: a named pipe with no writer would block for ever.
        state = json.loads(read_source(name).decode("utf-8"))
    except Unreadable as exc:
        raise _error("T201", f"cannot read checkpoint '{name}': {exc}") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise _error("T201", f"cannot read checkpoint '{name}': "
                     f"{getattr(exc, 'strerror', None) or 'not a JSON checkpoint'}") from None
    if not isinstance(state, dict) or state.get("kind") != CHECKPOINT_KIND:
        raise _error("T201", f"'{name}' is not a CMA-ES checkpoint of fuzzydsl tune")
    if state.get("lower") != lo.tolist() or state.get("upper") != hi.tolist() or \
            state.get("x0") != x0.tolist():
        raise _error("T202", f"checkpoint '{name}' was made for other slots, bounds or "
                     "starting values than this model's")
    old, new = state.get("settings"), settings.model_dump()
    if not isinstance(old, dict) or set(old) != set(new):
        raise _error("T201", f"checkpoint '{name}' is damaged")
    changed = [k for k in new if k not in RESUMABLE_CHANGES and old[k] != new[k]]
    if changed:
        listed = ", ".join(f"{k}={old[k]!r} (now {new[k]!r})" for k in changed)
        raise _error("T203", f"checkpoint '{name}' was made with other settings: {listed}")
    costs = state.get("costs")
    ok = isinstance(costs, list) and all(
        isinstance(f, list) and len(f) == settings.population
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in f)
        for f in costs)
    best = state.get("best")
    ok = ok and isinstance(best, list) and len(best) == len(lo) and all(
        isinstance(v, int | float) and math.isfinite(v) for v in best)
    ok = ok and isinstance(state.get("best_cost"), int | float) and isinstance(
        state.get("evaluations"), int) and isinstance(state.get("history"), list)
    if not ok:
        raise _error("T201", f"checkpoint '{name}' is damaged")
    try:
        history = [{"generation": int(h["generation"]), "best_cost": float(h["best_cost"]),
                    "mean_cost": float(h["mean_cost"])} for h in state["history"]]
    except (TypeError, KeyError, ValueError):
        raise _error("T201", f"checkpoint '{name}' is damaged") from None
    cma = cma_module()
    if state.get("cma") != cma.__version__:
        raise _error("T203", f"checkpoint '{name}' was made with cma {state.get('cma')}; "
                     f"this is cma {cma.__version__}, which may not replay it exactly")
    return {**state, "history": history}


__all__ = ["cma_module", "run_cmaes"]
