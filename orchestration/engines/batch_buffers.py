"""The buffer functions of the batch's array namespace (:data:`orchestration.engines.batch_loop.XP`).

A buffer (``components.block.Element.length``: a lap memory; a constant holding a table
column) of N runs is an array with its samples along a last axis, ``(2, N, L)`` per axis,
padded to the longest run's (:func:`components.arrays.padded`).  These are
:data:`components.arrays.SCALAR`'s ``take``, ``put``, ``lerp`` and ``sum_left`` over such
arrays, an index per run (or per term and run), the same operations in the same order, so
the same bits: ``tests/batch``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np


@functools.lru_cache(maxsize=64)
def _grid(shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """The indices of a buffer's leading axes (axis, run), to pair with a sample index."""
    return np.ix_(*(np.arange(s) for s in shape))


def take(buffer: np.ndarray, index: Any) -> np.ndarray:
    """Sample ``index`` (an int array broadcasting to the leading shape, or with leading
    term axes; a whole-valued float array, ``rint``'s, is taken as its ints) of each run's
    buffer."""
    index = np.asarray(index)
    if index.dtype.kind == "f":
        index = index.astype(np.int64)
    return buffer[(*_grid(buffer.shape[:-1]), index)]


def put(buffer: np.ndarray, index: Any, value: Any) -> None:
    """Set sample ``index`` of each run's buffer to ``value``, in place."""
    buffer[(*_grid(buffer.shape[:-1]), index)] = value


def lerp(buffer: np.ndarray, x: Any, count: Any, mask: Any) -> np.ndarray:
    """:func:`components.arrays._lerp` per run: each ring read at its fractional index."""
    i = np.floor(x).astype(np.int64)
    f = x - i
    grid = _grid(buffer.shape[:-1])
    lo = np.where((i >= 0) & (i < count), buffer[(*grid, i & mask)], 0.0)
    hi = np.where((i >= -1) & (i + 1 < count), buffer[(*grid, (i + 1) & mask)], 0.0)
    return np.where(f == 0.0, lo, lo + f * (hi - lo))


def sum_left(term: Callable[[np.ndarray], np.ndarray], k: Any) -> np.ndarray:
    """:math:`\\sum_{j<k} t(j)` per run, added left to right from 0.0 as the scalar sum.

    ``term`` is called once, ``j`` the term indices along a first axis; a run's terms
    past its own ``k`` are -0.0 (``x + (-0.0)`` is ``x``, any ``x``).  ``numpy.cumsum`` adds
    left to right (not pairwise); it starts from the first term, not 0.0, which differs
    only in the sign of a zero sum, so 0.0 is added last (``-0.0 + 0.0`` is 0.0).
    """
    k = np.asarray(k)
    j = np.arange(int(k.max())).reshape((-1,) + (1,) * k.ndim)
    terms = np.where(j < k, term(j), -0.0)
    return np.cumsum(terms, axis=0)[-1] + 0.0
