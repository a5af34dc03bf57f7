"""The results file of a sweep: ``results.partial.csv`` while it runs, ``results.csv`` when
every run is recorded, ``sweep.json`` beside them, and resuming from them.

Rows are appended as the runs finish (:class:`RowWriter`), a killed client's last line cut
short is dropped when read (:func:`read_rows`), and :func:`finalize` writes ``results.csv``
in point order in one atomic rename (``docs/reliability.md``, "What a fault leaves behind").
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from components.common.atomic import atomic_output
from orchestration.results import partial_path
from orchestration.sweep.model import METRICS, REFERENCE_COLUMNS, Sweep
from orchestration.sweep.schema import SweepError
from trajectory.table import ROUND_TRIP

#: Statuses ``resume`` treats as done: the simulation itself decided them.
DONE_STATUSES = ("ok", "incomplete")
RESULTS_FILE = "results.csv"
#: Where the rows go while the sweep runs: renamed to :data:`RESULTS_FILE` once every run
#: is recorded, so an interrupted sweep is visibly partial (and ``--resume`` continues it).
PARTIAL_RESULTS_FILE = partial_path(RESULTS_FILE).name
#: The sweep's description beside its results, with its :attr:`Sweep.fingerprint`.
DESCRIPTION_FILE = "sweep.json"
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


class RowWriter:
    """Appends rows to ``results.partial.csv`` as the runs finish, after the rows ``keep``.

    Each row is handed to the operating system as it is written (flushed), so a client
    killed at any instant, even by SIGKILL, leaves every row written before it, and at most
    one line cut short, which :func:`read_rows` drops. With ``sync`` each row is also forced
    to the disk (``os.fsync``), so a power cut or a crash of the machine loses none either:
    a disk write per row, asked for where that matters, not paid by default. The file is
    synced once when the writer closes.
    """

    def __init__(self, path: Path, columns: Sequence[str], keep: Sequence[Mapping[str, Any]],
                 sync: bool = False):
        self.path = path
        self.columns = list(columns)
        self.sync = sync
        _rewrite_results(path, self.columns, keep)
        self.fh = path.open("a", newline="", encoding="utf-8")
        self.writer = csv.DictWriter(self.fh, self.columns, extrasaction="ignore", lineterminator="\n")

    def write(self, row: Mapping[str, Any]) -> None:
        self.writer.writerow({k: _csv_value(row.get(k)) for k in self.columns})
        self.fh.flush()
        if self.sync:
            os.fsync(self.fh.fileno())

    def close(self) -> None:
        if not self.fh.closed:
            self.fh.flush()
            os.fsync(self.fh.fileno())
            self.fh.close()


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, np.generic):
        return _csv_value(value.item())
    return value


def write_description(sweep: Sweep, out: Path) -> None:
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
