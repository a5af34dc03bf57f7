"""The cluster of a sweep: the Dask client, Ctrl-C while the cluster starts, the tasks.

:func:`dask_client` connects to a scheduler or starts a LocalCluster (its workers ignore
Ctrl-C: the client stops the sweep); :func:`submit_and_collect` submits a sweep's runs and
hands each finished run to the caller, which records it (:mod:`orchestration.sweep.results_file`).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from orchestration.engines import interrupts
from orchestration.sweep.model import Point, Sweep
from orchestration.sweep.schema import SweepError
from orchestration.sweep.worker import finish_row, make_reference, run_point, run_points, start_row


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``dask.distributed.Client``: to ``scheduler``, or to a new LocalCluster.

    The LocalCluster has ``workers`` worker processes (default: the number of CPUs), one
    thread each (a run is pure Python and holds the GIL), no dashboard; it is closed on
    exit.
    """
    import dask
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
    with _ctrl_c_deferred(), dask.config.set(_worker_environ()):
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


def _worker_environ() -> dict[str, Any]:
    """The Dask configuration of a LocalCluster's worker environment: Dask's, but glibc's
    own allocator thresholds.

    Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_`` = 64 KiB (to hand memory back to the OS),
    which also fixes glibc's mmap threshold at 128 KiB: every larger temporary of a batch
    or a linearization is then a fresh mapping, faulted in page by page and unmapped again
    (a tune's linearization on a worker spent a third of its time in the kernel).  The
    workers here are compute processes that live as long as one command: glibc's dynamic
    thresholds reuse the heap instead.  A value the user's environment sets still reaches
    the workers (they inherit it)."""
    import dask

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}))
    environ["MALLOC_TRIM_THRESHOLD_"] = None  # Dask's rule: None unsets a variable
    return {"distributed.nanny.pre-spawn-environ": environ}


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


def submit_and_collect(client: Any, sweep: Sweep, pending: Sequence[Point], fmu_path: Path | None,
                       record: Callable[[Point, dict[str, Any], pd.DataFrame | None], None]) -> None:
    """Submit the runs of ``pending`` to ``client`` (one reference task per trajectory; one
    task per run, or per chunk of a trajectory's runs on the batch backend) and hand each
    run's row and time series (None unless kept) to ``record`` as it finishes, once: a task
    whose worker died is waited for again, a task that failed or was cancelled is a row
    with ``status = error``."""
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
            record(p, row, df)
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
