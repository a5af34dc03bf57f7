"""The client side of a sweep: the cluster, submission, ``results.csv`` and resume.

:func:`run_sweep` submits the points of a :class:`~orchestration.sweep.model.Sweep` to a
Dask cluster, appends one row per run to ``results.partial.csv`` as each finishes, and
:func:`finalize` leaves the file in point order; :func:`read_results` reads it back.
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import math
import os
import threading
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from components.common.atomic import atomic_output
from fmus.build import stale_fmus
from orchestration.engines import interrupts
from orchestration.engines.fmu_check import check_fmu_dir
from orchestration.engines.slaves import SlaveError
from orchestration.results import Results, output_path, partial_path
from orchestration.run import DEFAULT_FMU_DIRS, FMI_BACKENDS, ensure_fmus
from orchestration.sweep.model import METRICS, REFERENCE_COLUMNS, Point, Sweep
from orchestration.sweep.reporting import TABLE_FILE, plot_path
from orchestration.sweep.schema import SweepError
from orchestration.sweep.worker import finish_row, make_reference, run_point, run_points, start_row
from orchestration.system import PAPER_COMPONENTS
from trajectory.table import ROUND_TRIP, sidecar_path

#: Statuses ``resume`` treats as done: the simulation itself decided them.
DONE_STATUSES = ("ok", "incomplete")
RESULTS_FILE = "results.csv"
#: Where the rows go while the sweep runs: renamed to :data:`RESULTS_FILE` once every run
#: is recorded, so an interrupted sweep is visibly partial (and ``--resume`` continues it).
PARTIAL_RESULTS_FILE = partial_path(RESULTS_FILE).name
#: The sweep's description beside its results, with its :attr:`Sweep.fingerprint`.
DESCRIPTION_FILE = "sweep.json"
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


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``dask.distributed.Client``: to ``scheduler``, or to a new LocalCluster.

    The LocalCluster has ``workers`` worker processes (default: the number of CPUs), one
    thread each (a run is pure Python and holds the GIL), no dashboard; it is closed on
    exit.
    """
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise SweepError(f"scheduler {scheduler!r}: cannot connect to a Dask scheduler there "
                             f"(an address such as tcp://host:8786): {exc}",
                             parameters=("scheduler",)) from exc
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    with _ctrl_c_deferred():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL,
                               preload=[_WORKER_IGNORES_CTRL_C],
                               # its HTTP routes (health, metrics) on a free local port, not
                               # 8787 with a warning when another cluster has it
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


#: Preload script of the LocalCluster's workers (Dask runs ``dask_setup`` in each as it
#: starts): a terminal's Ctrl-C reaches the whole process group and is the client's to
#: handle (it stops the sweep and closes the cluster); a worker would only print a traceback.
_WORKER_IGNORES_CTRL_C = """
import signal


def dask_setup(worker):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
"""


@contextlib.contextmanager
def _ctrl_c_deferred() -> Iterator[None]:
    """Hold a Ctrl-C or SIGTERM until the block ends, then raise it (in place of whatever the block
    raised: a worker that got the Ctrl-C as it started fails the LocalCluster's start, and a
    LocalCluster interrupted while it starts cannot close cleanly). Only in the main thread;
    elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with interrupts.deferred() as caught:
        try:
            yield
        except Exception:
            if not caught():
                raise
    if caught():
        raise KeyboardInterrupt(interrupts.message(caught()))


def read_rows(path: Path, columns: Sequence[str]) -> list[dict[str, str]]:
    """The complete rows of a ``results.csv`` (a line cut short by a kill is dropped).

    Raises
    ------
    SweepError
        If the file was written by a sweep with other columns.
    """
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            return []
        if header != list(columns):
            raise SweepError(f"{path} was written by a different sweep (its columns differ); "
                             "resume it with the same sweep file, or choose another out_dir",
                             parameters=("out_dir",))
        return [dict(zip(header, r, strict=True)) for r in reader
                if len(r) == len(header) and r[-1] and r[0]]


def recorded_runs(sweep: Sweep, out_dir: str | Path,
                  resume: bool) -> tuple[dict[str, dict[str, str]], set[str]]:
    """What ``results.csv`` in ``out_dir`` already holds of ``sweep``, for ``resume``.

    Returns the latest recorded row of each of the sweep's runs and the ids of those done
    (status ok or incomplete); both empty without ``resume``.

    Raises
    ------
    SweepError
        If ``results.csv`` exists and ``resume`` is false, or it was written by a sweep
        with other columns.
    """
    path = results_path(out_dir)
    if path.exists() and not resume:
        raise SweepError(f"{path} exists: pass resume to continue that sweep, or choose another "
                         f"out_dir", parameters=("resume", "out_dir"))
    if not resume:
        return {}, set()
    if path.exists():
        _check_same_sweep(sweep, Path(out_dir))
    ids = {p.run_id for p in sweep.points}
    latest = {r["run_id"]: r for r in read_rows(path, sweep.columns) if r["run_id"] in ids}
    return latest, {rid for rid, r in latest.items() if r["status"] in DONE_STATUSES}


def results_path(out_dir: str | Path) -> Path:
    """The rows of the sweep in ``out_dir``: ``results.partial.csv`` while it is unfinished
    (running, interrupted, killed), else ``results.csv``."""
    partial = Path(out_dir) / PARTIAL_RESULTS_FILE
    return partial if partial.exists() else Path(out_dir) / RESULTS_FILE


def _check_same_sweep(sweep: Sweep, out: Path) -> None:
    """Refuse to resume into ``out`` unless its ``sweep.json`` has ``sweep``'s fingerprint."""
    path = out / DESCRIPTION_FILE
    try:
        theirs = json.loads(path.read_text(encoding="utf-8"))
        fingerprint = theirs["fingerprint"]
    except (OSError, ValueError, KeyError, TypeError):
        raise SweepError(f"{out} holds a {RESULTS_FILE} but no readable {DESCRIPTION_FILE} saying which "
                         "sweep wrote it: cannot resume; choose another out_dir",
                         parameters=("out_dir",)) from None
    if fingerprint != sweep.fingerprint:
        raise SweepError(f"{out} holds another sweep ({theirs.get('name')!r}, from {theirs.get('source')}): "
                         "resume continues only the sweep that wrote it; choose another out_dir",
                         parameters=("resume", "out_dir"))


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


class _Writer:
    """Appends rows to ``results.csv``, flushed and synced after each one."""

    def __init__(self, path: Path, columns: Sequence[str], keep: Sequence[Mapping[str, Any]]):
        self.path = path
        self.columns = list(columns)
        _rewrite_results(path, self.columns, keep)
        self.fh = path.open("a", newline="", encoding="utf-8")
        self.writer = csv.DictWriter(self.fh, self.columns, extrasaction="ignore", lineterminator="\n")

    def write(self, row: Mapping[str, Any]) -> None:
        self.writer.writerow({k: _csv_value(row.get(k)) for k in self.columns})
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, np.generic):
        return _csv_value(value.item())
    return value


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
        _write_description(sweep, out)
        writer = _Writer(out / PARTIAL_RESULTS_FILE, sweep.columns, list(latest.values()))
        stack.callback(writer.close)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(sweep.points), initial=len(done), unit="run",
                       desc=f"sweep {sweep.name}", dynamic_ncols=True)
            stack.callback(bar.close)
        if pending:
            _submit_and_collect(dc, sweep, pending, fmu_path, out, writer, bar, on_row)
    return finalize(sweep, out)


def _submit_and_collect(client: Any, sweep: Sweep, pending: Sequence[Point], fmu_path: Path | None,
                        out: Path, writer: _Writer, bar: Any,
                        on_row: Callable[[Mapping[str, Any]], None] | None) -> None:
    from dask.distributed import as_completed

    tag = uuid.uuid4().hex[:8]
    refs: dict[str, Any] = {}
    futures: dict[Any, list[Point]] = {}
    for p in pending:
        if p.trajectory_key not in refs:
            refs[p.trajectory_key] = client.submit(
                make_reference, p.image, p.reference, p.trajectory,
                key=f"reference-{p.trajectory_key}-{tag}", pure=False)
    if sweep.backend == "batch":  # chunks of one trajectory's points, each one batch
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        for key, chunk in _batches(pending, workers):
            fut = client.submit(run_points, chunk, refs[key], sweep.order, sweep.step_size,
                                sweep.timeseries, key=f"batch-{chunk[0].run_id}-{tag}",
                                pure=False)
            futures[fut] = chunk
    else:
        for p in pending:
            fut = client.submit(run_point, p, refs[p.trajectory_key], sweep.backend,
                                sweep.order, sweep.step_size,
                                str(fmu_path) if fmu_path else None, sweep.timeseries,
                                key=f"run-{p.run_id}-{tag}", pure=False)
            futures[fut] = [p]
    refs.clear()
    failed = 0
    done = as_completed(list(futures))
    for fut in done:
        if fut.status not in ("finished", "error", "cancelled"):
            # finished on a worker that died before the result was fetched: the scheduler
            # runs it again; wait for that (recorded once, when it is whole)
            done.add(fut)
            continue
        points = futures.pop(fut)
        if fut.status == "finished":
            result = fut.result()
            results = result if sweep.backend == "batch" else [result]
        else:
            exc = fut.exception() if fut.status == "error" else "cancelled by the scheduler"
            results = [(finish_row({**start_row(p), "worker": ""}, "error",
                                f"{type(exc).__name__}: {exc}" if isinstance(exc, BaseException)
                                else exc), None) for p in points]
        for p, (row, df) in zip(points, results, strict=True):
            if df is not None:  # a run cut short: runs/<id>.partial.csv
                series = out / "runs" / f"{p.run_id}.csv"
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
        fut.release()


#: Most runs in one batch: 5,000 runs hold about 20 MB of state and metrics.
BATCH_SIZE = 5000


def _batches(points: Sequence[Point], workers: int) -> Iterator[tuple[str, list[Point]]]:
    """``(trajectory_key, points)`` chunks: the points of each trajectory split so every
    worker gets a share (at most :data:`BATCH_SIZE` a chunk)."""
    by_trajectory: dict[str, list[Point]] = {}
    for p in points:
        by_trajectory.setdefault(p.trajectory_key, []).append(p)
    for key, group in by_trajectory.items():
        size = min(BATCH_SIZE, max(1, math.ceil(len(group) / workers)))
        for i in range(0, len(group), size):
            yield key, group[i:i + size]


def _write_description(sweep: Sweep, out: Path) -> None:
    desc = {
        "name": sweep.name, "description": sweep.description, "fingerprint": sweep.fingerprint,
        "source": str(sweep.source) if sweep.source else None,
        "backend": sweep.backend, "order": sweep.order, "feedback": sweep.feedback,
        "combine": sweep.combine, "samples": sweep.samples, "seed": sweep.seed,
        "step_size_s": sweep.step_size,
        "controllers": list(sweep.controllers),
        "contour": [c for c in sweep.contours if c is not None] or None,
        "bases": [{"name": b.name, "image": str(b.image) if b.image else None,
                   "reference": str(b.reference) if b.reference else None,
                   "trajectory": dict(b.trajectory), "sha1": b.digest} for b in sweep.bases],
        "axes": [{"name": a.name, "targets": list(a.targets), "unit": a.unit,
                  "values": list(a.values), "factors": a.factors,
                  "random": list(a.random) if a.random else None} for a in sweep.axes],
        "fixed_parameters": dict(sweep.parameters),
        "columns_units": {REFERENCE_COLUMNS["feed"]: "m/s", REFERENCE_COLUMNS["size"]: "m",
                          **dict.fromkeys(METRICS, "um"),
                          "simulated_time_s": "s", "wall_time_s": "s",
                          **{a.name: a.unit for a in sweep.axes}},
        "points": [{"run_id": p.run_id, "index": p.index, "base": p.base,
                    "controller": p.controller, "contour": p.contour, "axes": dict(p.axes),
                    "trajectory": dict(p.trajectory)} for p in sweep.points],
    }
    with atomic_output(out / DESCRIPTION_FILE) as tmp:
        tmp.write_text(json.dumps(desc, indent=1, default=repr) + "\n", encoding="utf-8")


def finalize(sweep: Sweep, out: str | Path) -> pd.DataFrame:
    """Write ``results.csv`` with the latest row of each point, in point order, and remove
    ``results.partial.csv``; return it.

    Raises
    ------
    SweepError
        If a point has no row (the sweep is not finished): nothing is renamed then.
    """
    source = results_path(out)
    latest = {r["run_id"]: r for r in read_rows(source, sweep.columns)}
    order = {p.run_id: p.index for p in sweep.points}
    rows = sorted((r for rid, r in latest.items() if rid in order), key=lambda r: order[r["run_id"]])
    if len(rows) < len(order):
        raise SweepError(f"{source}: {len(rows)} of {len(order)} runs recorded; continue with resume",
                         parameters=("resume",))
    path = Path(out) / RESULTS_FILE
    _rewrite_results(path, sweep.columns, rows)
    (Path(out) / PARTIAL_RESULTS_FILE).unlink(missing_ok=True)
    return read_results(path)


def _rewrite_results(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    """Replace ``path`` by the header and ``rows`` in one atomic rename."""
    with atomic_output(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, list(columns), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def read_results(path: str | Path) -> pd.DataFrame:
    """``results.csv`` as a DataFrame (floats read back exactly)."""
    df = pd.read_csv(path, **ROUND_TRIP, keep_default_na=False,
                     na_values={c: [""] for c in (*METRICS, *REFERENCE_COLUMNS.values(), "steps",
                                                  "simulated_time_s", "wall_time_s")})
    for col in ("error", "warning", "worker"):
        if col in df:
            df[col] = df[col].astype(str)
    return df
