"""The table blocks on the core: RepetitiveControl's C stepped in-process.

:class:`components.learning.RepetitiveControl` keeps a lap memory whose length its
parameters set (buffers of its declared state), so it has no ``BlockInfo`` of the core (a
fixed flat state, :data:`fmus.native.layout.STATES`); its C is its
native FMU's own (``fmus/native/fmi/repetitive.c``, bit for bit the Python block's:
``tests/native/test_fmu_repetitive.py``), which the core's library carries too
(:data:`fmus.native.core.TABLE_BLOCKS`).  :class:`NativeRepetitive` is that C behind the
Python block's port view (``output_values()``, ``step_values(u, h)``), taking the table's
columns in memory, so the direct backend and the batch step it in C with the Python
block's bits, its refusals and its messages.  Its array protocol (the batch calls the
protocol of the blocks' class) steps each run's C by that view: a run's C step costs about
what the Python array adapter's step of all the runs costs in numpy calls, so up to some
tens of runs this is the faster (20 runs of the 5-lap circle: 1.8 s).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping, Sequence
from typing import Any

from components.learning import RepetitiveControl, RepetitiveParams, not_finite
from components.parameters import ParameterError, check_step
from components.ports import AXES
from components.reference import played_columns
from components.table import COLUMNS  # t, s, then SIGNALS': the C table's order (table.h)


def bind(lib: Any) -> None:
    """Declare the table blocks' functions of the loaded library ``lib``."""
    lib.repetitive_load_columns.restype = ctypes.c_void_p
    lib.repetitive_load_columns.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p,
                                            ctypes.c_char_p, ctypes.c_size_t]
    lib.repetitive_unload.restype = None
    lib.repetitive_unload.argtypes = [ctypes.c_void_p]
    lib.repetitive_outputs.restype = None
    lib.repetitive_outputs.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.repetitive_step.restype = None
    lib.repetitive_step.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double,
                                    ctypes.c_void_p]


class NativeRepetitive:
    """:class:`components.learning.RepetitiveControl` in C, the same constructor and port
    view, and an array protocol stepping each run's C by that view.

    Parameters
    ----------
    core : fmus.native.core.Core
        The loaded core.
    params : RepetitiveParams, optional
    columns : mapping, optional
        The table's columns in memory, else the file ``params.table`` is read
        (:func:`components.reference.played_columns`, as the Python block).

    Raises
    ------
    ParameterError
        As the Python block: a table that cannot be played, a lap too short for the FIR,
        and (the C's own bound) a lap memory beyond 4,194,304 samples a ring.
    """

    INPUTS = RepetitiveControl.INPUTS
    OUTPUTS = RepetitiveControl.OUTPUTS

    def __init__(self, core: Any, params: RepetitiveParams | None = None,
                 columns: Mapping[str, Sequence[float]] | None = None) -> None:
        from fmus.native.core import MESSAGE_LENGTH
        from fmus.native.layout import layout

        self.params = p = params if params is not None else RepetitiveParams()
        table = played_columns(p.table, columns)
        self.times = table["t"]
        self._lib = core.lib
        rows = len(self.times)
        data = [(ctypes.c_double * rows)(*table[name]) for name in COLUMNS]
        pointers = (ctypes.c_void_p * len(data))(*(ctypes.addressof(d) for d in data))
        values = [float(getattr(p, q.name)) for q in layout("RepetitiveControl").parameters]
        message = ctypes.create_string_buffer(MESSAGE_LENGTH)
        self._rc = self._lib.repetitive_load_columns(
            rows, pointers, (ctypes.c_double * len(values))(*values), message, MESSAGE_LENGTH)
        if not self._rc:
            raise ParameterError(message.value.decode())
        self._h: float | None = None  # the step size last checked
        self._u = (ctypes.c_double * 2)()
        self._y = (ctypes.c_double * 6)()
        self._lib.repetitive_outputs(self._rc, self._y)
        self._out = list(self._y)

    #: Time of the last row [s] (the Python block's property).
    duration = RepetitiveControl.duration

    def output_values(self) -> list[float]:
        """The outputs now (before the first step: row 0, no correction)."""
        return self._out

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Record the error of sample ``n`` from ``u`` (``q.*``), output sample ``n``: the
        Python block's step, its refusals first."""
        if h != self._h:  # checked once per step size, as the Block adapter does
            self._h = check_step(h)
        for axis, a in enumerate(AXES):
            if not math.isfinite(u[axis]):
                raise ParameterError(not_finite(a, u[axis]))
        self._u[0], self._u[1] = u[0], u[1]
        self._lib.repetitive_step(self._rc, self._u, h, self._y)
        self._out = list(self._y)
        return self._out

    # the array protocol (components.arrays): N runs as N of these, each its own C

    @staticmethod
    def array_state(xp: Any, blocks: Any, h: float) -> Any:
        """The ``blocks`` themselves (at rest) and their outputs, one array of N per output."""
        blocks = list(blocks)
        return {"blocks": blocks, "out": _columns(xp, [b.output_values() for b in blocks])}

    @staticmethod
    def array_outputs(xp: Any, state: Any) -> list[Any]:
        return list(state["out"])

    @staticmethod
    def array_step(xp: Any, state: Any, u: Any, h: float) -> tuple[list[Any], list[Any]]:
        """Each run's C stepped on its column of ``u`` (``q.*``); a run whose input is not
        finite keeps its outputs and is reported (the scalar step's refusal)."""
        bad = [(x - x) != 0 for x in u]  # NaN or infinite: x - x is NaN
        rows = []
        for r, block in enumerate(state["blocks"]):
            q = [float(x[r]) for x in u]
            rows.append(block.output_values() if any(b[r] for b in bad)
                        else block.step_values(q, h))
        state["out"] = _columns(xp, rows)
        faults = [(bad[i], lambda r, a=a, x=u[i]: not_finite(a, float(x[r])))
                  for i, a in enumerate(AXES)]
        return list(state["out"]), faults

    def __del__(self) -> None:
        rc, self._rc = getattr(self, "_rc", None), None
        if rc:
            self._lib.repetitive_unload(rc)


def _columns(xp: Any, rows: list[list[float]]) -> list[Any]:
    """Per-run output rows as one array of N per output."""
    return [xp.asarray(column) for column in zip(*rows, strict=True)]
