"""Run results: a tidy DataFrame (one row per step, time first), metrics, files, plots.

On disk a result is a CSV whose header carries the units (``q.x [m]``) and a JSON sidecar
next to it (``run.csv`` -> ``run.csv.json``) with the units, every parameter value (the
value the run ran with, and where it came from), the FMU GUIDs, the execution mode, the
wall time, the metrics and the ``complete`` flag; or, when the name ends in ``.parquet``,
one Parquet file with typed columns that carries all of that in its own metadata
(:meth:`Results.write` chooses by the suffix).

The CSV is written by pyarrow's CSV writer (about 15 times pandas' ``to_csv``): it prints
each float64 as its shortest round-trip decimal, so reading it back gives the same bits.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from components.catalogue import default_parameters, spec
from components.common.atomic import atomic_output, partial_path
from components.ports import AXES
from components.roles import REFERENCE
from components.table import SIGNALS
from orchestration.results.metrics import ESTIMATES, contour_error, path_errors, reference_frame, summarize
from trajectory.table import ROUND_TRIP as _ROUND_TRIP
from trajectory.table import sidecar_path

if TYPE_CHECKING:  # for annotations only: the engines import nothing of results
    from orchestration.engines.master import RawResult
    from orchestration.system import System
    from trajectory.table import ReferenceTable

FORMAT = "contouring-fmus results"
#: Units of the columns a result has besides the blocks' outputs.
REFERENCE_UNITS = {"t": "s", **{p.name: p.unit for p in spec("TrajectoryReference").outputs},
                   "e_contour": "m", "e_n": "m", "e_t": "m"}
#: Key of the Parquet schema metadata holding what the CSV's sidecar holds (JSON).
PARQUET_KEY = b"contouring-fmus"
#: Key of the per-column Parquet metadata holding the unit.
UNIT_KEY = b"unit"
PARQUET_SUFFIX = ".parquet"
#: Where a recorded parameter value comes from (``attrs["parameter_sources"]``): the run
#: set it; the run left it and the component's FMU started at it (its model description's
#: start value); the run left it and the block, run in-process, has it by default.
SET, FMU_START, DEFAULT = "set", "fmu start value", "default"
PARAMETER_SOURCES = (SET, FMU_START, DEFAULT)


def output_path(path: str | Path, complete: bool) -> Path:
    """The name to write an output under: ``path`` when what it holds is complete, else
    :func:`partial_path`. Every command writes through it: a run, a figure, a summary
    (``paper``'s ``summary.csv``), a leaderboard (``tune``, ``benchmark``): a file under the
    name asked for is always complete; its table carries a ``status`` per row
    (:attr:`Results.status`)."""
    return Path(path) if complete else partial_path(path)


def result_files(path: str | Path | None, partial: bool = True) -> list[Path]:
    """Every file :meth:`Results.write` may make for ``path``: the file, its sidecar (not for
    Parquet) and, with ``partial``, the :func:`partial_path` names of both (for the output
    checks before a run, :func:`components.common.atomic.check_outputs`)."""
    if path is None:
        return []
    names = [Path(path), *([partial_path(path)] if partial else [])]
    if Path(path).suffix.lower() == PARQUET_SUFFIX:
        return names
    return [f for name in names for f in (name, sidecar_path(name))]


@dataclass
class Results:
    """One run: the DataFrame (SI units, ``df.attrs`` holding units and parameters) and
    its metrics.

    ``complete`` is False when the run stopped early; ``error`` then says why, and the
    DataFrame holds every step recorded until then.
    """

    df: pd.DataFrame

    @property
    def attrs(self) -> dict[str, Any]:
        return self.df.attrs

    @property
    def complete(self) -> bool:
        return bool(self.df.attrs.get("complete", False))

    @property
    def error(self) -> str | None:
        return self.df.attrs.get("error")

    @property
    def status(self) -> str:
        """``"ok"`` for a complete run, ``"incomplete"`` for one cut short (the words of a
        sweep's ``results.csv``)."""
        return "ok" if self.complete else "incomplete"

    @property
    def metrics(self) -> dict[str, float]:
        """Mean absolute, RMS and max of e_n, e_t, e_contour in um (see :func:`summarize`)."""
        return summarize(self.df)

    @property
    def units(self) -> dict[str, str]:
        return self.df.attrs.get("units", {})

    def _meta(self) -> dict[str, Any]:
        """What the sidecar (or the Parquet metadata) holds: attrs, metrics, the format."""
        return {"format": FORMAT, **_jsonable(dict(self.df.attrs)), "metrics": self.metrics}

    def write(self, path: str | Path) -> Path:
        """:meth:`to_parquet` when ``path`` ends in ``.parquet``, else :meth:`to_csv`."""
        if Path(path).suffix.lower() == PARQUET_SUFFIX:
            return self.to_parquet(path)
        return self.to_csv(path)

    @classmethod
    def read(cls, path: str | Path) -> Results:
        """Read a result written by :meth:`write` (by the suffix, as it chose)."""
        if Path(path).suffix.lower() == PARQUET_SUFFIX:
            return cls.read_parquet(path)
        return cls.read_csv(path)

    def to_csv(self, path: str | Path) -> Path:
        """Write the CSV (units in the header) and its JSON sidecar; return the CSV path.

        Both are written to temporary names beside ``path`` and renamed when whole
        (:func:`components.common.atomic.atomic_output`): a full disk leaves no truncated file.
        """
        path = Path(path)
        units = self.units
        header = [f"{c} [{units.get(c, '1')}]" for c in self.df.columns]
        meta = self._meta()
        with atomic_output(path) as tmp_csv, atomic_output(sidecar_path(path)) as tmp_json:
            write_csv_exact(self.df, tmp_csv, header)
            tmp_json.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
        return path

    @classmethod
    def read_csv(cls, path: str | Path) -> Results:
        """Read a result written by :meth:`to_csv`."""
        path = Path(path)
        meta = json.loads(sidecar_path(path).read_text(encoding="utf-8"))
        if meta.get("format") != FORMAT:
            raise ValueError(f"{sidecar_path(path)} is not a {FORMAT!r} sidecar")
        df = pd.read_csv(path, dtype=np.float64, **_ROUND_TRIP)
        df.columns = [c.rsplit(" [", 1)[0] for c in df.columns]
        meta.pop("metrics", None)
        meta.pop("format", None)
        df.attrs.update(meta)
        return cls(df)

    def to_parquet(self, path: str | Path) -> Path:
        """Write one Parquet file: typed columns, each with its unit in the field metadata,
        and the sidecar's content (parameters, units, metrics ...) in the file metadata.

        ``pandas.read_parquet(path)`` reads it with ``df.attrs`` restored (pandas' own
        ``PANDAS_ATTRS`` key); :meth:`read_parquet` also checks the format.  Written
        through :func:`components.common.atomic.atomic_output` like the CSV.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = Path(path)
        units = self.units
        meta = self._meta()
        table = pa.Table.from_pandas(self.df, preserve_index=False)
        fields = [f.with_metadata({UNIT_KEY: units.get(f.name, "1").encode()})
                  for f in table.schema]
        attrs = {k: v for k, v in meta.items() if k != "format"}  # metrics too, as the sidecar
        schema = pa.schema(fields, metadata={
            **(table.schema.metadata or {}),
            b"PANDAS_ATTRS": json.dumps(attrs).encode(),
            PARQUET_KEY: json.dumps(meta).encode(),
        })
        with atomic_output(path) as tmp:
            pq.write_table(table.cast(schema), tmp)
        return path

    @classmethod
    def read_parquet(cls, path: str | Path) -> Results:
        """Read a result written by :meth:`to_parquet`."""
        import pyarrow.parquet as pq

        path = Path(path)
        meta = json.loads((pq.read_schema(path).metadata or {}).get(PARQUET_KEY, b"{}"))
        if meta.get("format") != FORMAT:
            raise ValueError(f"{path} is not a {FORMAT!r} Parquet file")
        df = pd.read_parquet(path)
        df.attrs.clear()
        meta.pop("metrics", None)
        meta.pop("format", None)
        df.attrs.update(meta)
        return cls(df)

    def plot(self, path: str | Path | None = None, label: str | None = None):
        """The XY path and the errors over time (like the paper's Figs. 5-7)."""
        return plot_runs([self], [label or self.attrs.get("label") or "run"], path)


def write_csv_exact(df: pd.DataFrame, path: str | Path, header: Sequence[str]) -> None:
    """Write ``df`` as CSV under ``header``, each float as its shortest exact decimal.

    pyarrow's writer (about 15x ``DataFrame.to_csv``) when every column is float64,
    else pandas'.  Both print the shortest decimal that reads back to the same double
    (``-0`` and subnormals included), so ``pd.read_csv(path, dtype=float)`` restores
    the values bit for bit; pyarrow prints ``0.0`` as ``0``, hence the dtype.  The
    header line is written as given (no quotes), like pandas does.
    """
    if not len(df.columns) or any(dt != np.float64 for dt in df.dtypes):
        df.to_csv(path, index=False, header=list(header), lineterminator="\n")
        return
    import pyarrow as pa
    import pyarrow.csv as pacsv

    table = pa.table([pa.array(df[c].to_numpy()) for c in df.columns],
                     names=[str(i) for i in range(len(df.columns))])
    with pa.OSFile(str(path), "wb") as sink:
        sink.write((",".join(header) + "\n").encode("utf-8"))
        pacsv.write_csv(table, sink, pacsv.WriteOptions(include_header=False))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plot_runs(runs: Sequence[Results], labels: Sequence[str], path: str | Path | None = None,
              title: str | None = None):
    """XY paths of several runs with a magnified region, and e_n, e_t over time.

    The magnified region (like the paper's A1/A2 insets) is centred where the first run's
    true contour error is largest.  Axes in mm and um, labelled.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 3)
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_zoom = fig.add_subplot(grid[:, 1])
    ax_en = fig.add_subplot(grid[0, 2])
    ax_et = fig.add_subplot(grid[1, 2], sharex=ax_en)
    ref = runs[0].df
    rx, ry = ref["q_ref.x"] * 1e3, ref["q_ref.y"] * 1e3
    for ax in (ax_xy, ax_zoom):
        ax.plot(rx, ry, "k--", lw=1.0, label="reference")
    for res, label in zip(runs, labels, strict=True):
        d = res.df
        for ax in (ax_xy, ax_zoom):
            ax.plot(d["q_true.x"] * 1e3, d["q_true.y"] * 1e3, lw=1.0, label=label)
        ax_en.plot(d["t"], d["e_n"] * 1e6, lw=0.8, label=label)
        ax_et.plot(d["t"], d["e_t"] * 1e6, lw=0.8, label=label)
    if "e_contour" in ref and len(ref):
        k = int(np.nanargmax(np.abs(ref["e_contour"].to_numpy())))
        cx, cy = rx.iloc[k], ry.iloc[k]
        span = float(max(rx.max() - rx.min(), ry.max() - ry.min()))
        half = max(span / 40, 8 * abs(float(ref["e_contour"].iloc[k])) * 1e3, 1e-4)
        if span > 0:  # a magnified box is never bigger than the path it magnifies
            half = min(half, span / 4)
        ax_zoom.set_xlim(cx - half, cx + half)
        ax_zoom.set_ylim(cy - half, cy + half)
        ax_xy.add_patch(plt.Rectangle((cx - half, cy - half), 2 * half, 2 * half, fill=False,
                                      ec="r", lw=1.0))
        ax_zoom.set_title("magnified (red box)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_zoom.set_aspect("equal", adjustable="box")
    for ax in (ax_xy, ax_zoom):
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
    ax_xy.set_title(title or "XY path")
    ax_xy.legend(loc="best", fontsize=8)
    ax_en.set_ylabel("e_n, normal (Eq. 24) [um]")
    ax_et.set_ylabel("e_t, tangential (Eq. 24) [um]")
    ax_et.set_xlabel("t [s]")
    ax_en.legend(loc="best", fontsize=8)
    for ax in (ax_en, ax_et):
        ax.grid(True, alpha=0.3)
    if path is not None:
        path = Path(path)
        try:
            with atomic_output(path) as tmp:  # the format from the name asked for, not the .tmp
                fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".").lower() or "png")
        finally:
            plt.close(fig)
    return fig


def to_results(
    raw: RawResult,
    table: ReferenceTable,
    system: System,
    *,
    backend: str,
    look_ahead: Mapping[str, Any],
    label: str | None = None,
) -> Results:
    """The tidy :class:`Results` of an engine's raw result, with the true contour error.

    One row per step, time first; the reference columns are the table's own (not the
    fed, shifted ones); units, every parameter value, the execution mode, the look-ahead,
    the FMU GUIDs (``raw.guids``) and the completeness in ``df.attrs``.

    A component's recorded parameters (``attrs["parameters"]``) are the values it ran
    with: the system's (the caller's and the loop's own, such as the plant's start at the
    reference's first point), else its FMU's start values (``raw.start_values``: a
    tuned FMU's gains, ``contouring fmus build --gains``), else the catalogue's defaults;
    ``attrs["parameter_sources"]`` says which, per parameter (:data:`PARAMETER_SOURCES`).
    So the metrics that read them (the plant's current limit of ``saturated_fraction``)
    use the values that ran.
    """
    df = pd.DataFrame(raw.values, columns=raw.columns)
    path = [table.data[f"q_ref.{a}"].to_numpy() for a in AXES]
    # the reference columns recorded are the fed (shifted) ones; keep the table's own
    n = len(df)
    if n and not all(e in df for e in ESTIMATES):  # no contour block estimates: Eq. 24 here
        fed = table.shifted(look_ahead["v_ahead"], look_ahead["a_ahead"])

        def axes(frame_: Any, name: str) -> list[np.ndarray]:
            return [frame_[f"{name}.{a}"].to_numpy()[:n] for a in AXES]

        frame = reference_frame(*axes(fed, "v_ref"))
        df["e_n"], df["e_t"] = path_errors(frame, *axes(df, "q"), *axes(fed, "q_ref"))
    elif not n:
        for e in ESTIMATES:
            df[e] = df.get(e, [])
    # the table's own reference columns, also when a block of the Reference role played a
    # shaped one (RepetitiveControl: its outputs, and the feed's, then keep their sources'
    # names, Reference.q_ref.x and feed.q_ref.x; with no feed beside it, in an archive,
    # its outputs get that name here): the path every error is measured against
    for comp in system.components:
        if comp.name == REFERENCE and spec(comp.kind).inputs:  # it reads the loop: shaped
            df = df.rename(columns={c: f"{comp.name}.{c}" for c in SIGNALS if c in df.columns})
    for col in SIGNALS:
        df[col] = table.data[col].to_numpy()[:n]
    df["e_contour"] = contour_error(*(df[f"q_true.{a}"] for a in AXES), *path) if n else []
    # an output under its own name and under its component's (Reference.q_ref.x beside the
    # table's q_ref.x); the feed's columns (feed.q_ref.x) in the table's units
    units = dict(REFERENCE_UNITS)
    for comp in system.components:
        for port in spec(comp.kind).outputs:
            units[f"{comp.name}.{port.name}"] = port.unit
            units.setdefault(port.name, port.unit)
    for col in df.columns:
        signal = col.partition(".")[2]
        if col not in units and signal in REFERENCE_UNITS:
            units[col] = REFERENCE_UNITS[signal]
    parameters, sources = {}, {}
    for c in system.components:
        starts = raw.start_values.get(c.name, {})
        values = {**default_parameters(c.kind), **starts, **dict(c.parameters)}
        parameters[c.name] = {"kind": c.kind, **values}
        sources[c.name] = {p: SET if p in c.parameters else FMU_START if p in starts else DEFAULT
                           for p in values}
    df.attrs.update({
        "label": label,
        "units": {c: units.get(c, "1") for c in df.columns},
        "parameters": parameters,
        "parameter_sources": sources,
        "backend": backend,
        "execution_mode": raw.mode,
        "step_size": raw.step_size,
        "order": list(system.order),
        "blocks": system.blocks,
        "look_ahead": dict(look_ahead),
        "fmu_guids": dict(raw.guids),
        "wall_time_s": raw.wall_time,
        "simulated_time_s": n * raw.step_size,
        "complete": raw.complete,
        "error": raw.error,
        "reference": {k: table.metadata.get(k) for k in ("source_image", "source", "parameters",
                                                          "circle")
                      if k in table.metadata},
    })
    return Results(df)
