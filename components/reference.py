"""The reference player: a sampled reference table as a block with no inputs.

The controllers of the paper read, at sample :math:`k`, the reference position of
sample :math:`k`, the reference velocity one sample ahead and the reference acceleration
two samples ahead (Section 3.3, after Eq. 17: "position command is supplied at a current
sampling time, velocity reference command is supplied one sampling time ahead and
acceleration reference command is supplied two sampling steps ahead").
:class:`ReferencePlayer` plays a table with that look-ahead (``v_ahead``, ``a_ahead``
samples, 0 switches it off; a fraction interpolates linearly between two rows, exactly as
``trajectory.table.ReferenceTable.shifted`` does for the master's feed):

.. math::

    q^{ref}_k = q^{ref}(t_k), \\qquad
    \\dot q^{ref}_k = \\dot q^{ref}(t_{k + v_{ahead}}), \\qquad
    \\ddot q^{ref}_k = \\ddot q^{ref}(t_{k + a_{ahead}}),
    \\qquad k = \\mathrm{round}((t - t_0) / T_s),

where :math:`t_0` and :math:`T_s` are the table's first time and sample period.  Row
indices are clamped to the table: before the start the first row is played, past the end
the last row is held (the stage is at rest there).  It is a sampled source: the output
for a step starting at ``t`` is the row of ``t``, held over the step.

The table is the CSV file of ``trajectory.table`` (columns ``t, s, q_ref.x, q_ref.y,
v_ref.x, v_ref.y, a_ref.x, a_ref.y`` in SI units, a header row of column names).  It is
read with the :mod:`csv` module (standard library only, so the TrajectoryReference FMU
needs nothing installed): blank lines and lines starting with ``#`` are skipped, columns
are found by name in any order, and extra columns (``s``) are ignored.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from components.parameters import ParameterError, check_step, param, validate
from components.ports import Port, xy

#: The columns the player needs, in its output order (``t`` first).
TABLE_COLUMNS = ("t", "q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y", "a_ref.x", "a_ref.y")


class TableFormatError(ValueError):
    """A reference table file cannot be played; the message names the file and the problem."""


#: Largest look-ahead [samples]: the paper's loop needs 1 and 2 (Section 3.3); beyond a
#: handful of samples the controllers no longer see the motion they follow (at 1e9 the
#: velocity reference is the table's last row, zero, and e_n = e_t = 0 while the stage lags).
MAX_LOOK_AHEAD = 10.0


@dataclass(frozen=True)
class ReferenceParams:
    """Parameters of the reference player."""

    table: str = param("", "1", "path of the reference table CSV file (FMU: empty plays the "
                       "table in the FMU's resources/)")
    v_ahead: float = param(1.0, "1", "velocity look-ahead, samples (Section 3.3; 0: off; "
                           "fractions interpolate)", nonnegative=True)
    a_ahead: float = param(2.0, "1", "acceleration look-ahead, samples (Section 3.3; 0: off; "
                           "fractions interpolate)", nonnegative=True)

    def __post_init__(self) -> None:
        for name in ("v_ahead", "a_ahead"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, float | int):
                raise ParameterError(f"parameter {name!r} must be a number of samples, "
                                     f"got {value!r}")
            if value > MAX_LOOK_AHEAD:
                raise ParameterError(f"parameter {name!r} must be at most {MAX_LOOK_AHEAD:g} "
                                     f"samples, got {value!r}")
        if not isinstance(self.table, str):
            raise ParameterError(f"parameter 'table' must be a file path string, got {self.table!r}")
        validate(self)


def read_table(path: str | Path) -> tuple[list[float], list[tuple[float, ...]]]:
    """Read a reference table CSV: the times and, per row, the six reference values.

    Parameters
    ----------
    path : str or Path
        CSV file with a header row naming at least :data:`TABLE_COLUMNS`.

    Returns
    -------
    times : list of float
        Column ``t`` [s], uniformly spaced.
    rows : list of tuple
        ``(q_ref.x, q_ref.y, v_ref.x, v_ref.y, a_ref.x, a_ref.y)`` per row, SI units.

    Raises
    ------
    TableFormatError
        If the file is missing, a column is missing, a value is not a finite number, there
        are fewer than 2 rows or ``t`` is not increasing and uniformly spaced.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            lines = [line for line in f if line.strip() and not line.lstrip().startswith("#")]
    except OSError as exc:
        raise TableFormatError(f"reference table {str(path)!r} cannot be read: {exc}") from exc
    reader = csv.reader(lines)
    # names without a unit suffix: "q_ref.x [m]" (as tables are written) or "q_ref.x"
    header = [name.split(" [")[0].strip() for name in next(reader, [])]
    missing = [c for c in TABLE_COLUMNS if c not in header]
    if missing:
        raise TableFormatError(
            f"reference table {str(path)!r} lacks column(s) {missing}; header is {header}"
        )
    index = [header.index(c) for c in TABLE_COLUMNS]
    times: list[float] = []
    rows: list[tuple[float, ...]] = []
    for line_no, record in enumerate(reader, start=2):
        try:
            values = [float(record[i]) for i in index]
        except (IndexError, ValueError) as exc:
            raise TableFormatError(
                f"reference table {str(path)!r}, data row {line_no}: expected numbers in columns "
                f"{list(TABLE_COLUMNS)}, got {record}"
            ) from exc
        if not all(math.isfinite(v) for v in values):
            raise TableFormatError(
                f"reference table {str(path)!r}, data row {line_no}: value is not finite: {record}"
            )
        times.append(values[0])
        rows.append(tuple(values[1:]))
    if len(rows) < 2:
        raise TableFormatError(
            f"reference table {str(path)!r} needs at least 2 rows, got {len(rows)}"
        )
    period = (times[-1] - times[0]) / (len(times) - 1)
    if not period > 0.0:
        raise TableFormatError(f"reference table {str(path)!r}: column t must increase")
    for k in range(1, len(times)):
        if abs(times[k] - times[0] - k * period) > 1e-6 * period:
            raise TableFormatError(
                f"reference table {str(path)!r}: column t must be uniformly spaced "
                f"(period {period!r} s), row {k + 2} has t = {times[k]!r} s"
            )
    return times, rows


class ReferencePlayer:
    """Plays a reference table with the paper's look-ahead (Section 3.3), a sampled source.

    Parameters
    ----------
    params : ReferenceParams
        ``table`` names the CSV file (see :func:`read_table`).

    Ports (DESIGN.md, TrajectoryReference): no inputs; outputs ``q_ref.*`` [m],
    ``v_ref.*`` [m/s], ``a_ref.*`` [m/s2].
    """

    INPUTS: tuple[Port, ...] = ()
    OUTPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position of sample k"),
        *xy("v_ref", "m/s", "reference velocity of sample k + v_ahead"),
        *xy("a_ref", "m/s2", "reference acceleration of sample k + a_ahead"),
    )

    def __init__(self, params: ReferenceParams | None = None) -> None:
        self.params = params if params is not None else ReferenceParams()
        if not self.params.table:
            raise ParameterError("parameter 'table' must name a reference table CSV file, got ''")
        self.times, self.rows = read_table(self.params.table)
        self.t0 = self.times[0]
        self.period = (self.times[-1] - self.t0) / (len(self.times) - 1)
        self.reset()

    @property
    def duration(self) -> float:
        """Time of the last row [s]."""
        return self.times[-1]

    def reset(self) -> None:
        """Back to the first row (time ``t0``)."""
        self._n = 0
        self._y = self.values_at(self.t0)

    def values_at(self, t: float) -> list[float]:
        """Outputs (in :attr:`OUTPUTS` order) for a step starting at time ``t`` [s]."""
        k = round((t - self.t0) / self.period)
        p = self.params
        q = self._row(k, 0.0)
        v = self._row(k, p.v_ahead)
        a = self._row(k, p.a_ahead)
        return [q[0], q[1], v[2], v[3], a[4], a[5]]

    def _row(self, k: int, ahead: float) -> tuple[float, ...]:
        """Row ``k + ahead``, clamped to the table; a fractional ``ahead`` interpolates."""
        last = len(self.rows) - 1
        whole = math.floor(ahead)
        frac = ahead - whole
        i = min(max(k + whole, 0), last)
        if not frac:
            return self.rows[i]
        r0, r1 = self.rows[i], self.rows[min(i + 1, last)]
        return tuple((1.0 - frac) * a + frac * b for a, b in zip(r0, r1, strict=True))

    def step_at(self, t: float) -> list[float]:
        """Sample at time ``t`` [s]: the outputs of :meth:`values_at`, held until the next step."""
        if not math.isfinite(t):
            raise ParameterError(f"time 't' must be a finite number of seconds, got {t!r}")
        self._y = self.values_at(t)
        return self._y

    def output_values(self) -> list[float]:
        """The outputs now (before the first step: row 0)."""
        return self._y

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Port view: no inputs; the step starts at ``t0 + n h`` (integer step counter ``n``)."""
        check_step(h)
        y = self.step_at(self.t0 + self._n * h)
        self._n += 1
        return y
