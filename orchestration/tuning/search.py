"""The global search of ``contouring tune`` (``docs/tuning.md`` Changes 7-8): the start
points, then IPOP CMA-ES (Auger and Hansen, 2005) in the law's normalized box.

- **Start points** (the block's defaults, and the equivalents of the optima of the laws
  it contains, :func:`orchestration.tuning.reach.equivalent`) are evaluated first, as
  given, in one generation: they are candidates like any other, so the result is never
  worse than the best of them (Changes 8).
- **Runs**: the first from the best start point (put in the box) with the step
  :data:`SIGMA_FIRST` and at most :data:`FIRST_SHARE` of the budget (a refinement of the
  best start, Changes 12); each later one from a point drawn uniformly in the box
  (seeded) with the step :data:`SIGMA0` (a quarter of the box in every coordinate) and
  twice the population of the one before (IPOP).  A run ends when ``cma`` says so
  (``es.stop()``), when its best has not improved by :data:`STALL_TOL` (relative) in :func:`stall_generations`
  generations, or when the budget left is smaller than its population; the next run then
  takes the largest doubling of the first run's population that the budget left holds.
- **The budget** is a number of candidates, the start points included.

The problem is duck-typed: ``problem.names``, ``problem.box`` (a
:class:`~orchestration.tuning.reach.SearchBox`), ``problem.evaluate(U)`` and
``problem.evaluate_gains(gains)`` returning evaluations with ``rank_value()``,
``feasible``, ``objective``, ``violation``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: The step of every restart, in the normalized box (a quarter of each coordinate's range).
SIGMA0 = 0.25
#: The step of the first run, from the best start point (Changes 12): 1/20 of each
#: coordinate's range (0.4 decade of stiffness), a refinement of that start.
SIGMA_FIRST = 0.05
#: The share of the budget the first run may take (Changes 12); the rest is the restarts'.
FIRST_SHARE = 0.5
#: A run's best must improve by this much (relative) within the stall window.
STALL_TOL = 1e-3
#: Candidates per gain of the declared budget (``docs/tuning.md`` Changes 7).
BUDGET_PER_GAIN = 400


def stall_generations(n: int, population: int) -> int:
    """The stall window of a run: ``10 + ceil(30 n / population)`` generations."""
    return 10 + math.ceil(30 * n / population)


def declared_budget(n: int) -> int:
    """The declared budget of a law with ``n`` free gains: :data:`BUDGET_PER_GAIN` x n."""
    return BUDGET_PER_GAIN * n


@dataclass
class Run:
    """One CMA-ES run of the restarts."""

    population: int
    start: str  # "best start point" or "uniform"
    generations: int = 0
    evaluated: int = 0
    best: float = math.inf  # its best rank value (the objective where feasible)
    stopped: str = ""


@dataclass
class Outcome:
    best: Any
    evaluated: int
    generations: int
    interrupted: bool
    #: The sources the optimization started from (git commit, docs/tuning.md's version).
    source: dict[str, str] = field(default_factory=dict)
    #: The start points: (label, evaluation).
    starts: list[tuple[str, Any]] = field(default_factory=list)
    runs: list[Run] = field(default_factory=list)


def better(a: Any, b: Any) -> bool:
    """``a`` ranks before ``b``: feasible first, then the objective, else the violation."""
    if a.feasible != b.feasible:
        return a.feasible
    if a.feasible:
        return a.objective < b.objective
    return a.violation < b.violation


def restarts(problem: Any, budget: int, seed: int, population: int,
             starts: Mapping[str, Mapping[str, float]] | None = None,
             progress: Callable[[int, Any], None] | None = None,
             source: Mapping[str, str] | None = None) -> Outcome:
    """The start points, then IPOP CMA-ES until ``budget`` candidates (module docstring);
    Ctrl-C (KeyboardInterrupt) stops it with the best so far."""
    import cma

    n = len(problem.names)
    outcome = Outcome(None, 0, 0, False, dict(source or {}))
    rng = np.random.default_rng(seed)
    labelled = {"defaults": problem.default_gains, **dict(starts or {})}

    def record(evals: Sequence[Any]) -> None:
        outcome.evaluated += len(evals)
        outcome.generations += 1
        for e in evals:
            if outcome.best is None or better(e, outcome.best):
                outcome.best = e
        if progress is not None:
            progress(outcome.evaluated, outcome.best)

    try:
        evals = problem.evaluate_gains(list(labelled.values()))
        outcome.starts = list(zip(labelled, evals, strict=True))
        record(evals)
        first = min(evals, key=lambda e: (not e.feasible, e.objective if e.feasible
                                          else e.violation))
        x0 = problem.box.coordinates_of(first.gains)
        run_index = 0
        while True:
            left = budget - outcome.evaluated
            pop = population * 2 ** run_index
            while pop > population and pop > left:
                pop //= 2
            if pop < 2 or pop > left:
                break
            run = Run(pop, "best start point" if run_index == 0 else "uniform")
            outcome.runs.append(run)
            if run_index > 0:
                x0 = rng.uniform(0.0, 1.0, n)
            cap = math.inf
            if run_index == 0:
                cap = outcome.evaluated + FIRST_SHARE * budget
            es = cma.CMAEvolutionStrategy(list(x0), SIGMA_FIRST if run_index == 0 else SIGMA0, {
                "bounds": [0.0, 1.0], "popsize": pop, "seed": seed + 1 + run_index,
                "verbose": -9, "CMA_diagonal": False, "tolx": 1e-4})
            history: list[float] = []
            window = stall_generations(n, pop)
            while True:
                if budget - outcome.evaluated < pop:
                    run.stopped = "budget"
                    break
                if outcome.evaluated + pop > cap:
                    run.stopped = f"its share of the budget ({FIRST_SHARE:.0%})"
                    break
                X = np.asarray(es.ask())
                evals = problem.evaluate(X)
                values = [e.rank_value() for e in evals]
                es.tell(list(X), values)
                record(evals)
                run.generations += 1
                run.evaluated += len(evals)
                run.best = min(run.best, *values)
                history.append(run.best)
                if es.stop():
                    run.stopped = "cma: " + ", ".join(es.stop())
                    break
                if len(history) > window and _stalled(history[-window - 1], run.best):
                    run.stopped = f"no improvement of {STALL_TOL:g} in {window} generations"
                    break
            run_index += 1
    except KeyboardInterrupt:
        outcome.interrupted = True
    return outcome


def _stalled(before: float, now: float) -> bool:
    if not math.isfinite(before):
        return False
    return before - now <= STALL_TOL * abs(before)
