"""``contouring tune``: the cost of one generation, phase by phase, and of a whole tune.

Targets: issue 20, one tune of one controller with 2,000 candidates on the two training
runs under 3 min on the 2-core machine; issue 27, the same under 30 s.  A generation of
``POPULATION`` candidates is timed in its phases (the batch of both training references,
the linearization batch over the plant corners and path directions, the |S| peaks), for
the paper's controller and for the per-axis baseline, in this process and with a local
Dask cluster of ``WORKERS`` worker processes (the cluster linearizes a share of the
candidates while this process runs the batch, then this process linearizes the rest:
``robust.LinearizationShare``); the whole 2,000-candidate tune is extrapolated from it (the
Table 1 reference run of constraint (c) once, plus ``generations x generation``).
``BENCH_TUNE_FULL=1`` also runs the whole tune with the workers (minutes).

The second table runs the command itself, ``contouring tune --contour SlidingModeContour
--seed 0 --start <the tied variant> --budget 2000`` (how the shipped gains file was made,
with the issue's budget), on the numpy batch and on the compiled core
(``CONTOURING_CORE=native``), in one process and with ``--workers 1``, one after the
other in one run (a ratio on one machine), wall and CPU time (the command and its Dask
workers), and whether each gives the first one's gains.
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


#: The whole tune's command line (after ``contouring``), the shipped file's own start.
WHOLE = ("tune", "--contour", "SlidingModeContour", "--seed", "0", "--start",
         "orchestration/data/gains/variants/SlidingModeContour-tied.toml",
         "--budget", str(BUDGET), "--quiet")
#: (batch and linearization, CONTOURING_CORE, workers) of each whole tune.
WHOLE_CASES = (("numpy", "python", None), ("numpy", "python", 1), ("core", "native", None),
               ("core", "native", 1))


def whole_tunes() -> pd.DataFrame:
    """Each of :data:`WHOLE_CASES`: the whole tune's wall and CPU time and its gains."""
    import resource
    import subprocess
    import sys
    import tempfile
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    contouring = str(Path(sys.executable).with_name("contouring"))
    rows, first = [], None
    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp:
        for backend, core, workers in WHOLE_CASES:
            out = Path(tmp) / f"{backend}-{workers}.toml"
            args = [contouring, *WHOLE, "--out", str(out)]
            args += ["--workers", str(workers)] if workers else []
            used = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            subprocess.run(args, cwd=root, check=True, capture_output=True,
                           env={**os.environ, "CONTOURING_CORE": core})
            wall = time.perf_counter() - t
            now = resource.getrusage(resource.RUSAGE_CHILDREN)
            written = tomllib.loads(out.read_text(encoding="utf-8"))
            gains = written["gains"]
            first = gains if first is None else first
            rows.append({"batch_and_linearization": backend, "workers": workers or 0,
                         "candidates": written["provenance"]["evaluated"], "wall_s": wall,
                         "cpu_s": (now.ru_utime - used.ru_utime) + (now.ru_stime - used.ru_stime),
                         "objective": written["tune"]["objective_value"],
                         "gains_as_first": gains == first})
    return pd.DataFrame(rows)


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
             f"which cost more than a tune's average generation: an upper estimate; the "
             f"whole command is measured in the next table, where issue 27's target, 30 s, "
             f"is read). "
             f"The 2-worker columns: a local Dask cluster linearizes a share of the "
             f"candidates while this process runs the batch and then its own share.")
    whole = whole_tunes()
    whole_notes = ("`contouring tune` itself, one case after the other in one run: "
                   f"{' '.join(WHOLE[:-1])} (the shipped SlidingModeContour.toml's command with "
                   f"issue 27's budget of {BUDGET}; candidates: those evaluated before the "
                   "budget's last generation would pass it). batch_and_linearization: numpy "
                   "(the default) or the compiled core (CONTOURING_CORE=native); workers 1: "
                   "a local Dask worker on the second core (--workers 1). cpu_s: the command "
                   "and its workers (RUSAGE_CHILDREN). gains_as_first: the same gains as the "
                   "first row, to the bit (the core's objective differs from numpy's in the "
                   "last digits: the C library's exp, sin, hypot in the batch). Target "
                   "(issue 27): < 30 s.")
    return [(TITLE, df, notes), ("contouring tune, 2,000 candidates, the whole command",
                                 whole, whole_notes)]


if __name__ == "__main__":
    for title, df, notes in run():
        print(title)
        print(df.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
        print(notes)
