"""Step cost of the FMI 3.0 backend beside the FMI 2.0 one, in one run.

The same loop as :mod:`benchmarks.bench_master` (the paper's loop with the calibrated
plant on the circle of Experiment 1, 16 laps, about 1 s of motion) through the FMI 2.0
FMUs (``fmpy.fmi2.FMU2Slave``), the FMI 3.0 FMUs (``fmpy.fmi3.FMU3Slave``) and the direct
backend, in both execution orders; then the cost of each FMI call of a step, and the
build time of each version's four FMUs.  Ratios are within this one run of the script.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import pandas as pd

from benchmarks.bench_master import call_rows, master_rows
from orchestration.engines.fmu3_slave import fmu3_factory
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.run import DEFAULT_FMU_DIRS, build_paper_fmus, ensure_fmus

TITLE = "FMI 3.0 backend beside FMI 2.0: step cost at 10 kHz"
CASES = tuple((backend, order) for order in ("gauss-seidel", "jacobi")
              for backend in ("fmi", "fmi3", "direct"))
#: Rounds of the cases: each round runs every case once, the best round of each case counts.
ROUNDS = 5


def step_table() -> pd.DataFrame:
    """us/step of each backend and order, and the ratio to FMI 2.0 in the same order.

    The cases are interleaved (round after round), so a burst of load from other work on
    the shared machine hits every backend alike instead of one case's repeats.
    """
    dirs = {"fmi": ensure_fmus(DEFAULT_FMU_DIRS[2], 2), "fmi3": ensure_fmus(DEFAULT_FMU_DIRS[3], 3)}
    rounds = [pd.DataFrame(master_rows(dirs["fmi"], CASES, dirs, repeat=1)) for _ in range(ROUNDS)]
    walls = pd.concat([r["wall_s"] for r in rounds], axis=1).to_numpy()
    rows = pd.DataFrame([rounds[walls[i].argmin()].iloc[i] for i in range(len(CASES))]).reset_index(drop=True)
    rows.insert(0, "backend", [b for b, _ in CASES])
    fmi2 = rows[rows["backend"] == "fmi"].set_index("order")["us_per_step"]
    rows["vs_fmi2"] = rows["us_per_step"] / rows["order"].map(fmi2)
    return rows[["backend", "order", "steps", "wall_s", "real_time_factor", "us_per_step", "vs_fmi2"]]


def call_table() -> pd.DataFrame:
    """us per set_inputs / do_step / get_outputs of each FMU, both versions side by side."""
    two = pd.DataFrame(call_rows(ensure_fmus(DEFAULT_FMU_DIRS[2], 2), backend=fmu_factory))
    three = pd.DataFrame(call_rows(ensure_fmus(DEFAULT_FMU_DIRS[3], 3), backend=fmu3_factory))
    out = two[["fmu", "inputs", "outputs"]].copy()
    for call in ("set_inputs", "do_step", "get_outputs"):
        out[f"{call}_fmi2_us"] = two[f"{call}_us"]
        out[f"{call}_fmi3_us"] = three[f"{call}_us"]
    total2 = two[["set_inputs_us", "do_step_us", "get_outputs_us"]].sum(axis=1)
    total3 = three[["set_inputs_us", "do_step_us", "get_outputs_us"]].sum(axis=1)
    out["step_fmi3_vs_fmi2"] = total3 / total2
    return out


def build_table() -> pd.DataFrame:
    """Seconds to build the four FMUs of each version (best of 3, into a fresh directory)."""
    rows = []
    for version in (2, 3):
        best = float("inf")
        for _ in range(3):
            with tempfile.TemporaryDirectory(prefix="bench-build-") as tmp:
                t0 = time.perf_counter()
                built = build_paper_fmus(Path(tmp), fmi_version=version)
                best = min(best, time.perf_counter() - t0)
                size = sum(p.stat().st_size for p in built.values()) / 1024
        rows.append({"fmi_version": f"{version}.0", "fmus": len(built), "build_s": best,
                     "total_kB": size})
    return pd.DataFrame(rows)


def run() -> list[tuple[str, pd.DataFrame, str]]:
    """Benchmark sections for ``python -m benchmarks``."""
    return [
        (TITLE, step_table(),
         f"Best of {ROUNDS} interleaved rounds. vs_fmi2: us/step over the FMI 2.0 backend's in "
         "the same order. "
         "Both backends make three FMI calls per FMU per step (one batched set of all inputs, "
         "doStep, one batched get of all outputs) on ctypes buffers allocated once; the FMU "
         "code is the same Python, so the difference is fmpy's and the two pythonfmu wrappers'."),
        ("Cost of one FMI call, FMI 2.0 beside FMI 3.0", call_table(),
         "Microseconds per call through the master's slave (FMUSlave, FMU3Slave), mean of 20000; "
         "step_fmi3_vs_fmi2: the sum of the three calls, FMI 3.0 over FMI 2.0."),
        ("Build time of the four FMUs", build_table(),
         "contouring fmus build (the paper circle in TrajectoryReference), best of 3."),
    ]


if __name__ == "__main__":
    for title, df, notes in run():
        print(f"\n{title}\n{df.to_string(index=False, float_format=lambda v: f'{v:.4g}')}\n{notes}")
