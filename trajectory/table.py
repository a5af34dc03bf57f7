"""The reference table: what the 10 kHz controller consumes, and its file format.

A :class:`ReferenceTable` is a pandas DataFrame with one row per sample and the columns
:data:`COLUMNS` in SI units, plus a metadata dictionary (units, source image, EFD
coefficients, every generation parameter). On disk it is a CSV file of those columns and a
JSON *sidecar* next to it (``ref.csv`` -> ``ref.csv.json``). The columns, units, file
format and its rules are those of the standard-library core :mod:`components.table`,
which the TrajectoryReference FMU carries too: this module wraps it with pandas. Floats
are written with Python's shortest round-trip representation and parsed back exactly.

The look-ahead of Section 3.3 (velocity reference one sample ahead, acceleration two) is not
baked into the table; :meth:`ReferenceTable.shifted` returns the shifted columns when the
references are fed to the controllers (:func:`components.table.shift`, as the player).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from components import table as core
from components.common.atomic import atomic_outputs
from components.table import COLUMNS, UNITS, TableFormatError
from trajectory.errors import TableError, check_nonnegative

FORMAT = "contouring-fmus reference table"
FORMAT_VERSION = 1
#: Keyword arguments of :func:`pandas.read_csv` that parse floats exactly: pandas < 3 does so
#: only when asked; pandas 3 always does (and deprecates the option). Shared by the pandas
#: readers of the project's other CSV files (results, sweeps); reference tables are read by
#: :func:`components.table.parse`, exact with :func:`float`.
ROUND_TRIP = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
#: The paper's look-ahead (Section 3.3): velocity one sample ahead, acceleration two.
PAPER_V_AHEAD = core.V_AHEAD
PAPER_A_AHEAD = core.A_AHEAD


def check_time(t: Sequence[float]) -> list[float] | None:
    """Refuse a time column that does not start at 0 or is not ``t_k = k * Ts``: the rule of
    :func:`components.table.time_grid`, exact for tables of any length. Returns the grid
    ``k Ts`` to use instead when the column holds accumulated rounding, else None.

    Raises
    ------
    TableError
        Naming the first sample off the grid.
    """
    try:
        return core.time_grid(list(t), "reference table")[1]
    except TableFormatError as exc:
        raise TableError(str(exc)) from exc


#: JSON type of each sidecar field the reader relies on: ``(path, python types, name)``.
SIDECAR_FIELDS = (
    (("format",), (str,), "a string"),
    (("format_version",), (int,), "an integer"),
    (("units",), (dict,), "an object"),
    (("n_samples",), (int,), "an integer"),
    (("summary",), (dict,), "an object"),
    (("summary", "n_samples"), (int,), "an integer"),
    (("spline",), (dict,), "an object"),
    (("spline", "sample_time_s"), (int, float), "a number"),
)


def _json_type(value) -> str:
    """The JSON type of ``value`` and the value, for messages (``a string '4412'``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"{str(value).lower()}"
    names = {str: "a string", int: "an integer", float: "a number", dict: "an object",
             list: "an array"}
    return f"{names.get(type(value), type(value).__name__)} {json.dumps(value)[:40]}"


def check_sidecar_fields(metadata: Mapping, side: Path) -> None:
    """Refuse a sidecar field of the wrong JSON type, naming the field, the type expected
    and the type given (``n_samples must be an integer, got a string "4412"``).

    Raises
    ------
    TableError
    """
    for path, types, expected in SIDECAR_FIELDS:
        node = metadata
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, Mapping) else None
        if not isinstance(node, Mapping) or path[-1] not in node:
            continue
        value = node[path[-1]]
        if isinstance(value, bool) or not isinstance(value, types):
            raise TableError(f"sidecar {str(side)!r}: {'.'.join(path)} must be {expected}, got "
                             f"{_json_type(value)}")


def sidecar_path(csv_path: str | Path) -> Path:
    """The JSON sidecar of a CSV file: ``ref.csv`` -> ``ref.csv.json``."""
    path = Path(csv_path)
    return path.with_name(path.name + ".json")


class ReferenceTable:
    """Sampled position, velocity and acceleration references (SI units).

    Parameters
    ----------
    data : pandas.DataFrame
        Columns :data:`COLUMNS` (extra columns are refused), one row per sample, ``t``
        starting at 0 and equally spaced.
    metadata : Mapping, optional
        JSON-serialisable description; ``units`` and ``format`` are filled in.

    Raises
    ------
    TableError
        If a column is missing or extra, a value is not finite, or ``t`` is not uniform.
    """

    def __init__(self, data: pd.DataFrame, metadata: Mapping | None = None) -> None:
        if not isinstance(data, pd.DataFrame):
            raise TableError(f"reference data must be a pandas DataFrame, got {type(data)}")
        if tuple(data.columns) != COLUMNS:
            raise TableError(
                f"reference table columns must be {list(COLUMNS)}, got {list(data.columns)}"
            )
        values = data.to_numpy(dtype=float)
        if len(values) < 2:
            raise TableError(f"a reference table needs at least 2 samples, got {len(values)}")
        bad = ~np.isfinite(values)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise TableError(f"column {COLUMNS[col]} holds {values[row, col]} at sample {row} "
                             f"(every value must be a finite number, no NaN or infinity)")
        grid = check_time(values[:, 0])
        self.data = data.astype(float).reset_index(drop=True)
        if grid is not None:  # accumulated rounding: the times are k Ts
            self.data["t"] = grid
        self.metadata: dict = dict(metadata or {})
        self.metadata["format"] = FORMAT
        self.metadata["format_version"] = FORMAT_VERSION
        self.metadata["units"] = dict(UNITS)
        self.metadata["n_samples"] = len(self.data)
        self.data.attrs["units"] = dict(UNITS)

    @property
    def sample_time(self) -> float:
        """Sampling period :math:`T_s`, s."""
        return float(self.data["t"].iloc[1] - self.data["t"].iloc[0])

    @property
    def duration(self) -> float:
        """Time of the last sample, s."""
        return float(self.data["t"].iloc[-1])

    @property
    def path_length(self) -> float:
        """Arc length at the last sample (all laps), m."""
        return float(self.data["s"].iloc[-1])

    def __len__(self) -> int:
        return len(self.data)

    def __repr__(self) -> str:
        return (
            f"ReferenceTable({len(self)} samples, Ts={self.sample_time:g} s, "
            f"duration={self.duration:g} s, length={self.path_length:g} m)"
        )

    def shifted(self, v_ahead: float = PAPER_V_AHEAD, a_ahead: float = PAPER_A_AHEAD) -> pd.DataFrame:
        """The references as fed to the controllers, with the look-ahead of Section 3.3.

        Row k holds :math:`q^{ref}(t_k)`, :math:`\\dot q^{ref}(t_{k + v_{ahead}})` and
        :math:`\\ddot q^{ref}(t_{k + a_{ahead}})`; past the end of the table the last row is
        held (the stage is at rest there). ``v_ahead = a_ahead = 0`` returns the table
        unchanged.

        A look-ahead may be a fraction of a sample: the value is then interpolated
        linearly between the two neighbouring samples (whole numbers pick samples exactly).
        ``a_ahead = 0.5`` gives the mean acceleration over the coming sample, which is what
        a loop with a held (ZOH) current and no computation delay needs.

        Parameters
        ----------
        v_ahead, a_ahead : float
            Look-ahead of the velocity and acceleration references, samples (>= 0; the
            paper's 1 and 2 by default).

        Returns
        -------
        pandas.DataFrame
            The same columns as :attr:`data`.
        """
        v_ahead = check_nonnegative("v_ahead", v_ahead, "samples")
        a_ahead = check_nonnegative("a_ahead", a_ahead, "samples")
        out = self.data.copy()
        for name, ahead in (("v_ref", v_ahead), ("a_ref", a_ahead)):
            for axis in ("x", "y"):
                column = f"{name}.{axis}"
                out[column] = core.shift(self.data[column].tolist(), ahead)
        out.attrs["look_ahead"] = {"v_ahead": _number(v_ahead), "a_ahead": _number(a_ahead)}
        return out

    def to_csv(self, path: str | Path) -> Path:
        """Write the CSV (units in the header, ``q_ref.x [m]``, like a results CSV) and its
        JSON sidecar (:func:`sidecar_path`); return the CSV path.

        Both files are written to temporary names first and then moved into place, so a
        failure leaves no partial file behind.
        """
        path = Path(path)
        side = sidecar_path(path)
        if path.suffix.lower() == ".json":
            raise TableError(f"reference CSV path {str(path)!r} must not end in .json")
        try:
            text = json.dumps(self.metadata, indent=2, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise TableError(f"metadata is not JSON-serialisable: {exc}") from exc
        check_regular(path)
        check_regular(side)
        with atomic_outputs([path, side]) as (tmp_csv, tmp_json):
            self.data.to_csv(tmp_csv, index=False, float_format=None, lineterminator="\n",
                             header=[f"{c} [{UNITS[c]}]" for c in COLUMNS])
            tmp_json.write_text(text + "\n", encoding="utf-8")
        return path

    @classmethod
    def read_csv(cls, path: str | Path) -> ReferenceTable:
        """Read a table written by :meth:`to_csv` (the CSV and its sidecar).

        Raises
        ------
        TableError
            If a file is missing or does not have the reference-table layout.
        """
        path = Path(path)
        side = sidecar_path(path)
        for file in (path, side):
            if not file.is_file():
                raise TableError(f"reference table file {str(file)!r} does not exist")
        try:
            metadata = json.loads(side.read_text(encoding="utf-8"))
        except ValueError as exc:  # not UTF-8, or not JSON
            raise TableError(f"sidecar {str(side)!r} is not valid JSON: {exc}") from exc
        if not isinstance(metadata, dict):
            raise TableError(f"sidecar {str(side)!r} is not a {FORMAT!r} description (a JSON "
                             f"object), it is {_json_type(metadata).split(' ')[0]}")
        check_sidecar_fields(metadata, side)
        if metadata.get("format") != FORMAT:
            raise TableError(f"sidecar {str(side)!r} is not a {FORMAT!r} description")
        version = metadata.get("format_version", FORMAT_VERSION)
        if not isinstance(version, int) or isinstance(version, bool) or version > FORMAT_VERSION:
            raise TableError(f"sidecar {str(side)!r} is format version {version!r}; this version of "
                             f"contouring-fmus reads version {FORMAT_VERSION} and older")
        units = metadata.get("units")
        if not isinstance(units, dict) or core.current_units(units) != UNITS:
            raise TableError(f"sidecar {str(side)!r} gives units {units}, expected {UNITS}")
        summary = metadata.get("summary")
        expected = metadata.get("n_samples",
                                summary.get("n_samples") if isinstance(summary, dict) else None)
        table = cls.read_data(path, metadata)
        if expected is not None and expected != len(table):
            raise TableError(f"{str(path)!r} holds {len(table)} samples but its sidecar says "
                             f"{expected}: the file is cut short or was edited; copy or "
                             f"generate it again")
        stated = (metadata.get("spline") or {}).get("sample_time_s")
        if stated is not None and not math.isclose(stated, table.sample_time, rel_tol=1e-9):
            raise TableError(f"{str(path)!r} is sampled every {table.sample_time!r} s but its "
                             f"sidecar says spline.sample_time_s = {stated!r} s: the table or "
                             f"its sidecar was edited; generate it again")
        return table

    @classmethod
    def read_data(cls, path: str | Path, metadata: Mapping | None = None) -> ReferenceTable:
        """Read the CSV file of a table alone (no sidecar; e.g. the one inside an FMU).

        A plain table (no comment or blank lines, every cell a finite number pyarrow
        parses) is read by pyarrow, about 10 times faster than the standard-library core;
        any other goes through :func:`components.table.read`, which accepts the same files
        and words the errors.  Both give the same doubles (a test checks).
        """
        try:
            columns = _fast_columns(path)
            return cls.from_columns(columns if columns is not None else core.read(path),
                                    metadata)
        except TableFormatError as exc:
            raise TableError(str(exc)) from exc

    @classmethod
    def parse(cls, text: str, where: str, metadata: Mapping | None = None) -> ReferenceTable:
        """A table from the text of its CSV file; ``where`` names it in messages."""
        try:
            return cls.from_columns(core.parse(text.splitlines(), where), metadata)
        except TableFormatError as exc:
            raise TableError(str(exc)) from exc

    @classmethod
    def from_columns(cls, columns: Mapping[str, list[float]],
                     metadata: Mapping | None = None) -> ReferenceTable:
        """A table from the columns :func:`components.table.parse` returns."""
        return cls(pd.DataFrame({c: columns[c] for c in COLUMNS}, dtype=float), metadata)

    def equals(self, other: ReferenceTable) -> bool:
        """Exact equality of data and metadata."""
        return bool(self.data.equals(other.data)) and self.metadata == other.metadata


def _fast_columns(path: str | Path) -> dict[str, np.ndarray] | None:
    """The columns of a plain table file by pyarrow, or None to leave it to the core.

    None when the file is not UTF-8, holds comment or blank lines, a cell pyarrow does not
    read as a number or a value that is not finite: :func:`components.table.read` then
    reads it (or words why not).  The header and the time grid are checked by the core's
    own :func:`components.table.column_index` and :func:`components.table.time_grid`.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    where = f"reference table {str(path)!r}"
    try:
        raw = Path(path).read_bytes()
        text = raw.decode("utf-8-sig")  # a spreadsheet's byte-order mark is no part of the header
    except (OSError, UnicodeDecodeError):
        return None
    first, _, body = text.partition("\n")
    if "#" in text or not body.strip() or "\n\n" in text or "\r" in text:
        return None
    core.check_separator([first, body.partition("\n")[0]], where)
    labels = next(csv.reader([first]))
    index = core.column_index(labels, where)
    names = [f"c{i}" for i in range(len(labels))]
    try:
        table = pacsv.read_csv(
            pa.py_buffer(raw),
            read_options=pacsv.ReadOptions(skip_rows=1, column_names=names),
            convert_options=pacsv.ConvertOptions(
                column_types={n: pa.float64() for n in names}, strings_can_be_null=False,
                quoted_strings_can_be_null=False, null_values=[]))
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None
    columns = {c: table.column(index[j]).to_numpy() for j, c in enumerate(COLUMNS)}
    if any(table.column(i).null_count for i in index) or not all(
            np.isfinite(v).all() for v in columns.values()):
        return None
    _, grid = core.time_grid(columns["t"].tolist(), where)
    if grid is not None:
        columns["t"] = np.asarray(grid)
    return columns


def _number(value: float) -> int | float:
    """Whole look-ahead values as int (as they are written in sidecars)."""
    return int(value) if float(value).is_integer() else float(value)


def check_regular(path: Path) -> None:
    """Refuse an existing ``path`` that is not a regular file: the write-then-rename of
    :mod:`components.common.atomic` would replace the node itself.

    Raises
    ------
    TableError
        If ``path`` exists and is not a regular file (a device, a FIFO, a folder).
    """
    if path.exists() and not path.is_file():
        raise TableError(f"{path} exists and is not a regular file (a device, FIFO or folder): "
                         f"outputs are written as whole files; give a file name")
