"""The batched direct backend, start-up and result writing, and `contouring run` end to end.

Four sections (issue 13; the fourth issue 27 item 4):

1. runs per second against the batch size N (1 .. 10,000) for the batched backend
   (:mod:`orchestration.engines.batch`) on the circle of Experiment 1 (5 laps, 3,400 steps),
   beside one run of the scalar direct backend and of the FMU backend (their runs per
   second do not depend on N: one run after the other), with the peak memory of each (a
   fresh process per measurement: its peak RSS, the interpreter and libraries included);
2. start-up of the command line (``contouring --help`` and every command's ``--help``,
   best of 5, from outside) and writing a results table (10,000 rows x 30 columns): the
   CSV writer of :mod:`orchestration.results` against pandas' ``to_csv``, and Parquet;
3. the real-time factor of ``contouring run`` for both backends measured from outside: the
   wall-time difference between a long and a short run (so the fixed start-up cancels)
   against the simulated-time difference, beside the master loop's own factor (the same
   difference of the loop's wall times the command prints);
4. the batch's cost per run against N (100, 1,000, 5,000) under the environment Dask's nanny
   gives its workers: runs/s, peak RSS, minor page faults and system time per batch
   (:func:`scaling`; :func:`scaling_point` takes another tree, e.g. an older commit's
   files, for a before/after in the same hour);
5. the batch metrics alone against N; 6. the cost of a distinct run's description
   (:func:`description_cost`, also with another tree).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

TITLE = "Batched direct backend: runs per second against N"
SIZES = (1, 10, 100, 1000, 10000)
BIN = Path(sys.executable).parent
CHILD = r"""
import json, resource, sys, time
from orchestration.experiments import EXPERIMENTS, calibrated_parameters
backend, n = sys.argv[1], int(sys.argv[2])
exp = next(e for e in EXPERIMENTS if e.name == "circle")
table = exp.reference()
params = calibrated_parameters("parallel")
start = time.perf_counter()
if backend == "batch":
    from orchestration.engines.batch import BatchRun, run_batch
    runs = [BatchRun(True, {**params, "Plant.M.x": 0.3 * (1 + 0.1 * (i % 11) / 10)})
            for i in range(n)]
    out = run_batch(table, runs)
    assert all(o.complete for o in out)
else:
    from orchestration.run import run
    res = run(table, backend=backend, parameters=params)
    assert res.complete
wall = time.perf_counter() - start
print(json.dumps({"wall": wall, "steps": len(table),
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _child(code: str, *args: object, tree: str | None = None,
           env: dict[str, str] | None = None) -> dict:
    """The JSON object a fresh interpreter running ``code`` (with ``args``) prints last: the
    project at ``tree`` on ``PYTHONPATH`` (its working folder) if given, in ``env`` (default:
    this process's environment)."""
    env = dict(os.environ if env is None else env)
    if tree is not None:
        env["PYTHONPATH"] = tree
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                         text=True, check=True, env=env, cwd=tree or None).stdout
    return json.loads(out.strip().splitlines()[-1])


def throughput() -> tuple[str, pd.DataFrame, str]:
    rows = []
    for backend in ("direct", "fmi"):
        m = _child(CHILD, backend, 1)
        rows.append({"backend": backend, "N": 1, "wall [s]": m["wall"],
                     "runs/s": 1 / m["wall"], "run-steps/s": m["steps"] / m["wall"],
                     "peak RSS [MB]": m["rss_mb"]})
    for n in SIZES:
        m = _child(CHILD, "batch", n)
        rows.append({"backend": "batch", "N": n, "wall [s]": m["wall"], "runs/s": n / m["wall"],
                     "run-steps/s": n * m["steps"] / m["wall"], "peak RSS [MB]": m["rss_mb"]})
    df = pd.DataFrame(rows)
    direct = df[df["backend"] == "direct"]["runs/s"].iloc[0]
    df["x direct"] = df["runs/s"] / direct
    notes = (f"One run is the circle of Experiment 1 ({m['steps']} steps, calibrated "
             "parameters, contour controller on; the batch's runs differ in Plant.M.x). The "
             "wall time covers building the blocks and the whole loop, not the interpreter's "
             "start or the reference; peak RSS is the process's (about 200 MB of it Python, "
             "numpy, pandas, scipy). A batch keeps only the running metrics of each run: "
             "the memory grows by some 2 kB a run, against 0.8 MB a run for a kept time "
             "series (3,400 steps x 30 columns).")
    return TITLE, df, notes


#: The batch sizes of the scaling section (issue 27 item 4: runs/s within 20 % of each
#: other, RSS at most linear in N); 5,000 is measured once.
SCALING = (100, 1000, 5000)
#: What Dask's nanny sets in its workers' environment (distributed's
#: ``nanny.pre-spawn-environ``): it fixes glibc's mmap threshold at 128 KiB, so every
#: larger temporary is a fresh mmap, faulted in page by page.
NANNY_ENV = {"MALLOC_TRIM_THRESHOLD_": "65536"}
SCALING_CHILD = r"""
import json, resource, sys, time
from orchestration.experiments import EXPERIMENTS, calibrated_parameters
from orchestration.engines.batch import BatchRun, run_batch
n = int(sys.argv[1])
table = next(e for e in EXPERIMENTS if e.name == "circle").reference()
params = calibrated_parameters("parallel")
runs = [BatchRun(True, {**params, "Plant.M.x": 0.3 * (1 + 0.1 * (i % 11) / 10)})
        for i in range(n)]
before = resource.getrusage(resource.RUSAGE_SELF)
start = time.perf_counter()
out = run_batch(table, runs)
wall = time.perf_counter() - start
after = resource.getrusage(resource.RUSAGE_SELF)
assert all(o.complete for o in out)
print(json.dumps({"wall": wall, "steps": len(table), "rss_mb": after.ru_maxrss / 1024,
                  "rss_start_mb": before.ru_maxrss / 1024,
                  "minflt": after.ru_minflt - before.ru_minflt,
                  "sys": after.ru_stime - before.ru_stime,
                  "cpu": after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime}))
"""


def scaling_point(n: int, tree: str | None = None, nanny: bool = True,
                  core: str | None = None) -> dict:
    """One batch of ``n`` runs of the 5-lap circle in a fresh process (the project at
    ``tree`` on ``PYTHONPATH`` if given, e.g. an older commit's files; the nanny's
    environment if ``nanny``; ``CONTOURING_CORE`` = ``core`` if given): wall [s], peak RSS,
    minor faults and system time of the batch alone (and its CPU time: on a shared machine
    runs per CPU second vary less with the load than runs per second)."""
    env = {**os.environ, **(NANNY_ENV if nanny else {})}
    if not nanny:
        env.pop("MALLOC_TRIM_THRESHOLD_", None)
    if core is not None:
        env["CONTOURING_CORE"] = core
    m = _child(SCALING_CHILD, n, tree=tree, env=env)
    return {"N": n, "runs/s": n / m["wall"], "runs / CPU s": n / m["cpu"], "wall [s]": m["wall"],
            "peak RSS [MB]": m["rss_mb"], "RSS above start [MB]": m["rss_mb"] - m["rss_start_mb"],
            "RSS above start / run [kB]": (m["rss_mb"] - m["rss_start_mb"]) * 1024 / n,
            "minor faults / run": m["minflt"] / n, "system time [s]": m["sys"]}


#: The batches of the scaling section: the core (``CONTOURING_CORE=native``) and the numpy
#: batch (the default).
SCALING_CORES = ("native", "auto")


def scaling(tree: str | None = None) -> pd.DataFrame:
    """:func:`scaling_point` at every N of :data:`SCALING` for each batch of
    :data:`SCALING_CORES`, under the nanny's environment (and N = 1,000 without it)."""
    frames = []
    for core in SCALING_CORES:
        rows = [{"batch": "core" if core == "native" else "numpy",
                 "MALLOC_TRIM_THRESHOLD_": "65536", **scaling_point(n, tree, core=core)}
                for n in SCALING]
        rows.append({"batch": "core" if core == "native" else "numpy",
                     "MALLOC_TRIM_THRESHOLD_": "unset",
                     **scaling_point(1000, tree, nanny=False, core=core)})
        df = pd.DataFrame(rows)
        df["runs/s / at N = 1000"] = df["runs/s"] / df["runs/s"].iloc[1]
        df["runs / CPU s / at N = 1000"] = df["runs / CPU s"] / df["runs / CPU s"].iloc[1]
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def scaling_section() -> tuple[str, pd.DataFrame, str]:
    notes = ("The 5-lap circle of Experiment 1 (3393 steps, calibrated parameters, contour "
             "controller on; the runs differ in Plant.M.x), one fresh process per row, the "
             "batch alone timed. MALLOC_TRIM_THRESHOLD_=65536 is what Dask's nanny gives its "
             "workers: glibc then serves every allocation above 128 KiB by a fresh mmap, so "
             "a large temporary per step becomes page faults (minor faults / run, system "
             "time). Peak RSS includes the interpreter and libraries (about 190 MB); "
             "'above start' is the growth during the batch. batch core: CONTOURING_CORE=native "
             "(the blocks and the metrics in C, a chunk of steps per call); numpy: the default "
             "(the blocks' array protocol on numpy, a Python step per step; the metrics in C). "
             "The machine is shared: runs / CPU s is the steadier figure (the wall time follows "
             "the share of a core each row got). Targets (issue 27 "
             "item 4): runs/s at N = 100, 1,000 and 5,000 within 20 % of each other, RSS at "
             "most linear in N.")
    return "Batch scaling in N: runs/s, memory and page faults", scaling(), notes


DESCRIBE_CHILD = r"""
import json, resource, sys
import numpy as np
from orchestration.experiments import EXPERIMENTS
from orchestration.engines.batch import BatchRun, run_batch
from trajectory.table import ReferenceTable
n, steps, distinct = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "distinct"
full = EXPERIMENTS[0].reference()
table = ReferenceTable(full.data.iloc[:steps].reset_index(drop=True), full.metadata)
rng = np.random.default_rng(13)
def draw():
    return {"Plant.M.x": rng.uniform(0.27, 0.33), "Plant.M.y": rng.uniform(0.81, 0.99),
            "Plant.Kt.x": rng.uniform(3.87, 4.73), "Plant.Kt.y": rng.uniform(3.87, 4.73),
            "Plant.Fc.x": rng.uniform(0.38, 1.52), "Plant.Fc.y": rng.uniform(0.38, 1.52)}
one = draw()
runs = [BatchRun(True, draw() if distinct else one) for _ in range(n)]
run_batch(table, runs[:5])  # imports, the core loaded
before = resource.getrusage(resource.RUSAGE_SELF)
out = run_batch(table, runs)
after = resource.getrusage(resource.RUSAGE_SELF)
assert all(o.complete for o in out)
print(json.dumps({"cpu": after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime}))
"""


def description_point(n: int, distinct: bool, tree: str | None = None,
                      steps: int = 50) -> float:
    """CPU seconds of one batch of ``n`` runs of ``steps`` steps of the paper circle on the
    core in a fresh process, each run a distinct stage drawn as the Monte Carlo draws them
    (``distinct``) or all one stage (the project at ``tree`` on ``PYTHONPATH`` if given)."""
    return float(_child(DESCRIBE_CHILD, n, steps, "distinct" if distinct else "one", tree=tree,
                        env={**os.environ, "CONTOURING_CORE": "native"})["cpu"])


def description_cost(tree: str | None = None, n: int = 2000) -> pd.DataFrame:
    """The cost of a run's description (its system, parameter and path checks before the
    batch: :func:`orchestration.engines.run_description.describe`) when every run is a
    distinct stage: the CPU per run of ``n`` distinct runs less that of ``n`` runs of one
    stage, best of 3 each, the same short reference (the steps cost the same in both)."""
    rows = []
    for distinct in (True, False):
        cpu = min(description_point(n, distinct, tree) for _ in range(3))
        rows.append({"runs": "distinct stages" if distinct else "one stage", "N": n,
                     "cpu [ms/run]": cpu / n * 1e3})
    df = pd.DataFrame(rows)
    df["description [ms/run]"] = df["cpu [ms/run]"] - df["cpu [ms/run]"].iloc[1]
    return df


def description_section() -> tuple[str, pd.DataFrame, str]:
    notes = ("run_batch of 2,000 runs of the paper circle's first 50 steps on the core, each "
             "run a distinct stage (M, Kt, Fc per axis drawn as examples/sweeps/montecarlo.toml "
             "draws them) or all one stage; CPU of the batch alone in a fresh process, best of "
             "3. The difference is what a distinct run's description costs (its system built, "
             "its parameters checked, its path checked: each set of values once), the figure "
             "that bounds a 10,000-run study before any step.")
    return "Batch: the cost of a distinct run's description", description_cost(), notes


def _best_wall(args: list[str], repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(args, capture_output=True, check=True)
        best = min(best, time.perf_counter() - start)
    return best


def startup_and_writing() -> tuple[str, pd.DataFrame, str]:
    from orchestration.cli import COMMANDS
    from orchestration.run import run
    from trajectory.circle import paper_circle

    rows = []
    for args in (["--help"], *([name, "--help"] for name in COMMANDS)):
        wall = _best_wall([str(BIN / "contouring"), *args])
        rows.append({"what": f"contouring {' '.join(args)}", "rows": float("nan"),
                     "time [s]": wall, "rows/s": float("nan")})
    res = run(paper_circle(radius=1.5e-3), backend="direct")
    while len(res.df) < 10000:
        res.df = pd.concat([res.df, res.df], ignore_index=True)
    res.df = res.df.iloc[:10000]
    n = len(res.df)
    with tempfile.TemporaryDirectory() as tmp:
        for label, write in (("results CSV (pyarrow, exact)", lambda: res.to_csv(Path(tmp) / "r.csv")),
                             ("results Parquet", lambda: res.to_parquet(Path(tmp) / "r.parquet")),
                             ("pandas DataFrame.to_csv (before)",
                              lambda: res.df.to_csv(Path(tmp) / "p.csv", index=False))):
            best = float("inf")
            for _ in range(3):
                start = time.perf_counter()
                write()
                best = min(best, time.perf_counter() - start)
            rows.append({"what": label, "rows": n, "time [s]": best, "rows/s": n / best})
    notes = ("Targets: every `--help` under 0.3 s (a sub-command is imported when it runs or "
             "its help is asked for, and imports the work it does -- numpy, pandas, fmpy, the "
             "run -- only when it runs); at least 200,000 rows/s for the results table. The "
             "CSV writer prints each double as its shortest round-trip decimal: read back with "
             "`Results.read_csv` it gives the same bits (tests/orchestration/test_result_files.py).")
    return "Start-up and result writing", pd.DataFrame(rows), notes


LOOP = re.compile(r"([\d.]+) s simulated in ([\d.]+) s wall")


def _contouring_run(reference: Path, backend: str, out: Path) -> tuple[float, float, float]:
    """(wall time from outside [s], simulated time [s], master loop wall time [s])."""
    start = time.perf_counter()
    done = subprocess.run([str(BIN / "contouring"), "run", "--reference", str(reference),
                           "--backend", backend, "--quiet", "--out", str(out)],
                          capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    sim, loop = (float(g) for g in LOOP.search(done.stdout).groups())
    return wall, sim, loop


def end_to_end() -> tuple[str, pd.DataFrame, str]:
    from trajectory.circle import paper_circle

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        short = paper_circle(radius=150e-6).to_csv(Path(tmp) / "short.csv")  # 0.08 s
        long = paper_circle(radius=6e-3).to_csv(Path(tmp) / "long.csv")  # 2.5 s
        for backend in ("direct", "fmi"):
            _contouring_run(short, backend, Path(tmp) / "warm-out.csv")  # FMUs built, caches warm
            best = {}
            for name, ref in (("short", short), ("long", long)):
                best[name] = min((_contouring_run(ref, backend, Path(tmp) / f"{name}-out.csv")
                                  for _ in range(3)), key=lambda r: r[0])
            (w0, s0, l0), (w1, s1, l1) = best["short"], best["long"]
            rows.append({"backend": backend, "short run [s]": w0, "long run [s]": w1,
                         "simulated difference [s]": s1 - s0,
                         "end to end RTF": (s1 - s0) / (w1 - w0),
                         "master loop RTF": (s1 - s0) / (l1 - l0),
                         "end to end / loop": (w1 - w0) / (l1 - l0)})
    notes = ("Real-time factor = simulated time / wall time of the difference between a long "
             "and a short `contouring run --out run.csv` (best of 3 each), so the fixed "
             "start-up (interpreter, imports, FMU instantiation) cancels and what is left is "
             "the cost per second of motion: the loop, reading the reference, the contour "
             "error and writing the CSV. Target: end to end within 1.5x of the master loop "
             "for the direct backend (`end to end / loop` <= 1.5).")
    return "`contouring run` end to end: real-time factor", pd.DataFrame(rows), notes


#: Steps fed to the metrics alone (a part of the 5-lap circle, generated before timing).
METRIC_STEPS = 400


def metrics_scaling() -> tuple[str, pd.DataFrame, str]:
    """The running metrics alone (:class:`~orchestration.engines.batch_metrics.BatchMetrics`)
    at every N of :data:`SCALING`, the C accumulation and the numpy one: CPU per run-step."""
    from orchestration.engines import batch_metrics
    from orchestration.experiments import EXPERIMENTS

    table = EXPERIMENTS[0].reference()
    px, py = table.data["q_ref.x"].to_numpy(), table.data["q_ref.y"].to_numpy()
    rows = []
    for n in SCALING:
        rng = np.random.default_rng(1)
        k = np.arange(METRIC_STEPS)[:, None]
        x = px[k] + rng.normal(0.0, 1e-6, (METRIC_STEPS, n))
        y = py[k] + rng.normal(0.0, 1e-6, (METRIC_STEPS, n))
        e = rng.normal(0.0, 1e-6, (METRIC_STEPS, n))
        current = rng.normal(0.0, 1.0, (METRIC_STEPS, n))
        alive = np.ones(n, bool)
        for kind in ("C", "numpy"):
            core = batch_metrics.metrics_core if kind == "C" else (lambda: None)
            saved, batch_metrics.metrics_core = batch_metrics.metrics_core, core
            try:
                m = batch_metrics.BatchMetrics([table], np.zeros(n, int), np.full((2, n), 3.0))
            finally:
                batch_metrics.metrics_core = saved
            c, t = time.process_time(), time.perf_counter()
            for j in range(METRIC_STEPS):
                m.add(alive, e[j], e[j], (x[j], y[j]), (current[j], current[j]), j)
            m.flush()
            cpu, wall = time.process_time() - c, time.perf_counter() - t
            rows.append({"accumulation": kind, "N": n, "steps": METRIC_STEPS,
                         "cpu [us/run-step]": cpu / (n * METRIC_STEPS) * 1e6,
                         "wall [us/run-step]": wall / (n * METRIC_STEPS) * 1e6})
    df = pd.DataFrame(rows)
    at = {kind: df[(df["accumulation"] == kind) & (df["N"] == 1000)]["cpu [us/run-step]"].iloc[0]
          for kind in ("C", "numpy")}
    df["cpu / at N = 1000"] = [r["cpu [us/run-step]"] / at[r["accumulation"]] for _, r in df.iterrows()]
    notes = (f"The running metrics alone, fed {METRIC_STEPS} steps of points near the paper "
             "circle (generated before the clock starts) through BatchMetrics.add, as the numpy "
             "batch feeds them: C (the default whenever the core is built) and numpy "
             "(CONTOURING_CORE=python). Target (issue 27 item 4): the metrics' cost per run flat "
             "in N.")
    return "Batch metrics alone: cost per run-step against N", df, notes


def run() -> list[tuple[str, pd.DataFrame, str]]:
    return [throughput(), startup_and_writing(), end_to_end(), scaling_section(),
            metrics_scaling(), description_section()]
