"""The reference table: its columns, units and file format, and the look-ahead of Section 3.3.

Standard library only: this one module serves the trajectory pipeline (which wraps it
with pandas, :mod:`trajectory.table`), the reference player inside the
TrajectoryReference FMU (:mod:`components.reference`) and every reader of a table.

The format
----------
A CSV file (UTF-8, a byte-order mark accepted as spreadsheets write one) with a header row
naming the columns :data:`COLUMNS` in SI units (:data:`UNITS`), each name followed by its
unit (``q_ref.x [m]``; a bare name is read too, as older tables wrote it), then one row
per sample, values separated by commas with a point for decimals (a table saved with
``;`` and decimal commas is refused, saying so).  Columns are found by name in any order;
extra columns are ignored; blank lines and lines starting with ``#`` are skipped.  Every
value is a finite number, there are at least 2 rows, and the time column starts at 0 and
is uniform: :math:`|t_k - k T_s| \\le 4\\,\\mathrm{ulp}(k T_s) + 10^{-6} T_s` with
:math:`T_s = t_{N-1} / (N - 1)` (:data:`TIME_TOLERANCE`, wide enough for the rounding a
time column built by repeated addition accumulates: numpy's ``cumsum``, a spreadsheet's
``=A1+0.0001``, most simulators' logs).  A column within the rounding of the numbers
themselves (:data:`EXACT_TOLERANCE`) is kept as it is; one off by more (but within
:data:`TIME_TOLERANCE`) is replaced by :math:`k T_s`.  Floats are written as Python's
shortest round-trip ``repr`` and read with :func:`float`, so a write/read round trip is
exact.

The look-ahead
--------------
At sample :math:`k` the controllers of the paper read the reference position of sample
:math:`k`, the velocity one sample ahead and the acceleration two samples ahead
(Section 3.3, after Eq. 17: "position command is supplied at a current sampling time,
velocity reference command is supplied one sampling time ahead and acceleration
reference command is supplied two sampling steps ahead"); :func:`shift` is that shift
for one column (:data:`V_AHEAD`, :data:`A_AHEAD` the paper's values).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from components.common.errors import ContouringError
from components.ports import AXES

#: The reference signals and their SI units, each one column per axis (``q_ref.x`` ...).
_REFERENCES = {"q_ref": "m", "v_ref": "m/s", "a_ref": "m/s2"}
#: The columns of a reference table, in file order: time, arc length, the references.
COLUMNS = ("t", "s", *(f"{name}.{axis}" for name in _REFERENCES for axis in AXES))
#: The reference signals fed to the controllers (the player's outputs), in port order.
SIGNALS = COLUMNS[2:]
#: SI unit of every column (the unit symbols of the FMUs' ports).
UNITS = {"t": "s", "s": "m", **{f"{name}.{axis}": unit for name, unit in _REFERENCES.items()
                                for axis in AXES}}
#: Spellings older tables used, read as the current one.
OLD_UNIT_SPELLINGS = {"m/s^2": "m/s2"}
#: The paper's look-ahead (Section 3.3), samples: velocity one ahead, acceleration two.
V_AHEAD = 1
A_AHEAD = 2
#: The sample period of the paper's 10 kHz control loop (Section 5) [s]: the tables'
#: default sample time, the controllers' default step, the master's and every engine's
#: communication step (:mod:`components.catalogue` re-exports it).
SAMPLE_PERIOD = 1.0e-4
#: File name of the table inside the TrajectoryReference FMU's ``resources/``.
FILE_NAME = "reference.csv"
#: Largest deviation of a time from ``k T_s``, relative to ``T_s``, accepted (and then
#: replaced by ``k T_s``): the accumulated rounding of a time column built by repeated
#: addition. Adding 1e-4 s drifts by 4e-8 Ts in 50 511 additions (5 s), 5.7e-7 Ts in
#: 300 000 (30 s), 2e-6 Ts in 400 000: longer columns built so are refused, naming the
#: sample (write them as ``k * Ts``).
TIME_TOLERANCE = 1e-6
#: Deviation, relative to ``T_s``, within which a time column is kept as it is (beyond a
#: few ulp: the rounding of the numbers themselves).
EXACT_TOLERANCE = 1e-9
#: The UTF-8 byte-order mark some spreadsheets write first.
BOM = "\ufeff"
#: Separators a spreadsheet may save a table with instead of commas, by name.
OTHER_SEPARATORS = {";": "semicolon", "\t": "tab"}


class TableFormatError(ContouringError, ValueError):
    """A reference table cannot be read or played; the message names the file and the problem."""


def current_units(units: Mapping[str, str]) -> dict[str, str]:
    """``units`` with old spellings (``m/s^2``) replaced by the current ones (``m/s2``)."""
    return {name: OLD_UNIT_SPELLINGS.get(unit, unit) if isinstance(unit, str) else unit
            for name, unit in units.items()}


def check_times(times: Sequence[float], where: str) -> float:
    """Check a time column (starts at 0, uniform) and return its sample period [s].

    Raises
    ------
    TableFormatError
        Naming ``where`` and the first row that breaks the rule.
    """
    return time_grid(times, where)[0]


def time_grid(times: Sequence[float], where: str) -> tuple[float, list[float] | None]:
    """Check a time column and say which times to use: ``(T_s, None)`` when it is kept as
    it is (every :math:`t_k` within a few ulp plus :data:`EXACT_TOLERANCE` of
    :math:`k T_s`), ``(T_s, [k T_s ...])`` when it is within :data:`TIME_TOLERANCE` only
    (accumulated rounding) and is to be replaced by the grid.

    :math:`T_s = t_{N-1} / (N - 1)`, or, for a replaced column, that value rounded to 12
    significant digits when the whole column fits it as well (the ``1e-4`` a column built
    by adding ``1e-4`` meant, not ``0.00010000000000003103``).

    Raises
    ------
    TableFormatError
        Naming ``where`` and the first sample beyond :data:`TIME_TOLERANCE`.
    """
    if len(times) < 2:
        raise TableFormatError(f"{where} needs at least 2 rows, got {len(times)}")
    if times[0] != 0.0:
        raise TableFormatError(f"{where}: column t must start at 0 s, got {times[0]!r} s")
    period = times[-1] / (len(times) - 1)
    if not period > 0.0:
        raise TableFormatError(f"{where}: column t must increase")
    # each t_k against k Ts, allowing the rounding of the numbers themselves (a few ulp):
    # exact for tables of any length, where successive differences lose the digits of t
    # (a 600 s table at 10 kHz scatters them by 2e-13 s)
    worst, at = 0.0, 0
    for k, t in enumerate(times):
        off = abs(t - k * period) - 4.0 * math.ulp(k * period)
        if off > worst:
            worst, at = off, k
    if worst <= EXACT_TOLERANCE * period:
        return period, None
    if worst > TIME_TOLERANCE * period:
        raise TableFormatError(
            f"{where}: column t must be uniformly spaced (t_k = k Ts within {TIME_TOLERANCE:g} Ts, "
            f"Ts = {period!r} s): sample {at} is at {times[at]!r} s, not {at * period!r} s "
            f"({worst / period:.3g} Ts off)")
    rounded = float(f"{period:.12g}")
    if all(abs(t - k * rounded) <= TIME_TOLERANCE * rounded for k, t in enumerate(times)):
        period = rounded
    return period, [k * period for k in range(len(times))]


def check_separator(lines: Sequence[str], where: str) -> None:
    """Refuse, in one line that says so, a table saved with another separator than commas
    (``;`` as spreadsheets in many locales save, usually with decimal commas; or tabs).

    ``lines`` are the header line and, if there is one, the first data line.

    Raises
    ------
    TableFormatError
    """
    header = lines[0] if lines else ""
    for sep, name in OTHER_SEPARATORS.items():
        if sep in header and "," not in header.replace("\"", ""):
            data = lines[1] if len(lines) > 1 else ""
            decimal = any("," in cell for cell in data.split(sep))
            raise TableFormatError(
                f"{where}: the table is {name}-separated"
                + (" with decimal commas" if decimal else "")
                + ": expected commas between values" + (" and points for decimals" if decimal else "")
                + " (save it as CSV with ',' separators and '.' decimals)")


def column_index(labels: Sequence[str] | None, where: str) -> list[int]:
    """Where each of :data:`COLUMNS` is in the header row ``labels`` (checked units).

    Raises
    ------
    TableFormatError
        If there is no header, a column is missing or is in another unit.
    """
    if labels is None:
        raise TableFormatError(f"{where} is empty, not a numeric CSV table: expected a header "
                               f"row naming {list(COLUMNS)}")
    header = []
    for label in labels:
        # "q_ref.x [m]" as tables are written, or a bare "q_ref.x" as older ones were
        name, _, unit = label.partition(" [")
        name, unit = name.strip(), unit.strip().removesuffix("]")
        if unit and name in UNITS and OLD_UNIT_SPELLINGS.get(unit, unit) != UNITS[name]:
            raise TableFormatError(f"{where}: column {name} is in {unit}, expected {UNITS[name]}")
        header.append(name)
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise TableFormatError(f"{where} lacks column(s) {missing}; header is {header}")
    return [header.index(c) for c in COLUMNS]


def parse(lines: Iterable[str], where: str) -> dict[str, list[float]]:
    """The columns :data:`COLUMNS` of a table in CSV form (see the module docstring).

    Parameters
    ----------
    lines : iterable of str
        The file's lines.
    where : str
        What to call the table in messages (``"reference table 'ref.csv'"``).

    Returns
    -------
    dict
        Column name -> values, in :data:`COLUMNS` order; the time column checked, and
        replaced by :math:`k T_s` if it holds accumulated rounding (:func:`time_grid`).

    Raises
    ------
    TableFormatError
        If a column is missing, a value is not a finite number, or the times break the rule.
    """
    lines = list(lines)
    if lines and lines[0].startswith(BOM):  # a spreadsheet's UTF-8 byte-order mark
        lines[0] = lines[0][len(BOM):]
    kept = [line for line in lines if line.strip() and not line.lstrip().startswith("#")]
    check_separator(kept[:2], where)
    reader = csv.reader(kept)
    index = column_index(next(reader, None), where)
    columns: dict[str, list[float]] = {c: [] for c in COLUMNS}
    lists = list(columns.values())
    for line_no, record in enumerate(reader, start=2):
        try:
            values = [float(record[i]) for i in index]
        except (IndexError, ValueError) as exc:
            raise TableFormatError(f"{where}, data row {line_no}: expected numbers in columns "
                                   f"{list(COLUMNS)}, got {record}") from exc
        for name, value in zip(COLUMNS, values, strict=True):
            if not math.isfinite(value):
                raise TableFormatError(f"{where}, data row {line_no} (sample {len(lists[0])}): "
                                       f"column {name} holds {value}, not finite (every value "
                                       f"must be a finite number, no NaN or infinity)")
        for column, value in zip(lists, values, strict=True):
            column.append(value)
    _, grid = time_grid(columns["t"], where)
    if grid is not None:
        columns["t"] = grid
    return columns


def read(path: str | Path) -> dict[str, list[float]]:
    """The columns of the table file ``path`` (:func:`parse`)."""
    where = f"reference table {str(path)!r}"
    try:
        with Path(path).open(newline="", encoding="utf-8") as f:
            lines = f.readlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise TableFormatError(f"{where} cannot be read as a UTF-8 text file: {exc}") from exc
    return parse(lines, where)


def shift(column: Sequence[float], ahead: float) -> list[float]:
    """A column as fed ``ahead`` samples ahead (Section 3.3), the last value held.

    Row :math:`k` of the result is the column at row :math:`k + a` (``a = ahead``),
    clamped to the last row; a fractional ``a`` interpolates linearly between the two
    neighbouring rows, :math:`(1 - f) c_i + f c_{i+1}`, whole values pick rows exactly.

    Raises
    ------
    TableFormatError
        If ``ahead`` is not a finite number >= 0.
    """
    if isinstance(ahead, bool) or not isinstance(ahead, float | int) or not 0 <= ahead < math.inf:
        raise TableFormatError(f"look-ahead must be a finite number of samples >= 0, got {ahead!r}")
    last = len(column) - 1
    whole = math.floor(ahead)
    frac = ahead - whole
    rows = [column[min(k + whole, last)] for k in range(last + 1)]
    if not frac:
        return rows
    after = [column[min(k + whole + 1, last)] for k in range(last + 1)]
    return [(1.0 - frac) * a + frac * b for a, b in zip(rows, after, strict=True)]
