"""``contouring tune``: the cost of one generation, phase by phase, and of a whole tune.

Target (issue 20): one tune of one controller with 2,000 candidates on the two training
runs under 3 min on the 2-core machine.  A generation of ``POPULATION`` candidates is
timed in its phases (the batch of both training references, the linearization batch over
the plant corners and path directions, the |S| peaks), for the paper's controller and for
the per-axis baseline, in this process and with a local Dask cluster of ``WORKERS``
worker processes (``contouring tune --workers 2``: the batch split in two chunks while
this process linearizes); the whole 2,000-candidate tune is extrapolated from it
(the Table 1 reference run of constraint (c) once, plus ``generations x generation``).
``BENCH_TUNE_FULL=1`` also runs the whole tune with the workers (minutes).
"""

from __future__ import annotations

import os
import time

import numpy as np
import pandas as pd

TITLE = "contouring tune: one generation, and 2,000 candidates"
POPULATION = 40
BUDGET = 2000
WORKERS = 2


def _problem(block: str | None, client=None):
    from orchestration.experiments import EXPERIMENTS, READINGS
    from orchestration.tuning import tune

    training = [(e.name, e.reference()) for e in EXPERIMENTS]
    problem = tune.Problem(block, training, base=READINGS["literal"].run_parameters())
    problem.client = client
    return problem


def _phases(block: str | None, client) -> dict[str, float]:
    from orchestration.tuning import constraints as limits
    from orchestration.tuning.linearize import linearize

    problem = _problem(block)
    t = time.perf_counter()
    problem.measure_reference_noise()
    reference = time.perf_counter() - t
    X = np.random.default_rng(0).uniform(-0.5, 0.5, (POPULATION, len(problem.names)))
    gains = [problem.gains(x) for x in X]
    t = time.perf_counter()
    problem.simulate(gains, problem.blocks)
    simulate = time.perf_counter() - t
    directions = (0.0,) if block is None else limits.DIRECTIONS
    configs = [(plant, th) for g in gains for plant in ({**problem.base, **g},
               *limits.corners({**problem.base, **g})) for th in directions]
    t = time.perf_counter()
    loops = linearize(configs, blocks=problem.blocks)
    lin = time.perf_counter() - t
    t = time.perf_counter()
    limits.sensitivity_peaks([L for i in range(POPULATION)
                              for L in loops[i * 5 * len(directions):
                                             i * 5 * len(directions) + len(directions)]])
    peaks = time.perf_counter() - t
    t = time.perf_counter()
    problem.evaluate(X)
    generation = time.perf_counter() - t
    problem.client = client
    problem.evaluate(X)  # the workers warmed up (imports, first batch)
    t = time.perf_counter()
    problem.evaluate(X)
    generation_workers = time.perf_counter() - t
    generations = BUDGET / POPULATION
    return {"reference_run_s": reference, "simulate_s": simulate, "linearize_s": lin,
            "peaks_s": peaks, "generation_s": generation,
            f"generation_{WORKERS}_workers_s": generation_workers,
            "tune_2000_s": reference + generations * generation,
            f"tune_2000_{WORKERS}_workers_s": reference + generations * generation_workers}


def run():
    from orchestration.sweep.execution import dask_client

    rows = []
    with dask_client(workers=WORKERS) as client:
        for block in ("SlidingModeContour", None):
            row = {"controller": block or "none (Kp, Kv per axis)", "population": POPULATION,
                   **_phases(block, client)}
            if os.environ.get("BENCH_TUNE_FULL"):
                from orchestration.tuning import tune

                t = time.perf_counter()
                problem = _problem(block, client)
                problem.measure_reference_noise()
                tune.optimize(problem, BUDGET, 0, POPULATION)
                row[f"tune_2000_{WORKERS}_workers_measured_s"] = time.perf_counter() - t
            rows.append(row)
    df = pd.DataFrame(rows)
    notes = (f"One generation = {POPULATION} candidates x the two training runs (circle 3,393 "
             f"steps, free-form 5,992: one batch of {2 * POPULATION} runs, padded to 5,992 "
             f"steps), plus the linearization of every candidate at the nominal plant and the "
             f"four corners (x 12 path directions for a frame-coupled law) and the |S| peaks. "
             f"tune_2000 = the Table 1 reference run + {BUDGET // POPULATION} generations "
             f"(extrapolated from random candidates within half a decade of the defaults, "
             f"which cost more than a tune's average generation: the whole tune of the "
             f"paper's controller measured 175 s, docs/tuning.md); the target is 180 s. "
             f"The 2-worker columns: the linearization on a local Dask cluster while this "
             f"process runs the batch.")
    return TITLE, df, notes


if __name__ == "__main__":
    title, df, notes = run()
    print(title)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    print(notes)
