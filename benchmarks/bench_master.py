"""Real-time factor of the master at 10 kHz and the cost of one FMI call through it.

The paper's loop (Fig. 4, default plant with friction and measurement) on the circle of
Experiment 1, 16 laps (about 1 s of motion), with the FMU backend in both execution
orders and the direct backend.  Wall times are the best of ``REPEAT`` runs (the machine
is shared: the best run is the one least disturbed); the comparison that matters is the
ratio within one run of this script.
"""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from orchestration.experiments import EXPERIMENTS, calibrated_parameters
from orchestration.fmu_slave import fmu_factory
from orchestration.run import DEFAULT_FMU_DIR, ensure_fmus, run

REPEAT = 3
TITLE = "Master real-time factor at 10 kHz"


def _best(fn, repeat: int = REPEAT):
    best = None
    for _ in range(repeat):
        res = fn()
        wall = res.attrs["wall_time_s"]
        if best is None or wall < best.attrs["wall_time_s"]:
            best = res
    return best


def master_rows(fmu_dir: Path) -> list[dict]:
    table = EXPERIMENTS[0].reference(laps=16)
    params = calibrated_parameters()
    rows = []
    for backend, order in (("fmi", "gauss-seidel"), ("fmi", "jacobi"), ("direct", "gauss-seidel")):
        res = _best(lambda b=backend, o=order: run(table, backend=b, order=o, parameters=params,
                                                   fmu_dir=fmu_dir))
        sim, wall = res.attrs["simulated_time_s"], res.attrs["wall_time_s"]
        rows.append({"engine": f"project master, {backend} backend", "order": order,
                     "steps": len(res.df), "simulated_s": sim, "wall_s": wall,
                     "real_time_factor": sim / wall, "us_per_step": wall / len(res.df) * 1e6})
    return rows


def call_rows(fmu_dir: Path, n: int = 20000) -> list[dict]:
    """Microseconds per set_inputs / do_step / get_outputs of each FMU through FMUSlave."""
    factory = fmu_factory(fmu_dir)
    rows = []
    for name, kind in (("Plant", "XYStage"), ("Controller", "AccelerationDOB"),
                       ("Contour", "SlidingModeContour")):
        s = factory(name, kind)
        s.setup({}, 0.0, 1e-4)
        s.initialize()
        u = [0.0] * len(s.input_names)
        timings = {}
        t0 = time.perf_counter()
        for _ in range(n):
            s.set_inputs(u)
        timings["set_inputs"] = (time.perf_counter() - t0) / n * 1e6
        t0 = time.perf_counter()
        for k in range(n):
            s.do_step(k * 1e-4, 1e-4)
        timings["do_step"] = (time.perf_counter() - t0) / n * 1e6
        t0 = time.perf_counter()
        for _ in range(n):
            s.get_outputs()
        timings["get_outputs"] = (time.perf_counter() - t0) / n * 1e6
        s.terminate()
        rows.append({"fmu": kind, "inputs": len(s.input_names), "outputs": len(s.output_names),
                     **{f"{k}_us": v for k, v in timings.items()}})
    factory.cleanup()
    return rows


def run_benchmark() -> list[tuple[str, pd.DataFrame, str]]:
    fmu_dir = ensure_fmus(DEFAULT_FMU_DIR)
    master = pd.DataFrame(master_rows(fmu_dir))
    direct = master.loc[master["engine"].str.contains("direct"), "wall_s"].iloc[0]
    master["wall_vs_direct"] = master["wall_s"] / direct
    calls = pd.DataFrame(call_rows(fmu_dir))
    notes = ("Targets: FMU backend >= 1x real time, direct backend >= 5x. One batched "
             "fmi2SetReal and one fmi2GetReal per FMU per step, ctypes buffers allocated once.")
    return [(TITLE, master, notes),
            ("Cost of one FMI call through the master (FMUSlave)", calls,
             "Each call crosses ctypes into pythonfmu's C wrapper and back into the "
             "FMU's Python code; microseconds per call, mean of 20000.")]


if __name__ == "__main__":
    for title, df, notes in run_benchmark():
        print(f"\n{title}\n{df.to_string(index=False, float_format=lambda v: f'{v:.4g}')}\n{notes}")
