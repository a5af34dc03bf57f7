"""The scalar step against the code before the shared array blocks (issue 17, item 8).

Commit ``ac991b5`` is the last one whose blocks were written for floats only; since then
the block equations are one source for floats and numpy arrays
(:mod:`components.arrays`).  This benchmark runs that commit's code and the working
tree's in one run of the script, on the same machine: ``git archive ac991b5`` into a
temporary folder, then, round after round, one interpreter per version with
``PYTHONPATH`` at its tree (the same venv: the old code needs nothing the venv lacks),
the two versions alternating so a burst of load from other work hits both alike.  Each
interpreter times the master loop (the loop only, not the imports, the reference or the
result table; its CPU time and its wall time, see :data:`WORKER`) of the paper's loop
with the calibrated plant on the circle of Experiment 1, 16 laps, with the direct and
the FMI 2.0 backend (each version with its own FMUs, built into its tree); the best of
all its runs counts.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

TITLE = "Scalar step: the blocks before the array code (ac991b5) and now"
#: The last commit before the block equations moved onto the array namespace.
BASELINE = "ac991b5"
ROOT = Path(__file__).resolve().parents[1]
BACKENDS = ("direct", "fmi")
#: Interpreters per version (alternating), and timed runs per backend in each.
ROUNDS = 6
REPEAT = 3
#: Target: each backend's loop within this factor of the baseline's.
TARGET = 1.10

#: What one interpreter runs: the loop of each backend ``REPEAT`` times after a warm-up run
#: (which builds the FMUs when missing), printing the best of each as JSON: the master
#: loop's CPU time (the master's clock read as ``time.process_time``, so the region timed
#: is the loop's in both versions and a slice of time the process waits for a core on the
#: shared machine is not counted) and its wall time (``wall_time_s`` of the same runs
#: would be the CPU time now: the wall is taken around the master's ``simulate``).
#: The editable install's import hook would serve modules the old tree lacks from the
#: working tree, so it is removed, and every project module loaded is checked to come
#: from the tree under test.
WORKER = """
import json, sys, time, types
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f)]
tree, backends, repeat = sys.argv[1], sys.argv[2].split(","), int(sys.argv[3])
from orchestration import run as run_api
from orchestration.experiments import EXPERIMENTS, calibrated_parameters
master = sys.modules[run_api.simulate.__module__]
master.time = types.SimpleNamespace(perf_counter=time.process_time)
simulate, walls = run_api.simulate, []
def timed(*args, **kwargs):
    start = time.perf_counter()
    try:
        return simulate(*args, **kwargs)
    finally:
        walls.append(time.perf_counter() - start)
run_api.simulate = timed
table = EXPERIMENTS[0].reference(laps=16)
params = calibrated_parameters()
out = {}
for backend in backends:
    cpus, walls[:] = [], []
    for _ in range(repeat + 1):
        res = run_api.run(table, backend=backend, parameters=params)
        if not res.complete:
            raise SystemExit(f"{backend}: {res.error}")
        cpus.append(res.attrs["wall_time_s"])
    out[backend] = {"cpu_s": min(cpus[1:]), "wall_s": min(walls[1:]), "steps": len(res.df)}
foreign = sorted(m.__file__ for name, m in list(sys.modules.items())
                 if name.partition(".")[0] in ("components", "orchestration", "trajectory", "fmus")
                 and getattr(m, "__file__", None) and not m.__file__.startswith(tree))
if foreign:
    raise SystemExit(f"modules from outside {tree}: {foreign}")
print(json.dumps(out))
"""


def measure(tree: Path, repeat: int = REPEAT) -> dict[str, dict[str, float]]:
    """Best loop wall time and steps of each backend, in a fresh interpreter on ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", WORKER, str(tree), ",".join(BACKENDS), str(repeat)],
                          cwd=tree, env=env, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"the loop on {tree} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.splitlines()[-1])


def baseline_tree(folder: Path, commit: str = BASELINE) -> Path:
    """The files of ``commit`` in ``folder`` (``git archive``)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def run():
    with tempfile.TemporaryDirectory(prefix="bench-scalar-") as tmp:
        trees = {BASELINE: baseline_tree(Path(tmp)), "now": ROOT}
        best: dict[str, dict[str, float]] = {}
        for k in range(ROUNDS):
            for version in (trees if k % 2 == 0 else reversed(trees)):
                for backend, row in measure(trees[version]).items():
                    key = f"{version}/{backend}"
                    if key not in best:
                        best[key] = row
                    else:  # the best of each clock, each from its own least disturbed run
                        best[key] = {m: min(best[key][m], row[m]) for m in row}
    rows = []
    for backend in BACKENDS:
        old, new = best[f"{BASELINE}/{backend}"], best[f"now/{backend}"]
        per_step = {v: {m: r[m] / r["steps"] * 1e6 for m in ("cpu_s", "wall_s")}
                    for v, r in ((BASELINE, old), ("now", new))}
        rows.append({
            "backend": backend, "steps": new["steps"],
            f"{BASELINE} CPU [us/step]": per_step[BASELINE]["cpu_s"],
            "now CPU [us/step]": per_step["now"]["cpu_s"],
            f"CPU now / {BASELINE}": per_step["now"]["cpu_s"] / per_step[BASELINE]["cpu_s"],
            f"{BASELINE} wall [us/step]": per_step[BASELINE]["wall_s"],
            "now wall [us/step]": per_step["now"]["wall_s"],
            f"wall now / {BASELINE}": per_step["now"]["wall_s"] / per_step[BASELINE]["wall_s"],
        })
    notes = (f"Master loop of the paper's loop (calibrated plant, contour controller on) on the "
             f"circle of Experiment 1, 16 laps, Gauss-Seidel; best of {ROUNDS} interpreters x "
             f"{REPEAT} runs per version, the versions alternating; {BASELINE}'s code from "
             f"`git archive`, the same venv.  CPU: the process's CPU time in the master's "
             f"loop (set-up of the slaves included, as the master times it); wall: the "
             f"master's `simulate`.  On a machine shared with other work the CPU time is the "
             f"steadier measure of the step's cost.  Target: now / {BASELINE} <= {TARGET} "
             f"for both backends.")
    return TITLE, pd.DataFrame(rows), notes
