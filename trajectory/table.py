"""The reference table: what the 10 kHz controller consumes, and its file format.

A :class:`ReferenceTable` is a pandas DataFrame with one row per sample and the columns
:data:`COLUMNS` in SI units, plus a metadata dictionary (units, source image, EFD
coefficients, every generation parameter). On disk it is a CSV file of those columns and a
JSON *sidecar* next to it (``ref.csv`` -> ``ref.csv.json``). Floats are written with
Python's shortest round-trip representation and parsed back with pandas'
round-trip float parser, so a write/read round trip is exact.

The look-ahead of Section 3.3 (velocity reference one sample ahead, acceleration two) is not
baked into the table; :meth:`ReferenceTable.shifted` returns the shifted columns when the
references are fed to the controllers.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from trajectory.errors import TableError, check_nonnegative

COLUMNS = ("t", "s", "q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y", "a_ref.x", "a_ref.y")
UNITS = {
    "t": "s",
    "s": "m",
    "q_ref.x": "m",
    "q_ref.y": "m",
    "v_ref.x": "m/s",
    "v_ref.y": "m/s",
    "a_ref.x": "m/s^2",
    "a_ref.y": "m/s^2",
}
FORMAT = "contouring-fmus reference table"
FORMAT_VERSION = 1
#: Keyword arguments of :func:`pandas.read_csv` that parse floats exactly: pandas < 3 does so
#: only when asked; pandas 3 always does (and deprecates the option). Shared by every CSV
#: reader of the project.
ROUND_TRIP = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
#: The paper's look-ahead (Section 3.3): velocity one sample ahead, acceleration two.
PAPER_V_AHEAD = 1
PAPER_A_AHEAD = 2


def read_frame(source: str | Path | object) -> pd.DataFrame:
    """The numeric DataFrame of a reference CSV (a path or a binary file object), columns
    named without their units.

    The header may carry units, ``t [s]``, as :meth:`ReferenceTable.to_csv` writes it, or
    bare names as tables written before it did; a unit other than :data:`UNITS` is refused.

    Raises
    ------
    TableError
        If the file is not a numeric CSV or a column's unit is wrong.
    """
    try:
        data = pd.read_csv(source, dtype=float, **ROUND_TRIP)
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise TableError(f"not a numeric CSV table: {exc}") from exc
    names = []
    for label in data.columns:
        name, _, unit = str(label).partition(" [")
        unit = unit.removesuffix("]")
        if unit and name in UNITS and unit != UNITS[name]:
            raise TableError(f"column {name} is in {unit}, expected {UNITS[name]}")
        names.append(name.strip())
    data.columns = names
    return data


def check_time(t: np.ndarray) -> None:
    """Refuse a time column that does not start at 0 or is not ``t_k = k * Ts``.

    Each sample is compared with ``k * Ts`` (``Ts`` from the whole span), allowing the
    rounding of the numbers themselves (a few units in the last place of ``t_k``) plus
    1e-9 of a step: exact for tables of any length, where comparing successive
    differences loses the digits of ``t`` (a 1000 s table at 10 kHz has ``t`` to 1e-13 s,
    ``1e-9 * Ts``).

    Raises
    ------
    TableError
        Naming the first sample off the grid.
    """
    n = len(t)
    if t[0] != 0.0:
        raise TableError(f"column t must start at 0 s, starts at {t[0]!r} s")
    ts = t[-1] / (n - 1)
    if not ts > 0:
        raise TableError("column t must increase")
    grid = np.arange(n) * ts
    off = np.abs(t - grid) > 4 * np.spacing(grid) + 1e-9 * ts
    if off.any():
        k = int(np.argmax(off))
        raise TableError(f"column t must be equally spaced (t_k = k Ts, Ts = {ts!r} s): sample {k} "
                         f"is at {t[k]!r} s, not {grid[k]!r} s")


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
        check_time(values[:, 0])
        self.data = data.astype(float).reset_index(drop=True)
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

    def array(self, name: str) -> np.ndarray:
        """``(N, 2)`` array of ``q_ref``, ``v_ref`` or ``a_ref``."""
        if name not in ("q_ref", "v_ref", "a_ref"):
            raise TableError(f"array name must be q_ref, v_ref or a_ref, got {name!r}")
        return self.data[[f"{name}.x", f"{name}.y"]].to_numpy()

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
        last = len(out) - 1
        index = np.arange(len(out))
        for name, ahead in (("v_ref", v_ahead), ("a_ref", a_ahead)):
            whole = int(np.floor(ahead))
            frac = ahead - whole
            rows = np.minimum(index + whole, last)
            after = np.minimum(rows + 1, last)
            for axis in ("x", "y"):
                column = f"{name}.{axis}"
                values = self.data[column].to_numpy()
                shifted = values[rows]
                if frac:
                    shifted = (1.0 - frac) * shifted + frac * values[after]
                out[column] = shifted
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
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp_csv = temp_beside(path)
        tmp_json = temp_beside(side)
        try:
            self.data.to_csv(tmp_csv, index=False, float_format=None, lineterminator="\n",
                             header=[f"{c} [{UNITS[c]}]" for c in COLUMNS])
            tmp_json.write_text(text + "\n", encoding="utf-8")
            os.replace(tmp_csv, path)
            os.replace(tmp_json, side)
        finally:
            for tmp in (tmp_csv, tmp_json):
                tmp.unlink(missing_ok=True)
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
        if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
            raise TableError(f"sidecar {str(side)!r} is not a {FORMAT!r} description")
        try:
            data = read_frame(path)
        except TableError as exc:
            raise TableError(f"{str(path)!r}: {exc}") from exc
        if metadata.get("units") != UNITS:
            raise TableError(f"sidecar {str(side)!r} gives units {metadata.get('units')}, "
                             f"expected {UNITS}")
        expected = metadata.get("n_samples", metadata.get("summary", {}).get("n_samples"))
        if expected is not None and expected != len(data):
            raise TableError(f"{str(path)!r} holds {len(data)} samples but its sidecar says "
                             f"{expected}: the file is cut short or was edited; copy or "
                             f"generate it again")
        try:
            return cls(data, metadata)
        except TableError as exc:
            raise TableError(f"reference table {str(path)!r}: {exc}") from exc

    def equals(self, other: ReferenceTable) -> bool:
        """Exact equality of data and metadata."""
        return bool(self.data.equals(other.data)) and self.metadata == other.metadata


def _number(value: float) -> int | float:
    """Whole look-ahead values as int (as they are written in sidecars)."""
    return int(value) if float(value).is_integer() else float(value)


def temp_beside(path: Path) -> Path:
    """A temporary file beside ``path``, mode 0644 like any file the user writes (mkstemp
    makes it 0600).  (``trajectory`` imports nothing of the project, so it does not use
    ``orchestration.atomic``.)"""
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    os.chmod(name, 0o644)
    return Path(name)
