"""``contouring benchmark``: wall time of ``--quick`` and of the whole benchmark.

Targets (issue 20): the whole benchmark under 20 min on the 2-core machine, ``--quick``
under 2 min.  Both run as the command runs them (a subprocess, the progress bar off), with
the per-axis loop's and the paper's controller's tuned gains of ``orchestration/data/gains/`` when
there (a block without a file is "not tuned" and costs nothing).  ``BENCH_BENCHMARK_QUICK_ONLY=1``
skips the whole benchmark (minutes).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

TITLE = "contouring benchmark: --quick and the whole test set"
TARGETS_S = {"--quick": 120.0, "whole": 1200.0}


def _time(args: list[str]) -> tuple[float, int, int]:
    exe = Path(sys.executable).with_name("contouring")
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        done = subprocess.run([str(exe), "benchmark", *args, "--quiet", "--out", out],
                              capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t
        board = Path(out) / "leaderboard.csv"
        rows = len(pd.read_csv(board)) if board.exists() else 0
    return wall, rows, done.returncode


def run():
    rows = []
    for name, args in (("--quick", ["--quick"]), ("whole", [])):
        if name == "whole" and os.environ.get("BENCH_BENCHMARK_QUICK_ONLY"):
            continue
        wall, n, rc = _time(args)
        rows.append({"run": name, "rows": n, "exit": rc, "wall_s": wall,
                     "target_s": TARGETS_S[name], "met": wall < TARGETS_S[name]})
    notes = ("Wall time of `contouring benchmark [--quick] --out DIR` as a subprocess (the "
             "step costs of the leaderboard's direct runs included). The machine is shared: "
             "the wall time depends on the load.")
    return TITLE, pd.DataFrame(rows), notes


if __name__ == "__main__":
    title, df, notes = run()
    print(title)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    print(notes)
