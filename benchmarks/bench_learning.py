"""``contouring learn``'s cost: 10 ILC trials on the paper circle against one run.

Issue 28's target: 10 trials of the paper circle (Experiment 1, 5 laps, 3393 samples) in
under 10 s.  Timed in one process, as ratios on a loaded machine: one direct run of the
circle, the (L1) check (the linearization of three lines, python-control's response), and
the ten learning trials (eleven runs and ten updates) of ``IterativeLearning``, and one run
with ``RepetitiveControl`` (the lap memory in Python).
"""

from __future__ import annotations

import time

import pandas as pd

TITLE = "Learning: 10 ILC trials and one RC run on the paper circle, against one plain run"


def _timed(f) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def _command() -> None:
    """``contouring learn`` of 10 trials on the paper circle, its files into a temporary
    folder (the (L1) check, the trials, eleven learned tables, the table and the plot)."""
    import tempfile

    from click.testing import CliRunner

    from orchestration.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        res = CliRunner().invoke(main, ["learn", "--paper", "circle", "--learn",
                                        "IterativeLearning", "--trials", "10", "--out", tmp])
        if res.exit_code != 0:
            raise RuntimeError(res.output)


def run():
    from orchestration.experiments import EXPERIMENTS
    from orchestration.learning.convergence import convergence
    from orchestration.learning.ilc import LearningDesign
    from orchestration.learning.repetitive import run_repetitive
    from orchestration.learning.trials import run_trials
    from orchestration.run import run as run_loop

    table = EXPERIMENTS[0].reference()
    design = LearningDesign()
    one = _timed(lambda: run_loop(table, backend="direct"))
    rows = [("one direct run", one),
            ("(L1) check", _timed(lambda: convergence(design, {}))),
            ("10 ILC trials (11 runs)", _timed(lambda: run_trials(table, "circle", design, 10))),
            ("contouring learn --paper circle --trials 10 (the command, in process)",
             _timed(_command)),
            ("one RepetitiveControl run", _timed(lambda: run_repetitive(table)))]
    df = pd.DataFrame([{"what": w, "wall_s": round(t, 3), "ratio_to_one_run": round(t / one, 2)}
                       for w, t in rows])
    notes = ("Wall times on the shared 2-core machine; the ratios are the figure. Target "
             "(issue 28): the command of 10 trials under 10 s.")
    return TITLE, df, notes
