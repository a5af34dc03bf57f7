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

The block is a :class:`components.block.Block`: its law (:meth:`RepetitiveControl.update`)
is written once over the array namespace and stepped by the generic scalar and array
adapters.  Its lap memory is two *buffers* of its declared state (``Element.length``), the
error and the correction of each axis, each a ring of :math:`R` samples (sample :math:`i`
at :math:`i \\,\\&\\, (R - 1)`, :math:`R` the power of two at or above
:math:`\\max(\\lceil N \\rceil + m, A + 2) + 1`, :math:`A` the larger look-ahead): a step
reads nothing older (``fmus/native/fmi/repetitive.c``, the C of the same law, explains
why), so the memory is bounded (made at build: four lists of :math:`R` floats, where the
lists of every sample seen grew with the run before; the native FMU refuses
:math:`R > 2^{22}`) and a step writes one sample of each ring in place.  Each
step computes the one new correction :math:`c_{n + A + 1}` (those up to :math:`A + 1`,
decided before any error is recorded, are 0).  A non-finite ``q`` is refused (the fault
of the probe ``q``, within the largest double).

Standard library only (it can become an FMU).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from components.arrays import SCALAR
from components.block import Block, Element, Fault, State
from components.parameters import ParameterError, param, validate
from components.ports import AXES, Port, xy
from components.reference import ReferencePlayer, clamped_row, played_columns
from components.table import SIGNALS

#: The largest FIR half-width m: the weights' 4.0 ** m is a finite double up to m = 511.
MAX_TAPS = 511
#: The most samples a lap memory's ring may hold (four rings of doubles: 128 MiB; a lap of 7
#: minutes at 10 kHz), the native FMU's bound too (``fmus/native/fmi/repetitive.c``).
MAX_RING = 4194304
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


class RepetitiveControl(Block):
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

    PARAMS = RepetitiveParams
    INPUTS: tuple[Port, ...] = xy("q", "m", "measured position")
    OUTPUTS: tuple[Port, ...] = ReferencePlayer.OUTPUTS
    STATE = State(
        (Element("e", "m", "error q - q_ref of the recent samples (a ring)", axes=True,
                 length="ring"),
         Element("c", "m", "correction of the recent samples decided (a ring)", axes=True,
                 length="ring"),
         Element("q", "m", "measured position read (finite, or the step is refused)",
                 axes=True, memory=False),
         Element("q_ref", "m", "reference position of sample n, corrected", axes=True,
                 memory=False),
         Element("v_ref", "m/s", "reference velocity of sample n + v_ahead, corrected",
                 axes=True, memory=False),
         Element("a_ref", "m/s2", "reference acceleration of sample n + a_ahead, corrected",
                 axes=True, memory=False),
         Element("n", "1", "steps taken: the sample played", integer=True)),
        outputs=_NAMES,
        faults=(Fault("q", lambda axis, x, c: not_finite(axis, x[2]), within="finite",
                      error=ParameterError),),
        per_axis=True,
    )
    CONSTANTS = ("q", "v", "a", "last", "lap", "m", "taps", "w", "lead", "gain", "v_ahead",
                 "a_ahead", "ahead", "two_h", "h_squared", "ring", "mask", "finite")

    def __init__(self, params: RepetitiveParams | None = None,
                 columns: Mapping[str, Sequence[float]] | None = None) -> None:
        p = params if params is not None else RepetitiveParams()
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
        # the ring: R >= max(ceil(N) + m, A + 2) + 1 samples (repetitive.c says why), a power
        # of two, refused beyond MAX_RING before any memory is taken
        ring = max(math.ceil(self.lap_samples) + p.taps, max(p.v_ahead, p.a_ahead) + 2) + 1
        if ring > MAX_RING:
            raise ParameterError(f"parameter 'lap_period' with taps and look-ahead needs a lap "
                                 f"memory of {ring} samples, more than the {MAX_RING} a ring "
                                 f"holds (a lap of {MAX_RING * self.period:.6g} s)")
        self.ring = 1 << (ring - 1).bit_length()  # the power of two at or above
        self.w = binomial(p.taps)
        self.columns = {name: columns[name] for name in SIGNALS}
        super().__init__(p)

    #: Time of the last row [s] (the player's property: both keep ``times``).
    duration = ReferencePlayer.duration

    def constants(self, params: RepetitiveParams) -> list[SimpleNamespace]:
        """Per axis: its table columns, the lap, the FIR and the ring's length and mask."""
        p, h = params, self.period
        ahead, ring = max(p.v_ahead, p.a_ahead), self.ring
        return [SimpleNamespace(
            q=self.columns[f"q_ref.{a}"], v=self.columns[f"v_ref.{a}"],
            a=self.columns[f"a_ref.{a}"], last=len(self.times) - 1, lap=self.lap_samples,
            m=p.taps, taps=len(self.w), w=self.w, lead=p.lead, gain=p.gain, v_ahead=p.v_ahead,
            a_ahead=p.a_ahead, ahead=ahead, two_h=2 * h, h_squared=h ** 2, ring=ring,
            mask=ring - 1, finite=sys.float_info.max) for a in AXES]

    def start(self, c: SimpleNamespace) -> tuple[Any, ...]:
        """No error recorded, every correction 0, the outputs of sample 0."""
        correction = [0.0] * c.ring
        return ([0.0] * c.ring, correction, 0.0, *_outputs(SCALAR, c, correction, 0), 0)

    @staticmethod
    def update(xp: Any, c: Any, x: Sequence[Any], u: Sequence[Any], h: float
               ) -> tuple[Any, ...]:
        """Record :math:`e_n`, decide :math:`c_{n + A + 1}` (the module docstring's sum,
        added left to right from 0.0, as the C), output sample :math:`n`.  The rings are
        written in place: a step refused after it (a non-finite ``q.y`` once axis x has
        stepped) leaves only the samples :math:`e_n`, :math:`c_{n+A+1}` written, which no
        step reads before it writes them again."""
        e, cr, _, _, _, _, n = x
        q = u[0]
        xp.put(e, n & c.mask, q - _row(xp, c.q, n, c.last))
        k = n + c.ahead + 1
        base = k - c.lap - c.m
        take, lerp, w, mask, gain, lead, known = xp.take, xp.lerp, c.w, c.mask, c.gain, c.lead, n + 1

        def term(j: Any) -> Any:  # 2m + 1 calls a scalar step: its names looked up once
            t = base + j
            return take(w, j) * (lerp(cr, t, k, mask) - gain * lerp(e, t + lead, known, mask))

        slot = k & c.mask  # decided before any error was recorded (n = 0): 0, kept
        xp.put(cr, slot, xp.where(n > 0, xp.sum_left(term, c.taps), xp.take(cr, slot)))
        return (e, cr, q, *_outputs(xp, c, cr, n), n + 1)


def _row(xp: Any, column: Any, k: Any, last: Any) -> Any:
    """Row ``k`` of a table column, clamped to the table (rows ``0 .. last``)."""
    return xp.take(column, clamped_row(xp, k, last))


def _outputs(xp: Any, c: Any, cr: Any, n: Any) -> tuple[Any, Any, Any]:
    """``q_ref``, ``v_ref``, ``a_ref`` of sample ``n`` of one axis (the correction ring ``cr``
    holds every :math:`c_k` they read)."""
    def corr(k: Any) -> Any:
        return xp.where(k >= 0, xp.take(cr, k & c.mask), 0.0)

    v, a = n + c.v_ahead, n + c.a_ahead
    return (_row(xp, c.q, n, c.last) + corr(n),
            _row(xp, c.v, v, c.last) + (corr(v + 1) - corr(v - 1)) / c.two_h,
            _row(xp, c.a, a, c.last) + (corr(a + 1) - 2 * corr(a) + corr(a - 1)) / c.h_squared)


def not_finite(axis: str, value: float) -> str:
    """Why a step with the measured position ``value`` of ``axis`` is refused (the block's
    fault, and the core's C of it: :mod:`fmus.native.core.tables`)."""
    return f"input 'q.{axis}' must be finite, got {value!r}"
