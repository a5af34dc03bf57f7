"""The backends on the compiled core against the Python blocks (issue 27, items 3 and 5).

In one run of the script, ``CONTOURING_CORE`` switched between ``python`` and ``native``:

- **direct**: the paper circle (Experiment 1, calibrated plant) of 1 and of 16 laps through
  :func:`orchestration.run.run` (best of ``REPEAT``): the master's loop (``wall_time_s``)
  and the whole call; the *marginal* rate between the two lengths (start-up cancels) is
  the real-time factor of the loop (target: 20x);
- **batch**: ``RUNS`` runs of the Monte Carlo study's draws (examples/sweeps/montecarlo.toml:
  mass, motor constant, friction; half of them with the contour controller) in one
  :func:`~orchestration.engines.batch.run_batch`, us per run-step; the 10,000-run study on
  two workers extrapolated from it (``BENCH_BACKENDS_FULL=1`` runs the sweep itself);
- **tune**: ``contouring tune`` of the paper's controller with ``BUDGET`` candidates, seed 0,
  on the numpy batch and on the core, and whether both pick the same gains.

Heavy parts run under the caller's ``nice``; the machine is shared, the ratios count.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

TITLE = "Backends on the compiled core: direct, batch, tune"
REPEAT = 3
RUNS = 400
BUDGET = int(os.environ.get("BENCH_BACKENDS_BUDGET", "200"))
ROOT = Path(__file__).resolve().parents[1]
CORES = ("python", "native")
CONTOURING = str(Path(sys.executable).parent / "contouring")


def _with_core(core: str):
    os.environ["CONTOURING_CORE"] = core


def direct_rows() -> list[dict]:
    from orchestration import run as run_api
    from orchestration.experiments import EXPERIMENTS, calibrated_parameters

    params = calibrated_parameters()
    tables = {laps: EXPERIMENTS[0].reference(laps=laps) for laps in (1, 16)}
    rows = []
    for core in CORES:
        _with_core(core)
        got = {}
        for laps, table in tables.items():
            best = (np.inf, np.inf, np.inf)
            for _ in range(REPEAT):
                t, c = time.perf_counter(), time.process_time()
                res = run_api.run(table, backend="direct", parameters=params)
                best = min(best, (res.attrs["wall_time_s"], time.perf_counter() - t,
                                  time.process_time() - c))
            got[laps] = (len(res.df), *best)
        (n1, loop1, call1, cpu1), (n16, loop16, call16, cpu16) = got[1], got[16]
        steps = n16 - n1
        for what, a, b in (("loop", loop1, loop16), ("whole run()", call1, call16),
                           ("whole run(), cpu", cpu1, cpu16)):
            us = (b - a) / steps * 1e6
            rows.append({"part": f"direct {what}", "core": core, "1 lap [s]": a,
                         "16 laps [s]": b, "marginal [us/step]": us,
                         "real-time factor": 100.0 / us})
    return rows


def direct_loop_cpu_rows() -> list[dict]:
    """The master's loop alone (:func:`orchestration.engines.master.simulate`, the direct
    backend's slaves) timed in wall and in the process's CPU time, 1 and 16 laps of the
    paper circle, best of ``REPEAT``: the marginal rate, start-up cancelled."""
    from orchestration.engines.master import simulate
    from orchestration.experiments import EXPERIMENTS, calibrated_parameters
    from orchestration.system import REFERENCE_SIGNALS, build_system
    from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD

    params = calibrated_parameters()
    rows = []
    for core in CORES:
        _with_core(core)
        got = {}
        for laps in (1, 16):
            table = EXPERIMENTS[0].reference(laps=laps)
            system = build_system(table, True, params)
            fed = table.shifted(PAPER_V_AHEAD, PAPER_A_AHEAD)
            signals = {s: fed[s].to_numpy() for s in REFERENCE_SIGNALS}
            best = (np.inf, np.inf)
            for _ in range(REPEAT):
                t, c = time.perf_counter(), time.process_time()
                simulate(system, signals, n_steps=len(table), checked=True)
                best = min(best, (time.perf_counter() - t, time.process_time() - c))
            got[laps] = (len(table), *best)
        (n1, wall1, cpu1), (n16, wall16, cpu16) = got[1], got[16]
        for what, a, b in (("loop (simulate), wall", wall1, wall16),
                           ("loop (simulate), cpu", cpu1, cpu16)):
            us = (b - a) / (n16 - n1) * 1e6
            rows.append({"part": f"direct {what}", "core": core, "1 lap [s]": a,
                         "16 laps [s]": b, "marginal [us/step]": us,
                         "real-time factor": 100.0 / us})
    return rows


def _draws(n: int) -> list:
    from orchestration.engines.batch import BatchRun

    rng = np.random.default_rng(13)
    runs = []
    for i in range(n):
        p = {"Plant.M.x": rng.uniform(0.27, 0.33), "Plant.M.y": rng.uniform(0.81, 0.99)}
        for a in "xy":
            p[f"Plant.Kt.{a}"] = rng.uniform(3.87, 4.73)
            p[f"Plant.Fc.{a}"] = float(np.exp(rng.uniform(np.log(0.38), np.log(1.52))))
            p[f"Plant.Fs.{a}"] = float(np.exp(rng.uniform(np.log(0.46), np.log(1.83))))
        runs.append(BatchRun(contour=bool(i % 2), parameters={k: float(v) for k, v in p.items()}))
    return runs


def batch_rows() -> list[dict]:
    from orchestration.engines.batch import run_batch
    from orchestration.experiments import EXPERIMENTS

    table = EXPERIMENTS[0].reference()
    runs = _draws(RUNS)
    rows, metrics = [], {}
    for core in CORES:
        _with_core("auto" if core == "python" else core)  # auto: the numpy batch
        t, c = time.perf_counter(), time.process_time()
        out = run_batch(table, runs)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        keys = sorted(out[0].metrics)
        metrics[core] = np.array([[o.metrics[k] for k in keys] for o in out], dtype=float)
        us = cpu / (RUNS * len(table)) * 1e6
        rows.append({"part": f"batch of {RUNS} Monte Carlo draws", "core": core,
                     "wall [s]": wall, "cpu [s]": cpu, "cpu [us/run-step]": us,
                     "10,000 runs on 2 workers, cpu-bound [s]": us * 1e-6 * 10_000 * len(table) / 2})
    a, c = metrics["python"], metrics["native"]
    differ = (a != c) & ~(np.isnan(a) & np.isnan(c))
    scale = np.where(a != 0, np.abs(a), 1.0)
    rel = np.where(differ, np.abs(c - a) / scale, 0.0)
    rows.append({"part": f"numpy batch vs C batch: metric values that differ, of {a.size}",
                 "core": "", "wall [s]": float(differ.sum())})
    rows.append({"part": "numpy batch vs C batch: largest relative difference of a metric",
                 "core": "", "wall [s]": float(rel.max())})
    if os.environ.get("BENCH_BACKENDS_FULL"):
        for core in CORES:
            with tempfile.TemporaryDirectory() as out:
                env = {**os.environ, "CONTOURING_CORE": "auto" if core == "python" else core}
                t = time.perf_counter()
                subprocess.run([CONTOURING, "sweep",
                                str(ROOT / "examples/sweeps/montecarlo.toml"), "--out",
                                f"{out}/mc", "--workers", "2"], env=env, check=True,
                               capture_output=True)
                rows.append({"part": "montecarlo.toml, 10,000 runs, --workers 2", "core": core,
                             "wall [s]": time.perf_counter() - t})
    return rows


def tune_rows() -> list[dict]:
    rows, picked = [], {}
    with tempfile.TemporaryDirectory() as out:
        for core in CORES:
            env = {**os.environ, "CONTOURING_CORE": "auto" if core == "python" else core}
            path = Path(out) / f"{core}.toml"
            t = time.perf_counter()
            subprocess.run([CONTOURING, "tune", "--contour",
                            "SlidingModeContour", "--budget", str(BUDGET), "--seed", "0",
                            "--out", str(path), "--quiet"], env=env, check=True,
                           capture_output=True)
            wall = time.perf_counter() - t
            from orchestration.tuning.gains import read

            picked[core] = read(path).gains
            rows.append({"part": f"contouring tune, {BUDGET} candidates, seed 0", "core": core,
                         "wall [s]": wall})
    same = picked["python"] == picked["native"]
    worst = max(abs(picked["native"][k] / picked["python"][k] - 1) for k in picked["python"])
    rows.append({"part": "the same gains picked" if same else
                 f"different gains picked (largest relative difference {worst:.2e})",
                 "core": "", "wall [s]": float(worst)})
    return rows


def run():
    from fmus.native.core import compiler

    if compiler() is None:
        return (TITLE, pd.DataFrame([{"part": "no C compiler: nothing to compare"}]), "")
    before = os.environ.get("CONTOURING_CORE")
    try:
        direct = pd.DataFrame(direct_rows() + direct_loop_cpu_rows())
        batch = pd.DataFrame(batch_rows())
        tune = pd.DataFrame(tune_rows())
    finally:
        if before is None:
            os.environ.pop("CONTOURING_CORE", None)
        else:
            os.environ["CONTOURING_CORE"] = before
    notes = ("core python: the Python blocks (CONTOURING_CORE=python; for the batch and the "
             "tune, the numpy batch, today's default); core native: the compiled core "
             "(CONTOURING_CORE=native). The direct loop's marginal rate is between a 16-lap "
             "and a 1-lap paper circle. The batch's cpu per run-step is the process time "
             "over runs x steps (the machine is shared: wall times are inflated, cpu is not "
             "contended); the 10,000-run figure is that cpu over two workers, without the "
             "sweep's start-up.")
    return [(TITLE, direct, notes), (f"{TITLE} (batch)", batch, ""),
            (f"{TITLE} (tune)", tune, "")]
