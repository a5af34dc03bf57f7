"""Repetitive control: a reference player with an internal model of the lap period.

The block fills the Reference role (``docs/learning.md``): it plays the table like
:class:`components.reference.ReferencePlayer` plus a correction :math:`c` of the reference
position learned over the laps, and reads the measured position :math:`q` (the encoder's;
the Reference role is stepped first, so it sees the plant's output at :math:`t_n`).  With
the lap period :math:`N` samples (fractional allowed: the memory is read by linear
interpolation between the two neighbouring samples), the error
:math:`e_n = q_n - q^{ref}_n` against the *original* reference, a gain :math:`\\gamma`, a
lead of :math:`p` samples and a symmetric binomial FIR :math:`Q` of :math:`2m + 1` taps
over the previous lap's memory (zero phase; non-causal in time, causal in laps):

.. math::

    c_n = \\sum_{j=-m}^{m} w_j \\left[ c(n - N + j) - \\gamma\\, e(n - N + j + p) \\right],
    \\qquad w_j = \\binom{2m}{m + j} 4^{-m},

(Longman's RC with a zero-phase cut-off; before the first lap :math:`c = 0`).  The player
outputs :math:`q^{ref}_n + c_n`, the velocity :math:`\\dot q^{ref}_{n+v} + (c_{n+v+1} -
c_{n+v-1}) / 2h` and the acceleration :math:`\\ddot q^{ref}_{n+a} + (c_{n+a+1} - 2c_{n+a} +
c_{n+a-1}) / h^2` (the look-ahead of Section 3.3, whole samples), all known from the
previous lap's memory when :math:`N > m + p + a + 2`.  The FIR's response is
:math:`\\cos^{2m}(\\omega h / 2)` (:func:`q_response`).

Standard library only (it can become an FMU).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from components.parameters import ParameterError, check_step, param, validate
from components.ports import AXES, Port, xy
from components.reference import ReferencePlayer, played_columns
from components.table import SIGNALS

#: The largest FIR half-width m: the weights' 4.0 ** m is a finite double up to m = 511.
MAX_TAPS = 511
#: The outputs' signal names (q_ref, v_ref, a_ref), in the player's order.
_NAMES = tuple(dict.fromkeys(s.partition(".")[0] for s in SIGNALS))


@dataclass(frozen=True)
class RepetitiveParams:
    """Parameters of the repetitive controller."""

    table: str = param("", "1", "path of the reference table CSV file")
    lap_period: float = param(0.0, "s", "the lap period of the reference (0: the table's whole "
                              "duration is one lap, so within it the block plays the table; a "
                              "run takes it from the reference's record, refusing a reference "
                              "that is not periodic)", nonnegative=True)
    gain: float = param(1.0, "1", "learning gain gamma", nonnegative=True)
    lead: int = param(0, "1", "phase lead p of the learning filter, samples", nonnegative=True)
    taps: int = param(46, "1", "half-width m of the binomial FIR Q (2m + 1 taps; 46: -3 dB "
                      "at 276 Hz, 1 % at 1 kHz)",
                      nonnegative=True)
    v_ahead: int = param(1, "1", "velocity look-ahead, samples (Section 3.3)", nonnegative=True)
    a_ahead: int = param(2, "1", "acceleration look-ahead, samples (Section 3.3)",
                         nonnegative=True)

    def __post_init__(self) -> None:
        validate(self)
        if not 0 < self.gain <= 2:
            raise ParameterError(f"parameter 'gain' must be in (0, 2], got {self.gain!r}")
        if self.taps > MAX_TAPS:
            raise ParameterError(f"parameter 'taps' must be at most {MAX_TAPS} (4.0 ** taps a "
                                 f"finite double), got {self.taps!r}")


def binomial(m: int) -> list[float]:
    """The weights :math:`w_j = \\binom{2m}{m+j} 4^{-m}`, :math:`j = -m .. m` (sum 1)."""
    return [math.comb(2 * m, k) / 4.0 ** m for k in range(2 * m + 1)]


def q_response(m: int, omega_h: float) -> float:
    """The FIR's (real) response at :math:`\\omega h`: :math:`\\cos^{2m}(\\omega h / 2)`."""
    return math.cos(omega_h / 2.0) ** (2 * m)


class RepetitiveControl:
    """A reference player that learns a position correction over the laps (see module doc).

    Parameters
    ----------
    params : RepetitiveParams
        ``table`` names the CSV file (format of :mod:`components.table`).
    columns : mapping, optional
        The table's columns, when the caller holds the table in memory: ``table`` is not
        read then (:func:`components.reference.played_columns`, as the player takes them).

    Ports: inputs ``q.*`` [m] (the measured position, per axis); outputs as
    :class:`components.reference.ReferencePlayer` (``q_ref.*``, ``v_ref.*``, ``a_ref.*``).
    """

    INPUTS: tuple[Port, ...] = xy("q", "m", "measured position")
    OUTPUTS: tuple[Port, ...] = ReferencePlayer.OUTPUTS

    def __init__(self, params: RepetitiveParams | None = None,
                 columns: Mapping[str, Sequence[float]] | None = None) -> None:
        self.params = p = params if params is not None else RepetitiveParams()
        columns = played_columns(p.table, columns)  # in memory when handed over
        self.times = columns["t"]
        self.period = self.times[-1] / (len(self.times) - 1)
        # 0: the whole table one lap (an FMU run alone with its defaults plays its table)
        self.lap_samples = p.lap_period / self.period if p.lap_period > 0 else len(self.times)
        need = p.taps + p.lead + p.a_ahead + 3
        if self.lap_samples < need:
            raise ParameterError(f"parameter 'lap_period' must be at least {need} samples (the "
                                 f"FIR, the lead and the look-ahead within one lap), got "
                                 f"{self.lap_samples:.6g} samples")
        self.w = binomial(p.taps)
        self.columns = {name: columns[name] for name in SIGNALS}
        self.reset()

    #: Time of the last row [s] (the player's property: both keep ``times``).
    duration = ReferencePlayer.duration

    def reset(self) -> None:
        """Back to time 0 with an empty lap memory."""
        self._n = 0
        self._e: list[list[float]] = [[] for _ in AXES]  # the error of each sample seen
        self._c: list[list[float]] = [[] for _ in AXES]  # the correction of each sample decided
        self._out = self._outputs(0)

    def _row(self, name: str, k: int) -> float:
        col = self.columns[name]
        return col[min(max(k, 0), len(col) - 1)]

    @staticmethod
    def _at(values: list[float], x: float) -> float:
        """``values`` at the fractional index ``x`` (0 before the start)."""
        i = math.floor(x)
        f = x - i
        lo = values[i] if 0 <= i < len(values) else 0.0
        hi = values[i + 1] if 0 <= i + 1 < len(values) else 0.0
        return lo if f == 0.0 else lo + f * (hi - lo)

    def _correction(self, axis: int, k: int) -> float:
        """:math:`c_k`, computed once (in order) from the previous lap's memory."""
        c, e = self._c[axis], self._e[axis]
        while len(c) <= k:
            n = len(c)
            base = n - self.lap_samples - self.params.taps
            lead, g = self.params.lead, self.params.gain
            # added left to right from 0.0 (not sum(): Python 3.12 compensates a float
            # sum, 3.11 does not; this is 3.11's, on every version, as the C FMU's)
            total = 0.0
            for j, w in enumerate(self.w):
                total += w * (self._at(c, base + j) - g * self._at(e, base + j + lead))
            c.append(total)
        return c[k] if k >= 0 else 0.0

    def _outputs(self, n: int) -> list[float]:
        p, h = self.params, self.period
        out = []
        for name in _NAMES:
            for axis, a in enumerate(AXES):
                col = f"{name}.{a}"
                if name == "q_ref":
                    out.append(self._row(col, n) + self._correction(axis, n))
                elif name == "v_ref":
                    k = n + p.v_ahead
                    out.append(self._row(col, k) + (self._correction(axis, k + 1)
                                                    - self._correction(axis, k - 1)) / (2 * h))
                else:
                    k = n + p.a_ahead
                    out.append(self._row(col, k) + (self._correction(axis, k + 1)
                                                    - 2 * self._correction(axis, k)
                                                    + self._correction(axis, k - 1)) / h ** 2)
        return out  # name-major (each signal's axes in AXES order): SIGNALS' own order

    def output_values(self) -> list[float]:
        """The outputs now (before the first step: row 0, no correction)."""
        return self._out

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Record the error of sample ``n`` from ``u`` (``q.*``, in AXES order), output sample ``n``."""
        check_step(h)
        check_inputs(u)
        n = self._n
        for axis, a in enumerate(AXES):
            self._e[axis].append(u[axis] - self._row(f"q_ref.{a}", n))
        self._out = self._outputs(n)
        self._n += 1
        return self._out

    # the array protocol (components.arrays): a run's lap memory is its own (its table, its
    # lap of a fractional length, read back at its own indices), so N runs step as N of
    # these blocks, each run's outputs its scalar run's bits

    @staticmethod
    def array_state(xp: Any, blocks: Any, h: float) -> Any:
        """The state of N controllers: the ``blocks`` themselves (scalar, reset) and the
        outputs of the last step, one array of N per output."""
        blocks = list(blocks)
        return {"blocks": blocks, "out": _columns(xp, [b.output_values() for b in blocks])}

    @staticmethod
    def array_outputs(xp: Any, state: Any) -> list[Any]:
        return list(state["out"])

    @staticmethod
    def array_step(xp: Any, state: Any, u: Any, h: float) -> tuple[list[Any], list[Any]]:
        """Each run's block stepped on its column of ``u`` (``q.*``); a run whose input is
        not finite keeps its outputs and is reported (the scalar step's refusal)."""
        bad = [(x - x) != 0 for x in u]  # NaN or infinite: x - x is NaN
        rows = []
        for r, block in enumerate(state["blocks"]):
            q = [float(x[r]) for x in u]
            rows.append(block.output_values() if any(b[r] for b in bad)
                        else block.step_values(q, h))
        state["out"] = _columns(xp, rows)
        faults = [(bad[i], lambda r, a=a, x=u[i]: f"input 'q.{a}' must be finite, got {float(x[r])!r}")
                  for i, a in enumerate(AXES)]
        return list(state["out"]), faults


def check_inputs(u: Sequence[float]) -> None:
    """Refuse a step whose measured position ``u`` (``q.*``, in AXES order) is not finite,
    naming the input (the Python block's and the core's, :mod:`fmus.native.core.tables`)."""
    for axis, a in enumerate(AXES):
        if not math.isfinite(u[axis]):
            raise ParameterError(f"input 'q.{a}' must be finite, got {u[axis]!r}")


def _columns(xp: Any, rows: list[list[float]]) -> list[Any]:
    """Per-run output rows as one array of N per output."""
    return [xp.asarray(column) for column in zip(*rows, strict=True)]
