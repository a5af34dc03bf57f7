"""What runs on a Dask worker: the reference table of a trajectory, and one run.

Dask pickles these functions by module path, so they stay importable as
``orchestration.sweep.worker.<name>``.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import pandas as pd

from components.parameters import ParameterError
from components.roles import REFERENCE
from orchestration.engines.slaves import SlaveError
from orchestration.experiments import Controller
from orchestration.run import RunError, run
from orchestration.sweep.model import REFERENCE_COLUMNS, Point
from orchestration.system import SystemDescriptionError, played_parameters
from trajectory.errors import TrajectoryError, TrajectoryWarning
from trajectory.pipeline import generate_reference
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable


@dataclass(frozen=True)
class ReferenceOutcome:
    """A generated (or read) reference table, the trajectory warnings, or the error."""

    table: ReferenceTable | None
    warnings: tuple[str, ...] = ()
    error: str | None = None


def make_reference(image: str | None, reference: str | None,
                   trajectory: Mapping[str, Any]) -> ReferenceOutcome:
    """Generate the reference table of a point (runs on a worker, once per trajectory)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrajectoryWarning)
        try:
            if image is not None:
                table = generate_reference(image, **trajectory)
            else:
                table = ReferenceTable.read_csv(reference)
        except (TrajectoryError, OSError, ValueError) as exc:
            return ReferenceOutcome(None, (), f"trajectory: {type(exc).__name__}: {exc}")
    messages = tuple(dict.fromkeys(str(w.message) for w in caught
                                   if issubclass(w.category, TrajectoryWarning)))
    return ReferenceOutcome(table, messages)


def run_point(point: Point, reference: ReferenceOutcome, backend: str, order: str,
              step_size: float, fmu_dir: str | None, timeseries: bool
              ) -> tuple[dict[str, Any], pd.DataFrame | None]:
    """One run of a sweep (runs on a worker): the results row and, if asked, the time series.

    A run that cannot start or fails is returned as a row with its status and error.
    """
    row = _worker_row(point, reference)
    if reference.table is None:
        return finish_row(row, "error", reference.error), None
    table = reference.table
    start = time.perf_counter()
    try:
        loop, parameters = _loop(point, table)
        res = run(table, **loop, backend=backend, order=order, parameters=parameters,
                  step_size=step_size, fmu_dir=fmu_dir, label=point.controller)
    except (RunError, SystemDescriptionError, ParameterError, SlaveError, OSError) as exc:
        row["wall_time_s"] = time.perf_counter() - start
        return finish_row(row, "error", f"{type(exc).__name__}: {exc}"), None
    row["wall_time_s"] = time.perf_counter() - start
    row.update(res.metrics)
    row["steps"] = len(res.df)
    row["simulated_time_s"] = res.attrs.get("simulated_time_s")
    return finish_row(row, res.status, res.error), (res.df if timeseries else None)


# --- backend "batch" (issue 13): a chunk of points on one reference, in lockstep -------
def run_points(points: list[Point], reference: ReferenceOutcome, order: str, step_size: float,
               timeseries: bool) -> list[tuple[dict[str, Any], pd.DataFrame | None]]:
    """The points of one trajectory as one batch (:func:`orchestration.engines.batch.run_batch`):
    the rows and time series :func:`run_point` gives for each, in order.

    A run's ``wall_time_s`` is its share of the batch's wall time.
    """
    from orchestration.engines.batch import BatchRun, run_batch

    rows = [_worker_row(point, reference) for point in points]
    if reference.table is None:
        return [(finish_row(row, "error", reference.error), None) for row in rows]
    table = reference.table
    start = time.perf_counter()
    try:
        loops = [_loop(p, table) for p in points]
        outcomes = run_batch(
            table, [BatchRun(parameters=parameters, **loop) for loop, parameters in loops],
            order=order, step_size=step_size, keep=range(len(points)) if timeseries else (),
            labels=[p.controller for p in points])
    except (RunError, SystemDescriptionError) as exc:  # the reference is refused: every run
        wall = (time.perf_counter() - start) / len(points)
        return [(finish_row({**row, "wall_time_s": wall}, "error", f"{type(exc).__name__}: {exc}"),
                 None) for row in rows]
    out = []
    for row, outcome in zip(rows, outcomes, strict=True):
        row["wall_time_s"] = outcome.wall_time_s
        if outcome.refused is not None:
            exc = outcome.refused
            out.append((finish_row(row, "error", f"{type(exc).__name__}: {exc}"), None))
            continue
        row.update(outcome.metrics)
        row["steps"] = outcome.steps
        row["simulated_time_s"] = outcome.simulated_time_s
        status = "ok" if outcome.complete else "incomplete"
        df = outcome.results.df if outcome.results is not None else None
        out.append((finish_row(row, status, outcome.error), df))
    return out
# --- end of backend "batch" ------------------------------------------------------------


def _loop(point: Point, table: ReferenceTable) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``contour`` and ``blocks`` of a point's run, and its parameters: with ``[sweep]
    learn`` the learning block in the Reference role, playing the point's table (handed
    over by the engine: in memory on the direct and batch backends, no file written
    here) with the run's look-ahead and lap period."""
    loop = Controller(point.controller).loop(point.contour)
    if point.learn is None:
        return loop, dict(point.parameters)
    blocks = {**(loop["blocks"] or {}), REFERENCE: point.learn}
    played = played_parameters(blocks, table, None, PAPER_V_AHEAD, PAPER_A_AHEAD)
    return {**loop, "blocks": blocks}, {**played, **point.parameters}


def start_row(point: Point) -> dict[str, Any]:
    block = ({} if point.contour is None else {"contour": point.contour}) | \
        ({} if point.learn is None else {"learn": point.learn})
    return {"run_id": point.run_id, "index": point.index, "base": point.base,
            "controller": point.controller, **block, **dict(point.axes)}


def _worker_row(point: Point, reference: ReferenceOutcome) -> dict[str, Any]:
    """A point's row on the worker before its run (:func:`run_point`, :func:`run_points`):
    :func:`start_row`, the trajectory warnings, the worker and, if the reference was made,
    the feed and size of its table."""
    row = start_row(point)
    row["warning"] = " | ".join(reference.warnings)
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    if reference.table is not None:
        params = reference.table.metadata.get("parameters", {})
        for key, column in REFERENCE_COLUMNS.items():
            value = params.get(key)
            row[column] = float(value) if _is_number(value) else float("nan")
    return row


def _is_number(value: Any) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float)
            and math.isfinite(value))


def finish_row(row: dict[str, Any], status: str, error: str | None) -> dict[str, Any]:
    row["status"] = status
    row["error"] = error or ""
    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    return row
