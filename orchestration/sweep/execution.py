"""The client side of a sweep: :func:`run_sweep`, over its two concerns.

:func:`run_sweep` checks the FMUs once, submits the points of a
:class:`~orchestration.sweep.model.Sweep` to a Dask cluster (:mod:`orchestration.sweep.cluster`)
and records each run as it finishes in the results file
(:mod:`orchestration.sweep.results_file`: ``results.partial.csv``, ``results.csv`` in point
order once all are recorded, resume).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from fmus.build import stale_fmus
from orchestration.engines.fmu_check import check_fmu_dir
from orchestration.engines.slaves import SlaveError
from orchestration.results import Results, output_path
from orchestration.run import DEFAULT_FMU_DIRS, FMI_BACKENDS, ensure_fmus
from orchestration.sweep.cluster import dask_client, submit_and_collect
from orchestration.sweep.model import Point, Sweep
from orchestration.sweep.reporting import TABLE_FILE, plot_path
from orchestration.sweep.results_file import (
    DESCRIPTION_FILE,
    PARTIAL_RESULTS_FILE,
    RESULTS_FILE,
    RowWriter,
    finalize,
    recorded_runs,
    write_description,
)
from orchestration.sweep.schema import SweepError
from orchestration.system import PAPER_COMPONENTS
from trajectory.table import sidecar_path

#: The files a sweep writes in its folder under fixed names (the plots are named by axis).
OUTPUT_FILES = (RESULTS_FILE, PARTIAL_RESULTS_FILE, DESCRIPTION_FILE, TABLE_FILE)


def sweep_outputs(sweep: Sweep, out_dir: str | Path) -> list[Path]:
    """The files ``sweep`` writes under fixed names in ``out_dir``: :data:`OUTPUT_FILES` and
    one figure per axis (for the output checks; ``runs/`` holds only the sweep's own)."""
    return [Path(out_dir) / name for name in OUTPUT_FILES] + [plot_path(out_dir, a) for a in sweep.axes]


def sweep_inputs(sweep: Sweep) -> list[Path]:
    """The files ``sweep`` reads: each base's image, or its reference table and sidecar
    (for the output checks, :func:`components.common.atomic.check_outputs`)."""
    files: list[Path] = [sweep.source] if sweep.source else []
    for b in sweep.bases:
        files += [b.image] if b.image else [b.reference, sidecar_path(b.reference)]
    return files


def _fmus_for(sweep: Sweep, fmu_dir: str | Path | None) -> Path:
    """The FMUs to run: the project's own in the FMU cache (:func:`fmus.cache_dir`; built
    if stale), or the user's ``fmu_dir``, checked (stale, or disagreeing with itself:
    :func:`orchestration.engines.fmu_check.check_fmu_dir`) and never rebuilt (it may hold
    FMUs of their own making)."""
    version = FMI_BACKENDS[sweep.backend]
    if fmu_dir is None:
        return ensure_fmus(DEFAULT_FMU_DIRS[version].resolve(), version)
    path = Path(fmu_dir).resolve()
    kinds = set(PAPER_COMPONENTS.values()) | {c for c in sweep.contours if c is not None}
    stale = [name for name in stale_fmus(path, fmi_version=version) if name in kinds]
    if stale:
        raise SweepError(f"fmu_dir {fmu_dir}: {', '.join(f'{n}.fmu' for n in stale)} missing, built "
                         "from another version of the project or with start values other than "
                         "the defaults (tuned FMUs: a sweep sets the values it records); rebuild "
                         "them into that folder (contouring fmus build) or leave out fmu_dir",
                         parameters=("fmu_dir",))
    try:
        check_fmu_dir(path, kinds)
    except SlaveError as exc:
        raise SweepError(f"fmu_dir {fmu_dir}: {exc}", parameters=("fmu_dir",)) from exc
    return path


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    fmu_dir: str | Path | None = None,
    progress: bool = True,
    client: Any = None,
    on_row: Callable[[Mapping[str, Any]], None] | None = None,
    sync_rows: bool = False,
) -> pd.DataFrame:
    """Run every point of ``sweep`` on Dask and return the results table.

    Parameters
    ----------
    sweep : Sweep
        From :func:`load_sweep`.
    out_dir : path
        Gets ``results.partial.csv`` (one row per run, appended as each run finishes;
        ``results.csv`` once all are recorded),
        ``sweep.json`` (the axes, units and points), ``runs/<run_id>.csv`` with
        ``timeseries = true``, and, from :func:`report`, the plots.
    scheduler : str, optional
        Address of a running Dask scheduler; default: a LocalCluster on this machine.
    workers : int, optional
        Worker processes of the LocalCluster (default: number of CPUs).
    resume : bool
        Keep the runs already in ``results.csv`` (status ok or incomplete) and run the
        rest; without it an existing ``results.csv`` is refused.
    fmu_dir : path, optional
        Built FMUs, checked and never rebuilt: a missing or stale FMU is refused. Default
        the project's own in the FMU cache (:func:`fmus.cache_dir`), built there once if
        stale before any task starts. With ``scheduler`` the workers must see this path.
    client : dask.distributed.Client, optional
        Use this client instead of making one (``scheduler`` and ``workers`` ignored).
    on_row : callable, optional
        Called with each row as it is written.
    sync_rows : bool
        Force each row to the disk as it is written (:class:`RowWriter`'s ``sync``), so
        that not even a power cut loses a recorded run; by default each row is flushed (a
        killed client loses none) and the file synced once, at the end.

    Returns
    -------
    pandas.DataFrame
        One row per point of the sweep, in point order.
    """
    out = Path(out_dir)
    latest, done = recorded_runs(sweep, out, resume)
    pending = [p for p in sweep.points if p.run_id not in done]
    # FMI 2.0 or 3.0: the FMUs are built (or checked) once, before the workers start
    fmu_path = _fmus_for(sweep, fmu_dir) if sweep.backend in FMI_BACKENDS and pending else None
    with contextlib.ExitStack() as stack:
        # connect first: a scheduler that cannot be reached leaves the folder untouched
        dc = None
        if pending:
            dc = client if client is not None else stack.enter_context(dask_client(scheduler, workers))
        out.mkdir(parents=True, exist_ok=True)
        write_description(sweep, out)
        writer = RowWriter(out / PARTIAL_RESULTS_FILE, sweep.columns, list(latest.values()),
                           sync=sync_rows)
        stack.callback(writer.close)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(sweep.points), initial=len(done), unit="run",
                       desc=f"sweep {sweep.name}", dynamic_ncols=True)
            stack.callback(bar.close)
        if pending:
            submit_and_collect(dc, sweep, pending, fmu_path,
                               _recorder(out, writer, bar, on_row))
    return finalize(sweep, out)


def _recorder(out: Path, writer: RowWriter, bar: Any,
              on_row: Callable[[Mapping[str, Any]], None] | None
              ) -> Callable[[Point, dict[str, Any], pd.DataFrame | None], None]:
    """What is done with each finished run: its time series to ``runs/`` (a run cut short
    as ``runs/<id>.partial.csv``), its row to the results file, ``on_row``, the bar."""
    failed = 0

    def record(point: Point, row: dict[str, Any], df: pd.DataFrame | None) -> None:
        nonlocal failed
        if df is not None:
            series = out / "runs" / f"{point.run_id}.csv"
            Results(df).to_csv(output_path(series, row["status"] == "ok"))
        writer.write(row)
        if on_row is not None:
            on_row(row)
        if row["status"] != "ok":
            failed += 1
        if bar is not None:
            bar.update(1)
            if failed:
                bar.set_postfix(failed=failed)

    return record
