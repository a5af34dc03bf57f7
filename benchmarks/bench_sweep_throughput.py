"""Sweep throughput (runs per minute) with 1 and 2 Dask workers.

A fixed sweep of 16 FMU runs (both paper experiments at their feeds, both controllers,
``Contour.k1`` at four values) runs on a LocalCluster of 1 and of 2 worker processes.
Throughput counts from the first task submitted to the last row written (trajectories
generated on the workers included), without the cluster's start-up, which is given
apart.  For scale, the same runs one after the other in this process without Dask.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import pandas as pd

from orchestration.run import ensure_fmus
from orchestration.run import run as run_once
from orchestration.sweep import dask_client, make_reference, parse_sweep, run_sweep

TITLE = "Sweep throughput (runs per minute) with 1 and 2 workers"
REPEATS = 2
SWEEP = {
    "sweep": {"name": "throughput", "backend": "fmi"},
    "base": [{"experiment": "circle"}, {"experiment": "freeform"}],
    "vary": {"Contour.k1": [5.0, 10.0, 15.0, 20.0]},
}


def serial(sweep, fmu_dir: Path) -> float:
    """Wall time [s] of the sweep's runs one by one in this process (no Dask)."""
    start = time.perf_counter()
    tables = {}
    for p in sweep.points:
        if p.trajectory_key not in tables:
            tables[p.trajectory_key] = make_reference(p.image, p.reference, p.trajectory).table
        run_once(tables[p.trajectory_key], contour=p.controller != "acceleration", backend=sweep.backend,
                 parameters=p.parameters, fmu_dir=fmu_dir)
    return time.perf_counter() - start


def on_cluster(sweep, fmu_dir: Path, workers: int, scratch: Path) -> tuple[float, float, float, float]:
    """(start-up [s], best sweep wall time [s], its mean per-run wall time on a worker [s],
    CPU load average after it)."""
    start = time.perf_counter()
    with dask_client(workers=workers) as client:
        client.wait_for_workers(workers)
        startup = time.perf_counter() - start
        best, per_run = float("inf"), float("nan")
        for i in range(REPEATS):
            t0 = time.perf_counter()
            df = run_sweep(sweep, scratch / f"w{workers}-{i}", fmu_dir=fmu_dir, progress=False,
                           client=client)
            wall = time.perf_counter() - t0
            if wall < best:
                best, per_run = wall, float(df["wall_time_s"].mean())
            if not (df["status"] == "ok").all():
                raise RuntimeError(f"benchmark sweep failed: {df['error'].tolist()}")
        load = os.getloadavg()[0]
    return startup, best, per_run, load


def run() -> tuple[str, pd.DataFrame, str]:
    sweep = parse_sweep(SWEEP)
    n = len(sweep.points)
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        scratch = Path(tmp)
        fmu_dir = ensure_fmus(scratch / "fmus")
        serial_s = min(serial(sweep, fmu_dir) for _ in range(REPEATS))
        rows = [{"how": "in-process, one by one (no Dask)", "workers": 1, "start-up [s]": float("nan"),
                 "sweep wall [s]": serial_s, "runs/min": n / serial_s * 60,
                 "per-run wall [s]": serial_s / n, "load avg (1 min)": float("nan")}]
        for workers in (1, 2):
            startup, wall, per_run, load = on_cluster(sweep, fmu_dir, workers, scratch)
            rows.append({"how": "LocalCluster, processes, 1 thread each", "workers": workers,
                         "start-up [s]": startup, "sweep wall [s]": wall, "runs/min": n / wall * 60,
                         "per-run wall [s]": per_run, "load avg (1 min)": load})
    table = pd.DataFrame(rows)
    one = table.loc[1, "runs/min"]
    table["vs 1 worker"] = table["runs/min"] / one
    ratio = table.loc[2, "runs/min"] / one
    notes = (f"{n} runs per sweep (FMU backend, paper experiments 1 and 2, both controllers, "
             f"Contour.k1 in 5, 10, 15, 20), best of {REPEATS} sweeps on a warm cluster; a run "
             f"simulates {_sim_seconds(sweep):.2f} s on average.  2 workers give {ratio:.2f}x "
             "the throughput of 1 (target: at least 1.7x on this 2-core machine).  The machine "
             "is shared: the load average shows what else ran, and a per-run wall time that grows "
             "with 2 workers shows the two runs competing for the CPUs.")
    return TITLE, table, notes


def _sim_seconds(sweep) -> float:
    totals = [make_reference(b.image and str(b.image), None, b.trajectory).table for b in sweep.bases]
    return sum(len(t) for t in totals) / len(totals) * sweep.step_size
