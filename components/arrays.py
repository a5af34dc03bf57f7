"""The small array namespace the block equations are written against.

Each block's step is one function of ``xp`` (the namespace) and its state, parameters and
inputs: with :data:`SCALAR` (standard-library ``math``) the arguments are floats and the
block is the one the FMUs and the direct backend run; with
:data:`orchestration.engines.batch.XP` (the same names over numpy) they are numpy arrays of N
runs and the same lines step N runs at once.  A branch is written
``xp.where(condition, a, b)``: both
``a`` and ``b`` are computed (so neither may fail: divisors are made safe first) and the
one the condition picks is kept, elementwise for arrays, as ``a if condition else b``
for floats.  Conditions combine with ``&`` and ``|``, which work on bools and on boolean
arrays alike.  ``xp.any(condition)`` and ``xp.all(condition)`` let a block skip a term no
run needs (a ripple force of amplitude 0 everywhere): the result is the same, the scalar
block stays as fast as straight-line code.

Nothing here imports numpy: the FMUs carry this package (their build refuses any import
outside the standard library), so the numpy namespace lives with the batch runner.

The two namespaces round alike where the operations are IEEE basic operations (``+ - * /``,
``sqrt``, ``copysign``, ``round``); ``exp``, ``sin`` and ``hypot`` of the C library and of
numpy may differ in the last bit, which is why a batch run equals its scalar run to a
tolerance (about 1e-13 relative measured, 1e-12 tested) rather than bit for bit.
"""

from __future__ import annotations

import math
import operator
from types import ModuleType, SimpleNamespace
from typing import Any


def _where(condition: Any, a: Any, b: Any) -> Any:
    return a if condition else b


def _lerp(buffer: Any, x: Any, count: Any, mask: Any) -> Any:
    """``buffer`` (a ring of ``mask + 1`` samples, a power of two: sample ``i`` at
    ``i & mask``) at the fractional index ``x``, by linear interpolation between its two
    neighbouring samples, 0.0 for a sample not in ``0 .. count - 1``:

    .. math::

        b(x) = b_i + f\\,(b_{i+1} - b_i), \\qquad i = \\lfloor x \\rfloor,\\; f = x - i

    (``b_i`` itself where :math:`f = 0`, whatever :math:`b_{i+1}`)."""
    i = math.floor(x)
    f = x - i
    lo = buffer[i & mask] if 0 <= i < count else 0.0
    hi = buffer[(i + 1) & mask] if 0 <= i + 1 < count else 0.0
    return lo if f == 0.0 else lo + f * (hi - lo)


def _sum_left(term: Any, k: int) -> Any:
    """:math:`\\sum_{j=0}^{k-1} t(j)` added left to right from 0.0 (not :func:`math.fsum`,
    nor :func:`sum`, which Python 3.12 compensates, nor numpy's pairwise sum)."""
    total = 0.0
    for j in range(k):
        total += term(j)
    return total


def namespace(name: str, **functions: Any) -> ModuleType:
    """An array namespace: a module object holding ``functions`` under their names.

    A module rather than a plain object because the blocks call ``xp.exp(...)`` some
    thirty times a step: CPython specializes a call of a module's attribute (one
    dictionary-version check), not that of an instance attribute looked up as a method,
    which takes a full look-up each time (some 0.4 us of a 4.5 us axis step, measured).
    """
    xp = ModuleType(f"{__name__}.{name}", f"The {name} array namespace of the blocks.")
    xp.__dict__.update(name=name, **functions)
    return xp


#: Floats and the standard library: the blocks as the FMUs and the direct backend run them.
SCALAR = namespace(
    "math",
    exp=math.exp,
    sin=math.sin,
    hypot=math.hypot,
    copysign=math.copysign,
    abs=abs,
    rint=round,  # round half to even, as numpy.rint
    where=_where,
    any=operator.truth,  # of one bool: the blocks test it (cheaper to call than bool)
    all=operator.truth,
    # a buffer (Element.length, components.block): a list of floats, read and written in
    # place by index (a law that writes one sample of a ring of ~1,000 a step does not copy it)
    take=operator.getitem,  # take(buffer, i): sample i
    put=operator.setitem,  # put(buffer, i, value): sample i set, in place
    lerp=_lerp,
    sum_left=_sum_left,  # sum_left(term, k): term(0) + ... + term(k - 1), from 0.0
)


# --- the array protocol of the blocks (the batch backend's view of a block) ---------------
#
# A block class that the batch backend can step N at a time defines
#
# - ``array_state(xp, blocks, h)``: the state of N runs from N scalar blocks built (and so
#   checked) as the direct backend builds them: their derived constants stacked into arrays
#   (:func:`stack`), so a batch uses the very constants of the scalar blocks;
# - ``array_outputs(xp, state)``: the outputs now, arrays in ``OUTPUTS`` order;
# - ``array_step(xp, state, u, h)``: take the inputs ``u`` (arrays in ``INPUTS`` order) and
#   advance one step; returns ``(outputs, faults)``, the outputs in ``OUTPUTS`` order and
#   the faults as ``(mask, message)`` pairs in the order the scalar block would raise them
#   (``message(r)`` says, in the scalar block's words, why run ``r`` stopped).
#
# :class:`components.block.Block` implements it once for every block, from the block's
# declared state and its one law (``update``) called with the namespace ``xp``; the
# namespace of a batch adds to the names of :data:`SCALAR` ``asarray`` (a list of N values
# -> an array), ``isnan``, ``zeros`` (N) and ``max``/``min`` of an array.  A buffer (an
# element or a constant holding a sequence: a lap memory, a table column) is an array with
# the samples along a last axis, padded to the longest run's (``(2, N, L)`` per axis); its
# ``take``, ``put`` and ``lerp`` take an index per run (or, from ``sum_left``, per term and
# run: ``sum_left`` calls its term once with ``j`` an array of the term indices along a
# first axis, ``(K, 1, ...)``, and adds the terms left to right, those past a run's own ``k``
# as -0.0, the exact identity of a sum).  A state array
# holds its runs along its last axis: a block whose law is the same function for x and y
# (the stage, the acceleration controller: ``State.per_axis``) keeps ``(2, N)`` arrays and
# steps both axes in one call (a batch step's cost is mostly the calls, not the elements).


#: The names the array protocol adds to those of :data:`SCALAR` (a batch's namespace has both).
ARRAY_NAMES = ("asarray", "isnan", "zeros", "max", "min")


def stack(xp: Any, objects: Any, names: Any) -> SimpleNamespace:
    """A namespace of arrays: field ``f`` holds ``xp.asarray([o.f for o in objects])``.

    ``objects`` may also be a sequence of sequences of objects (both axes of N runs:
    ``[[x_0, ..., x_N-1], [y_0, ..., y_N-1]]``): the arrays are then of shape ``(2, N)``.
    """
    return SimpleNamespace(**{f: xp.asarray(padded(_field(objects, f))) for f in names})


def padded(values: Any) -> Any:
    """``values`` (nested lists, runs last) with each list of numbers (a buffer, a table
    column) padded with zeros to the longest's length: the rows of one array.  A run reads
    only its own samples (its own length is a constant, its index masked or clamped by it)."""
    if not isinstance(values, list | tuple):
        return values
    return _pad(values, max(len(row) for row in _rows(values)))


def _nested(values: Any) -> bool:
    return any(isinstance(v, list | tuple) for v in values)


def _rows(values: Any) -> Any:
    """The innermost lists of ``values`` (``values`` itself, a list of numbers)."""
    if _nested(values):
        for v in values:
            yield from _rows(v)
    else:
        yield values


def _pad(values: Any, width: int) -> Any:
    if _nested(values):
        return [_pad(v, width) for v in values]
    return [*values, *[0.0] * (width - len(values))]


def _field(objects: Any, name: str) -> list[Any]:
    return [_field(o, name) if isinstance(o, list | tuple) else getattr(o, name) for o in objects]


def where_all(xp: Any, condition: Any, a: Any, b: Any) -> Any:
    """``a`` where ``condition``, else ``b``; ``a`` itself where every run takes it."""
    return a if xp.all(condition) else xp.where(condition, a, b)


def has_array_step(block: type) -> bool:
    """The block class implements the array protocol (see above)."""
    return all(hasattr(block, m) for m in ("array_state", "array_outputs", "array_step"))
