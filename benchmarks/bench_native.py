"""Native FMUs beside pythonfmu FMUs, in one run: the cost of a step in a C host, and the
paper loop through the fmpy master.

1. A C host with no Python (``native_host.c``: dlopen, instantiate, then per step one
   ``fmi2SetReal`` of the inputs, ``fmi2DoStep``, one ``fmi2GetReal`` of the outputs) on each
   native FMU (FMI 2.0) and on the pythonfmu FMU of the same block, which loads in such a
   host only with libpython preloaded (``LD_PRELOAD``).  Target: < 1 us per block per step.
2. The paper's loop (calibrated plant, the circle of Experiment 1, 16 laps, the reference
   fed by the master) through the project's fmpy master on native FMUs and on pythonfmu
   FMUs, FMI 2.0 and 3.0, rounds interleaved, the best of each case; the two runs' results
   compared bit for bit.  Target: native >= 3x faster, the same numbers.
"""

from __future__ import annotations

import os
import sysconfig
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.native_host import LAW_SOURCE, compile_host, law_ns, run_host
from fmus.native.build import native_blocks
from orchestration import run as run_api
from orchestration.experiments import EXPERIMENTS, calibrated_parameters
from orchestration.run import DEFAULT_FMU_DIRS, build_paper_fmus, ensure_fmus

#: Steps of the C host per measurement (native; the pythonfmu FMUs run fewer).
NATIVE_STEPS = 200_000
PYTHON_STEPS = 2_000
#: Rounds: the best of each case counts (a shared machine: the least disturbed run).
ROUNDS = 3


def _libpython() -> str:
    return os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY"))


def host_table(native_dir: Path, python_dir: Path, work: Path) -> pd.DataFrame:
    """ns per set + doStep + get of each block's native FMU and us of its pythonfmu FMU."""
    host = compile_host(work / "host")
    law = compile_host(work / "law", LAW_SOURCE)
    env = {**os.environ, "LD_PRELOAD": _libpython()}
    rows = []
    for name in native_blocks():
        native = alone = native_cpu = alone_cpu = float("inf")
        for k in range(ROUNDS):  # the host and the law alone, alternately
            run = run_host(host, native_dir / f"{name}.fmu", work / f"n{k}", NATIVE_STEPS)
            native, native_cpu = min(native, run.ns), min(native_cpu, run.cpu_ns)
            wall, cpu = law_ns(law, run.library, NATIVE_STEPS)
            alone, alone_cpu = min(alone, wall), min(alone_cpu, cpu)
        python = min(run_host(host, python_dir / f"{name}.fmu", work / f"p{k}", PYTHON_STEPS,
                              env=env).ns for k in range(2))
        rows.append({"fmu": name, "native_us_per_step": native / 1e3,
                     "native_cpu_us_per_step": native_cpu / 1e3, "law_alone_us": alone / 1e3,
                     "law_alone_cpu_us": alone_cpu / 1e3,
                     "pythonfmu_us_per_step": python / 1e3, "pythonfmu_over_native": python / native,
                     "target_met": native_cpu / 1e3 < 1.0})
    return pd.DataFrame(rows)


def loop_table(native_dirs: dict[int, Path], python_dirs: dict[int, Path]) -> pd.DataFrame:
    """us per step of the paper loop through the master, native and pythonfmu FMUs."""
    table = EXPERIMENTS[0].reference(laps=16)
    params = calibrated_parameters()
    cases = [(v, kind, d) for v in (2, 3) for kind, d in (("native", native_dirs[v]),
                                                           ("pythonfmu", python_dirs[v]))]
    best: dict[tuple[int, str], object] = {}
    for _ in range(ROUNDS):
        for version, kind, fmu_dir in cases:
            res = run_api.run(table, backend="fmi" if version == 2 else "fmi3", parameters=params,
                              fmu_dir=fmu_dir)
            key = (version, kind)
            if key not in best or res.attrs["wall_time_s"] < best[key].attrs["wall_time_s"]:
                best[key] = res
    rows = []
    for version in (2, 3):
        native, python = best[(version, "native")], best[(version, "pythonfmu")]
        same = native.df.columns.equals(python.df.columns) and np.array_equal(
            native.df.to_numpy(), python.df.to_numpy())
        for kind, res in (("native", native), ("pythonfmu", python)):
            wall, sim = res.attrs["wall_time_s"], res.attrs["simulated_time_s"]
            rows.append({"fmi_version": f"{version}.0", "fmus": kind, "steps": len(res.df),
                         "wall_s": wall, "real_time_factor": sim / wall,
                         "us_per_step": wall / len(res.df) * 1e6,
                         "speedup_vs_pythonfmu": python.attrs["wall_time_s"] / wall,
                         "same_numbers": same})
    return pd.DataFrame(rows)


def run() -> list[tuple[str, pd.DataFrame, str]]:
    """Benchmark sections for ``python -m benchmarks``."""
    with tempfile.TemporaryDirectory(prefix="bench-native-") as tmp:
        work = Path(tmp)
        native_dirs = {v: work / f"native{v}" for v in (2, 3)}
        for version, out in native_dirs.items():
            build_paper_fmus(out, fmi_version=version, native=True)
        python_dirs = {v: ensure_fmus(DEFAULT_FMU_DIRS[v], v) for v in (2, 3)}
        hosts = host_table(native_dirs[2], python_dirs[2], work)
        loop = loop_table(native_dirs, python_dirs)
    return [
        ("Native FMU step in a C host: set + doStep + get", hosts,
         f"A C host with no Python (benchmarks/native_host.c), FMI 2.0, best of {ROUNDS} runs of "
         f"{NATIVE_STEPS} steps (pythonfmu: best of 2 of {PYTHON_STEPS}, libpython preloaded, "
         "which it needs to load at all). Per step: one fmi2SetReal of all inputs, fmi2DoStep, "
         "one fmi2GetReal of all outputs. law_alone_us: the block's BlockInfo.step alone in the same "
         "binary (benchmarks/native_law.c; 0 for the table blocks, the player and "
         "RepetitiveControl, which have none): the rest is the FMI "
         "layer and the calls. *_cpu_*: the host process's CPU time per step (CLOCK_PROCESS_CPUTIME_ID), "
         "what the step costs when the shared machine's other work takes the cores from it; "
         "target_met reads it. Target: < 1 us per block per step (issue 27's blocks). "
         "RepetitiveControl (issue 28) is the costliest: each step computes one correction per "
         "axis, a binomial FIR of 2 x 46 + 1 taps over the previous lap read at fractional "
         "indices (two interpolations a tap), in Python's order for its bits: about 190 "
         "interpolated reads and multiply-adds a step, some 4 ns each once the taps' range "
         "tests are skipped where the whole FIR lies within the samples known."),
        ("Paper loop through the fmpy master: native FMUs vs pythonfmu FMUs", loop,
         f"The loop of bench_master (calibrated plant, Experiment 1's circle, 16 laps), best of "
         f"{ROUNDS} interleaved rounds per case. speedup_vs_pythonfmu: the pythonfmu run's wall "
         "time over this one's, same FMI version; same_numbers: the two results equal bit for "
         "bit. Target: native >= 3x faster. fmpy's ctypes calls (three per FMU per step) are "
         "most of what remains."),
    ]


if __name__ == "__main__":
    for title, df, notes in run():
        print(f"\n{title}\n{df.to_string(index=False, float_format=lambda v: f'{v:.4g}')}\n{notes}")
