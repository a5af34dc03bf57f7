"""The reference player: a sampled reference table as a block with no inputs.

The controllers of the paper read, at sample :math:`k`, the reference position of
sample :math:`k`, the reference velocity one sample ahead and the reference acceleration
two samples ahead (Section 3.3, after Eq. 17: "position command is supplied at a current
sampling time, velocity reference command is supplied one sampling time ahead and
acceleration reference command is supplied two sampling steps ahead").
:class:`ReferencePlayer` plays a table with that look-ahead (``v_ahead``, ``a_ahead``
samples, 0 switches it off; a fraction interpolates linearly between two rows):

.. math::

    q^{ref}_k = q^{ref}(t_k), \\qquad
    \\dot q^{ref}_k = \\dot q^{ref}(t_{k + v_{ahead}}), \\qquad
    \\ddot q^{ref}_k = \\ddot q^{ref}(t_{k + a_{ahead}}),
    \\qquad k = \\mathrm{round}(t / T_s),

where :math:`T_s` is the table's sample period (its times start at :math:`t_0 = 0`).  Row
indices are clamped to the table: before the start the first row is played, past the end
the last row is held (the stage is at rest there).  It is a sampled source: the output
for a step starting at ``t`` is the row of ``t``, held over the step.

The table is the file format of :mod:`components.table` (columns ``t, s, q_ref.*,
v_ref.*, a_ref.*`` in SI units), read with the standard library only, so the
TrajectoryReference FMU needs nothing installed; the look-ahead is
:func:`components.table.shift`, the same function the master's feed uses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from components import table as reference_table
from components.arrays import SCALAR
from components.block import Block, Element, State
from components.parameters import ParameterError, param, validate
from components.ports import Port, xy
from components.table import A_AHEAD, SIGNALS, UNITS, V_AHEAD

#: Largest look-ahead [samples]: the paper's loop needs 1 and 2 (Section 3.3); beyond a
#: handful of samples the controllers no longer see the motion they follow (at 1e9 the
#: velocity reference is the table's last row, zero, and e_n = e_t = 0 while the stage lags).
MAX_LOOK_AHEAD = 10.0


@dataclass(frozen=True)
class ReferenceParams:
    """Parameters of the reference player."""

    table: str = param("", "1", "path of the reference table CSV file (FMU: empty plays the "
                       "table in the FMU's resources/)")
    v_ahead: float = param(float(V_AHEAD), "1", "velocity look-ahead, samples (Section 3.3; 0: off; "
                           "fractions interpolate)", nonnegative=True)
    a_ahead: float = param(float(A_AHEAD), "1", "acceleration look-ahead, samples (Section 3.3; 0: off; "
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


#: The outputs' element names (``q_ref``, ``v_ref``, ``a_ref``) and the constants holding
#: each output's column (``q_ref_x`` ...), in SIGNALS' order.
_OUTPUT_NAMES = tuple(dict.fromkeys(name.partition(".")[0] for name in SIGNALS))
_COLUMNS = tuple(name.replace(".", "_") for name in SIGNALS)


def played_columns(table: str, columns: Mapping[str, Sequence[float]] | None = None
                   ) -> Mapping[str, Sequence[float]]:
    """The columns a block that plays a table plays: ``columns`` when the caller hands the
    table over in memory, else those of the file ``table`` names (:func:`components.table.read`).

    The one way in for every such block (:class:`ReferencePlayer`,
    :class:`components.learning.RepetitiveControl`): an engine that holds the run's table
    passes its columns (``{"t": [...], "q_ref.x": [...], ...}``, floats, as the file gives
    them), so nothing is written or read between; the FMUs read their file.

    Parameters
    ----------
    table : str
        The block's ``table`` parameter, the path of a table CSV file (not read when
        ``columns`` is given).
    columns : mapping, optional
        The table's columns by name.

    Returns
    -------
    mapping
        ``columns``, or the file's columns.

    Raises
    ------
    ParameterError
        If neither is given (``table`` empty).
    TableFormatError
        If the file cannot be read as a reference table.
    """
    if columns is not None:
        return columns
    if not table:
        raise ParameterError("parameter 'table' must name a reference table CSV file, got ''")
    return reference_table.read(table)


class ReferencePlayer(Block):
    r"""Plays a reference table with the paper's look-ahead (Section 3.3), a sampled source.

    A :class:`components.block.Block`: its state is the step counter ``n`` and the outputs
    of the step (:attr:`STATE`), its law (:meth:`update`) plays row :math:`k =
    \mathrm{round}(n h / T_s)` of the table's columns with the look-ahead applied (the
    constants, one sequence per output), and the generic adapters step it.

    Parameters
    ----------
    params : ReferenceParams
        ``table`` names the CSV file (format of :mod:`components.table`).
    columns : mapping, optional
        The table's columns (:func:`components.table.read`'s), when the caller holds the
        table in memory: ``table`` is not read then.

    Ports (DESIGN.md, TrajectoryReference): no inputs; outputs ``q_ref.*`` [m],
    ``v_ref.*`` [m/s], ``a_ref.*`` [m/s2].
    """

    PARAMS = ReferenceParams
    INPUTS: tuple[Port, ...] = ()
    OUTPUTS: tuple[Port, ...] = tuple(
        port
        for name, meaning in zip(SIGNALS[::2], (
            "reference position of sample k",
            "reference velocity of sample k + v_ahead",
            "reference acceleration of sample k + a_ahead",
        ), strict=True)
        for port in xy(name.partition(".")[0], UNITS[name], meaning)
    )
    STATE = State(
        (Element("q_ref", "m", "reference position played", axes=True, memory=False),
         Element("v_ref", "m/s", "reference velocity played (v_ahead rows ahead)", axes=True,
                 memory=False),
         Element("a_ref", "m/s2", "reference acceleration played (a_ahead rows ahead)",
                 axes=True, memory=False),
         Element("n", "1", "steps taken: the step now starts at n h", integer=True)),
        outputs=tuple(_OUTPUT_NAMES))
    #: The constants a batch stacks: a column per output (the look-ahead applied), the
    #: table's sample period and its last row.
    CONSTANTS = (*_COLUMNS, "period", "last")

    def __init__(self, params: ReferenceParams | None = None,
                 columns: Mapping[str, Sequence[float]] | None = None) -> None:
        p = params if params is not None else ReferenceParams()
        columns = played_columns(p.table, columns)
        self.times = columns["t"]
        self.period = self.times[-1] / (len(self.times) - 1)
        aheads = {"q_ref": 0, "v_ref": p.v_ahead, "a_ref": p.a_ahead}
        #: The outputs' columns: the table's, with the look-ahead applied.
        self.fed = [reference_table.shift(columns[name], aheads[name.partition(".")[0]])
                    for name in SIGNALS]
        super().__init__(p)

    @property
    def duration(self) -> float:
        """Time of the last row [s]."""
        return self.times[-1]

    def constants(self, params: ReferenceParams) -> SimpleNamespace:
        """The columns played (look-ahead applied), the sample period and the last row."""
        return SimpleNamespace(**dict(zip(_COLUMNS, self.fed, strict=True)),
                               period=self.period, last=len(self.times) - 1)

    def start(self, c: SimpleNamespace) -> tuple[Any, ...]:
        """Row 0 (time 0), no step taken."""
        return (*_rows_at(SCALAR, c, 0.0), 0)

    @staticmethod
    def update(xp: Any, c: Any, x: Sequence[Any], u: Sequence[Any], h: float
               ) -> tuple[Any, ...]:
        """The row of the step starting at :math:`t = n h`, held over the step."""
        n = x[-1]
        return (*_rows_at(xp, c, n * h), n + 1)

    def values_at(self, t: float) -> list[float]:
        """Outputs (in :attr:`OUTPUTS` order) for a step starting at time ``t`` [s]."""
        return list(_rows_at(SCALAR, self.c, t))

    def step_at(self, t: float) -> list[float]:
        """Sample at time ``t`` [s] (the FMU's doStep at its communication point): the
        outputs of :meth:`values_at`, held until the next step; the counter is left."""
        if not math.isfinite(t):
            raise ParameterError(f"time 't' must be a finite number of seconds, got {t!r}")
        self.x = (*_rows_at(SCALAR, self.c, t), self.x[-1])
        return self.output_values()


def clamped_row(xp: Any, k: Any, last: Any) -> Any:
    """Row ``k`` of a table of rows ``0 .. last``, clamped to it (before the start the first
    row, past the end the last): the row a block that plays a table reads."""
    return xp.where(k < 0, 0, xp.where(k > last, last, k))


def _rows_at(xp: Any, c: Any, t: Any) -> tuple[Any, ...]:
    r"""The outputs of row :math:`k = \mathrm{round}(t / T_s)` of the columns played,
    clamped to the table (:func:`clamped_row`)."""
    k = clamped_row(xp, xp.rint(t / c.period), c.last)
    return tuple(xp.take(getattr(c, name), k) for name in _COLUMNS)
