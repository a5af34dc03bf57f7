"""Real-time factor at 10 kHz of every engine, and the cost of one FMI call.

The paper's loop (Fig. 4, calibrated plant with friction and measurement) on the circle of
Experiment 1, 16 laps (about 1 s of motion): the project's master with the FMU backend in
both execution orders and with the direct backend, and, on the same FMUs exported as one
SSP, the master over the SSP, libcosim, fmpy's ``simulate_ssp`` and fmpy's container FMU.
Wall times are the best of ``REPEAT`` runs (the machine is shared: the best run is the
least disturbed); what matters is the ratio within one run of this script.
"""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from orchestration import run as run_api
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.experiments import EXPERIMENTS, calibrated_parameters
from orchestration.run import DEFAULT_FMU_DIR, ensure_fmus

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


#: (backend, order) of the master rows.
MASTER_CASES = (("fmi", "gauss-seidel"), ("fmi", "jacobi"), ("direct", "gauss-seidel"))


def master_rows(fmu_dir: Path, cases=MASTER_CASES, fmu_dirs: dict[str, Path] | None = None,
                repeat: int = REPEAT) -> list[dict]:
    """One row per (backend, order) of ``cases``, the best of ``repeat`` runs; ``fmu_dirs``
    maps a backend to its FMUs (default: ``fmu_dir`` for every backend)."""
    table = EXPERIMENTS[0].reference(laps=16)
    params = calibrated_parameters()
    rows = []
    for backend, order in cases:
        where = (fmu_dirs or {}).get(backend, fmu_dir)
        res = _best(lambda b=backend, o=order, d=where: run_api.run(table, backend=b, order=o,
                                                                    parameters=params, fmu_dir=d),
                    repeat)
        sim, wall = res.attrs["simulated_time_s"], res.attrs["wall_time_s"]
        rows.append({"engine": f"project master, {backend} backend", "order": order,
                     "steps": len(res.df), "simulated_s": sim, "wall_s": wall,
                     "real_time_factor": sim / wall, "us_per_step": wall / len(res.df) * 1e6})
    return rows


def call_rows(fmu_dir: Path, n: int = 20000, backend=fmu_factory) -> list[dict]:
    """Microseconds per set_inputs / do_step / get_outputs of each FMU through FMUSlave
    (or the slave of another ``backend`` factory)."""
    factory = backend(fmu_dir)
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


def _timed(fn, repeat: int = REPEAT) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def engine_rows(tmp: Path) -> list[dict]:
    """The same SSP in the project's master, libcosim, simulate_ssp and a container FMU."""
    from fmpy import simulate_fmu
    from fmpy.ssp.simulation import simulate_ssp

    from orchestration.engines.container import export_container
    from orchestration.interop.ssp_read import read_ssp
    from orchestration.interop.ssp_run import run_ssp, simulate_ssp_parameters
    from orchestration.interop.ssp_write import export_ssp

    table = EXPERIMENTS[0].reference(laps=16)
    params = calibrated_parameters()
    ssp = export_ssp(table, tmp / "system.ssp", parameters=params)
    container = export_container(table, tmp / "loop.fmu", parameters=params)
    contents = read_ssp(ssp, tmp / "unpacked")
    experiment, bindings = contents.times, simulate_ssp_parameters(contents)
    sim = len(table) * 1e-4
    cases = {
        ("project master over the SSP", "gauss-seidel"):
            lambda: run_ssp(ssp, engine="master", order="gauss-seidel"),
        ("project master over the SSP", "jacobi"): lambda: run_ssp(ssp, order="jacobi"),
        ("libcosim (libcosimpy)", "jacobi"): lambda: run_ssp(ssp, engine="libcosim"),
        ("fmpy simulate_ssp", "jacobi"):
            lambda: simulate_ssp(str(ssp), stop_time=experiment.stop_time,
                                 step_size=experiment.step_size, parameter_set=bindings),
        ("fmpy container FMU (simulate_fmu)", "jacobi"):
            lambda: simulate_fmu(str(container), stop_time=experiment.stop_time,
                                 output_interval=experiment.step_size),
    }
    rows = []
    for (engine, order), fn in cases.items():
        wall = _timed(fn)
        rows.append({"engine": engine, "order": order, "steps": len(table), "simulated_s": sim,
                     "wall_s": wall, "real_time_factor": sim / wall,
                     "us_per_step": wall / len(table) * 1e6})
    return rows


def run() -> list[tuple[str, pd.DataFrame, str]]:
    """Benchmark sections for ``python -m benchmarks``."""
    import tempfile

    fmu_dir = ensure_fmus(DEFAULT_FMU_DIR)
    master = pd.DataFrame(master_rows(fmu_dir))
    direct = master.loc[master["engine"].str.contains("direct"), "wall_s"].iloc[0]
    master["wall_vs_direct"] = master["wall_s"] / direct
    with tempfile.TemporaryDirectory(prefix="bench-engines-") as tmp:
        engines = pd.DataFrame(engine_rows(Path(tmp)))
    ours = engines["wall_s"].iloc[1]  # the master in Jacobi, like the other engines
    engines["wall_vs_master_jacobi"] = engines["wall_s"] / ours
    calls = pd.DataFrame(call_rows(fmu_dir))
    notes = ("Targets: FMU backend >= 1x real time, direct backend >= 5x. One batched "
             "fmi2SetReal and one fmi2GetReal per FMU per step, ctypes buffers allocated once.")
    engine_notes = ("Same FMUs, same SSP (four FMUs: the TrajectoryReference FMU plays the "
                    "table). Wall time includes loading and instantiating the FMUs. Target: "
                    "the project's master at least 4x faster than libcosim "
                    "(wall_vs_master_jacobi of libcosim >= 4).")
    return [(TITLE, master, notes),
            ("Engines on the same SSP at 10 kHz", engines, engine_notes),
            ("Cost of one FMI call through the master (FMUSlave)", calls,
             "Each call crosses ctypes into pythonfmu's C wrapper and back into the "
             "FMU's Python code; microseconds per call, mean of 20000.")]


if __name__ == "__main__":
    for title, df, notes in run():
        print(f"\n{title}\n{df.to_string(index=False, float_format=lambda v: f'{v:.4g}')}\n{notes}")
