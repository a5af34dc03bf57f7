"""``contouring benchmark``: every contour block and the per-axis loop, default and tuned gains,
over the held-out test set of ``docs/tuning.md`` (issues 20 and 25; ``docs/benchmark.md``).

By concern:

- :mod:`~orchestration.benchmark.cases`: the test set (the standard contours, the paper's
  experiments, the range users run), on which plant variants, in batches of like length;
- :mod:`~orchestration.benchmark.evaluation`: the entries (blocks x default/tuned gains), the
  rows from one batch per group, the leaderboard frame with rule (c)'s bound per row;
- :mod:`~orchestration.benchmark.tables`: the numbers of the report (ranking, spreads of the
  per-row improvements by feed and size, worst places, noise, |S| at the corners);
- :mod:`~orchestration.benchmark.report`: the files (leaderboard, units, ``report.md``,
  figures), complete or ``.partial``.
"""

from __future__ import annotations

from orchestration.benchmark.cases import (
    CALIBRATED,
    FEEDS_MM_S,
    PLANT_VARIANTS,
    SIZE_MM,
    STANDARD_SHAPES,
    Case,
    describe,
    length_groups,
    paper_cases,
    range_cases,
    standard_cases,
)
from orchestration.benchmark.evaluation import (
    COLUMNS,
    COMPLETE,
    DEFAULT,
    NOT_A_CIRCLE,
    NOT_TUNED,
    TIED,
    TUNED,
    UNITS,
    BenchmarkError,
    Entry,
    benchmarked_blocks,
    corner_peaks,
    default_gains_dir,
    entries,
    evaluate,
    frame,
    read_gains_dir,
    read_special,
    refused_rows,
    step_cost,
    with_costs,
)
from orchestration.benchmark.report import (
    FIGURES,
    LEADERBOARD,
    REPORT,
    UNITS_FILE,
    write,
    write_rows,
)
from orchestration.benchmark.tables import ranking, ratios, spreads

__all__ = ["CALIBRATED", "COLUMNS", "COMPLETE", "DEFAULT", "FEEDS_MM_S", "FIGURES", "LEADERBOARD",
           "NOT_A_CIRCLE", "NOT_TUNED", "PLANT_VARIANTS", "REPORT", "SIZE_MM", "STANDARD_SHAPES",
           "TIED", "TUNED", "UNITS", "UNITS_FILE", "BenchmarkError", "Case", "Entry",
           "benchmarked_blocks", "corner_peaks", "default_gains_dir", "describe", "entries",
           "evaluate", "frame", "length_groups", "paper_cases", "range_cases", "ranking",
           "ratios", "read_gains_dir", "read_special", "refused_rows", "spreads",
           "standard_cases", "step_cost", "with_costs", "write", "write_rows"]
