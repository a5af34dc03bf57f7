"""The benchmark's learning entries (issue 28 item 4, ``docs/learning.md``, ``docs/benchmark.md``).

Each learning block between trials (``IterativeLearning``, ``CrossCoupledILC``, the default
designs of :class:`orchestration.learning.ilc.LearningDesign`) over each tuned feedback entry
of the leaderboard (the contour blocks and the per-axis loop with their tuned gains), on the
learning set (:func:`learning_cases`):

- **learned on the plant it runs on** ((L6)): on every plant variant of a case, trials 0 ..
  N (:func:`orchestration.learning.trials.run_trials`, the update reading the encoder's
  ``q``, each trial a fresh run from the same initial state); the row keeps the plain run
  (trial 0), the mean |e_contour| after 1, 5 and 20 trials (:data:`AFTER`), the max and the
  current noise at the last trial, the largest saturated fraction, and (L5) with its
  tolerance (:data:`DELTA`);
- **the nominal signal replayed** (the robustness rows): on each corner of the box, the
  signal learned on the calibrated stage after the last trial, played without learning
  (``nominal_replayed_um``).

Beside each row: the best tuned feedback entry's mean |e_contour| on the same row (the
leaderboard's), and twice Table 1's paper loop's current noise there (rule (c) on the row).
The leaderboard's rows are not touched: these rows are their own file (:data:`LEARNING`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from components.common.errors import ContouringError
from components.roles import CONTOUR
from orchestration.benchmark.cases import CALIBRATED, PLANT_VARIANTS, Case
from orchestration.benchmark.evaluation import (
    COMPLETE,
    REFUSED,
    ROW_KEY,
    TUNED,
    Entry,
    _circle,
)

#: The learning blocks of the benchmark (``--learn``); RepetitiveControl learns over laps and
#: the held-out contours are one lap each, so it has no rows here (docs/benchmark.md).
LEARN_BLOCKS = ("IterativeLearning", "CrossCoupledILC")
#: The trials after which a row reports the mean |e_contour|.
AFTER = (1, 5, 20)
#: (L5)'s tolerance at the floor [um] (docs/learning.md, the encoder's jitter).
DELTA = 0.001
#: The files of the learning rows.
LEARNING, LEARNING_UNITS, LEARNING_REPORT = "learning.csv", "learning.units.csv", "learning.md"
#: Modes of a row.
ON_PLANT = "learned on the plant"
#: The columns, units in the names.
COLUMNS = ("learn", "controller", "gains", *ROW_KEY, "set", "trials", "q_cutoff_hz",
           "l1_peak", "e_plain_um",
           *(f"after_{k}_um" for k in AFTER), "last_um", "max_abs_e_contour_last_um",
           "nominal_replayed_um", "best_feedback_um", "best_feedback", "below_best_feedback",
           "current_noise_plain_A", "current_noise_last_A", "current_noise_row_bound_A",
           "noise_within_row_bound", "saturated_fraction_max", "monotonic", "largest_rise_um",
           "status")
UNITS = {"trials": "1 (learning trials after the plain run)",
         "q_cutoff_hz": "Hz (Q's cutoff chosen by docs/learning.md (L3) for the entry)",
         "l1_peak": "1 ((L1)'s largest sigma(Q(I - L T)) over the nominal plant and corners)",
         "e_plain_um": "um (mean |e_contour|, trial 0: the plain run)",
         **{f"after_{k}_um": f"um (mean |e_contour| after {k} learning trials)" for k in AFTER},
         "last_um": "um (mean |e_contour| at the last trial)",
         "max_abs_e_contour_last_um": "um (max |e_contour| at the last trial)",
         "nominal_replayed_um": "um (mean |e_contour| on this corner of the signal learned on "
                                "the calibrated stage, replayed without learning)",
         "best_feedback_um": "um (the best tuned feedback entry of the leaderboard, this row)",
         "best_feedback": "the entry that is",
         "below_best_feedback": "1 (best_feedback_um over the last trial's mean; > 1: learning "
                                "is below it)",
         "current_noise_plain_A": "A (RMS above 1 kHz, trial 0)",
         "current_noise_last_A": "A (RMS above 1 kHz, the last trial)",
         "current_noise_row_bound_A": "A (twice SlidingModeContour with Table 1's gains, this "
                                      "row; docs/tuning.md (c))",
         "noise_within_row_bound": "bool", "saturated_fraction_max": "1 (over the trials)",
         "monotonic": "bool ((L5): no trial above the one before by more than 0.001 um)",
         "largest_rise_um": "um (the largest rise from one trial to the next)",
         "size_mm": "mm (largest extent)", "feed_mm_s": "mm/s"}


@dataclass(frozen=True)
class LearningEntry:
    """One learning block over one tuned feedback entry."""

    learn: str
    entry: Entry


def learning_entries(todo: Sequence[Entry], learn: Sequence[str]) -> list[LearningEntry]:
    """Every block of ``learn`` over every tuned entry of ``todo`` that has gains."""
    tuned = [e for e in todo if e.gains == TUNED and e.parameters is not None]
    return [LearningEntry(b, e) for b in learn for e in tuned]


def learning_cases(standard: Sequence[Case], paper: Sequence[Case], corners: bool
                   ) -> list[Case]:
    """The learning set: the standard contours at the fastest feed of the run (the shortest
    runs: 20 trials each) and the paper's two experiments, on the calibrated stage; with
    ``corners`` the paper's experiments also on the four corners (the robustness rows)."""
    fastest = max((c.feed_mm_s for c in standard), default=math.nan)
    out = [_on(c, (CALIBRATED,)) for c in standard if c.feed_mm_s == fastest]
    plants = PLANT_VARIANTS if corners else (CALIBRATED,)
    return out + [_on(c, plants) for c in paper]


def _on(case: Case, plants: tuple[str, ...]) -> Case:
    from dataclasses import replace

    return replace(case, plants=tuple(p for p in plants if p in case.plants))


def design_for(learn: str, entry: Entry, base: Mapping[str, Any]):
    """The block's default design with Q's cutoff chosen by (L3) for the entry's loop
    (:func:`orchestration.learning.convergence.choose_cutoff`: nominal plant and corners),
    and the largest (L1) peak there; :class:`~orchestration.learning.ilc.LearningError`
    when no cutoff meets it or the law has no linearization."""
    from orchestration.learning.convergence import choose_cutoff
    from orchestration.learning.ilc import LearningDesign, LearningError
    from orchestration.tuning.tune import is_linear

    parameters = {**base, **entry.parameters}
    if not is_linear(entry.block, parameters):
        raise LearningError(f"{entry.controller} has no linearization, so docs/learning.md "
                            f"(L1) cannot be checked")
    d = (LearningDesign(learn, gamma_n=0.7, gamma_t=0.35) if learn == "CrossCoupledILC"
         else LearningDesign(learn))
    d, info = choose_cutoff(d, parameters, {CONTOUR: entry.controller})
    return d, max(info["peaks"])


def _row(le: LearningEntry, case: Case, plant: str, trials: int, status: str) -> dict[str, Any]:
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update(learn=le.learn, controller=le.entry.controller, gains=le.entry.gains,
               family=case.family, contour=case.contour, size_mm=case.size_mm,
               feed_mm_s=case.feed_mm_s, plant=plant, trials=trials, status=status,
               set="training" if case.training and plant == CALIBRATED else "held-out",
               best_feedback="", noise_within_row_bound=False, monotonic=False)
    return row


def _trial_row(le, case, plant, trials, tr) -> dict[str, Any]:
    t = tr.table
    m = t["mean_abs_e_contour_um"].to_numpy(float)
    status = COMPLETE if tr.complete and len(t) == trials + 1 else f"error: {tr.error}"
    row = _row(le, case, plant, trials, status)
    if len(t) == 0:
        return row
    rises = [b - a for a, b in itertools.pairwise(m)]
    row.update(e_plain_um=m[0], last_um=m[-1],
               max_abs_e_contour_last_um=float(t["max_abs_e_contour_um"].iloc[-1]),
               current_noise_plain_A=float(t["current_noise_A"].iloc[0]),
               current_noise_last_A=float(t["current_noise_A"].iloc[-1]),
               saturated_fraction_max=float(t["saturated_fraction"].max()),
               largest_rise_um=max([0.0, *rises]),
               monotonic=bool(all(r <= DELTA for r in rises)))
    for k in AFTER:
        if k < len(m):
            row[f"after_{k}_um"] = m[k]
    return row


def evaluate_learning(todo: Sequence[LearningEntry], cases: Sequence[Case],
                      base: Mapping[str, Any], trials: int = max(AFTER),
                      progress: Callable[[str], None] | None = None
                      ) -> list[dict[str, Any]]:
    """The learning rows of every entry of ``todo`` on every case and plant (module
    docstring); a trial is a direct run (:func:`orchestration.learning.trials.run_trials`).
    Each entry's design is checked first (:func:`design_for`: (L3)'s cutoff, (L1) on the
    nominal plant and the corners): an entry that fails is refused on every row, naming
    why, before any trial runs (the polar controller: no linearization; and a shaped
    reference leaves its one circle)."""
    from orchestration.engines.interrupts import is_interruption
    from orchestration.learning.ilc import LearningError, shaped
    from orchestration.learning.trials import run_trials, trial_metrics
    from orchestration.run import run
    from orchestration.tuning import constraints as limits

    plants = dict(zip(PLANT_VARIANTS, [dict(base), *limits.corners(base)], strict=True))
    rows = []
    for le in todo:
        try:
            design, peak = design_for(le.learn, le.entry, base)
        except LearningError as exc:
            rows += [_row(le, case, plant, trials, f"{REFUSED}{exc}") for case in cases
                     for plant in case.plants]
            continue
        for case in cases:
            learned: np.ndarray | None = None
            for plant in case.plants:
                parameters = {**plants[plant], **le.entry.parameters, **_circle(le.entry, case)}
                blocks = {CONTOUR: le.entry.controller}
                if progress is not None:
                    progress(f"{le.learn} over {le.entry.controller} on {case.contour} "
                             f"({plant})")
                try:
                    tr = run_trials(case.table, case.contour, design, trials, blocks=blocks,
                                    parameters=parameters)
                except (ContouringError, ValueError) as exc:
                    rows.append(_row(le, case, plant, trials, f"{REFUSED}{exc}"))
                    continue
                if not tr.complete and is_interruption(tr.error):
                    raise KeyboardInterrupt(tr.error)
                row = _trial_row(le, case, plant, trials, tr)
                row.update(q_cutoff_hz=design.q_cutoff, l1_peak=peak)
                if plant == CALIBRATED and tr.complete:
                    learned = tr.last_u
                elif learned is not None:  # the robustness row: the nominal signal replayed
                    res = run(shaped(case.table, learned, case.contour), backend="direct",
                              parameters=parameters, blocks=blocks, label="replayed")
                    if res.complete:
                        row["nominal_replayed_um"] = trial_metrics(
                            res.df, case.table, learned, case.table.sample_time
                        )["mean_abs_e_contour_um"]
                rows.append(row)
    return rows


def frame(rows: Sequence[Mapping[str, Any]], leaderboard: pd.DataFrame | None = None
          ) -> pd.DataFrame:
    """The learning rows as a tidy frame; with the ``leaderboard``, each row's best tuned
    feedback entry there and rule (c)'s bound on the row (twice Table 1's paper loop)."""
    df = pd.DataFrame(list(rows), columns=list(COLUMNS))
    if leaderboard is not None and len(df):
        ok = leaderboard[(leaderboard["status"] == COMPLETE) & (leaderboard["gains"] == TUNED)]
        key = list(ROW_KEY)
        best = ok.loc[ok.groupby(key)["mean_abs_e_contour_um"].idxmin()].set_index(key)
        bound = leaderboard.drop_duplicates(key).set_index(key)["current_noise_row_bound_A"]
        index = pd.MultiIndex.from_frame(df[key])
        df["best_feedback_um"] = best["mean_abs_e_contour_um"].reindex(index).to_numpy()
        df["best_feedback"] = best["controller"].reindex(index).fillna("").to_numpy()
        df["current_noise_row_bound_A"] = bound.reindex(index).to_numpy()
    if len(df):
        df["below_best_feedback"] = df["best_feedback_um"] / df["last_um"]
        df["noise_within_row_bound"] = (df["current_noise_last_A"]
                                        <= df["current_noise_row_bound_A"]).astype(bool)
    df.attrs["units"] = dict(UNITS)
    return df


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per (learn, controller), over the complete held-out calibrated rows: the median of
    the plain run, after 1, 5 and 20 trials, the median improvement over the best tuned
    feedback, how many rows (L5) and the noise bound hold on; and on the corners, the median
    learned-on-the-corner and nominal-replayed errors."""
    ok = df[df["status"] == COMPLETE]
    out = []
    for (learn, controller), g in ok.groupby(["learn", "controller"], sort=False):
        cal = g[g["plant"] == CALIBRATED]
        cor = g[g["plant"] != CALIBRATED]
        out.append({"learn": learn, "controller": controller, "rows": len(cal),
                    "plain_um": cal["e_plain_um"].median(),
                    **{f"after_{k}_um": cal[f"after_{k}_um"].median() for k in AFTER},
                    "best_feedback_um": cal["best_feedback_um"].median(),
                    "below_best_feedback": cal["below_best_feedback"].median(),
                    "monotonic_rows": int(cal["monotonic"].sum()),
                    "noise_within_bound_rows": int(cal["noise_within_row_bound"].sum()),
                    "corners_plain_um": cor["e_plain_um"].median(),
                    "corners_last_um": cor["last_um"].median(),
                    "corners_nominal_replayed_um": cor["nominal_replayed_um"].median(),
                    "corners_replayed_worst_um": cor["nominal_replayed_um"].max()})
    return pd.DataFrame(out)


def write_learning(df: pd.DataFrame, out: Path, partial: bool, command: str = "",
                   wall_s: float = math.nan) -> list[Path]:
    """``learning.csv``, its units and (complete runs) ``learning.md`` (the summary and the
    rows), each written whole; ``.partial`` names for a run cut short."""
    from components.common.atomic import atomic_output
    from orchestration.benchmark.report import md, write_table

    paths = write_table(df, out, (LEARNING, LEARNING_UNITS), COLUMNS, UNITS, partial)
    if not partial:
        cols = ["learn", "controller", "contour", "size_mm", "feed_mm_s", "plant", "e_plain_um",
                *(f"after_{k}_um" for k in AFTER), "last_um", "nominal_replayed_um",
                "best_feedback_um",
                "below_best_feedback", "current_noise_last_A", "current_noise_row_bound_A",
                "monotonic", "largest_rise_um", "status"]
        text = ["# Learning entries: ILC over the tuned feedback entries", "",
                f"`{command}`: {len(df)} learning rows, {wall_s:.0f} s for them. The update "
                "reads the encoder's q; every trial a fresh run from the same initial state; "
                "mean |e_contour| [um] against the original path.", "",
                "## Summary (medians over the calibrated rows; corners: the paper's "
                "experiments)", "", md(summary(df)), "## Rows", "", md(df[cols])]
        target = out / LEARNING_REPORT
        with atomic_output(target) as tmp:
            Path(tmp).write_text("\n".join(text), encoding="utf-8")
        paths.append(target)
    return paths


__all__ = ["AFTER", "COLUMNS", "DELTA", "LEARNING", "LEARNING_REPORT", "LEARNING_UNITS",
           "LEARN_BLOCKS", "ON_PLANT", "UNITS", "LearningEntry", "evaluate_learning", "frame",
           "learning_cases", "learning_entries", "summary", "write_learning"]
