"""The batch's running metrics in C (``fmus/native/core/metrics.c``): what
:class:`orchestration.engines.batch_metrics.BatchMetrics` accumulates, the same operations in
the same order, so the same bits, without a numpy temporary per signal and step.

- :class:`CorePath`: :class:`orchestration.results.metrics.PathDistance`'s paths and their
  k-d trees in C.  The nearest vertex is the one of least squared distance, as scipy's
  cKDTree finds it (its sum, the same value); where two vertices are equally near, the
  choice is the tree's own, so those points (none in the tests' and studies' runs, but
  possible: a path that passes the same sample twice) are measured at the vertex scipy
  picks.  Each run's last nearest vertex is its next first guess.
- :class:`CoreSums`: the per-run sums, maxima, saturated steps and reversal peaks, over the
  arrays :class:`BatchMetrics` reads its metrics from.

Used whenever the core is built (the metrics are no block: ``CONTOURING_CORE=python`` keeps
them on numpy, for checking); ``tests/batch/test_batch_metrics_core.py`` holds the two to
the bit.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from typing import Any

import numpy as np

from orchestration.results.metrics import PathDistance

_P = ctypes.c_void_p
_L = ctypes.c_long


class _CorePath(ctypes.Structure):
    _fields_ = [("n_paths", _L), ("start", _P), ("count", _P), ("last", _P), ("px", _P),
                ("py", _P), ("kappa", _P), ("perm", _P), ("dim", _P), ("tx", _P), ("ty", _P)]


class _CoreMetrics(ctypes.Structure):
    _fields_ = [("n_runs", _L), ("n_axes", _L), ("um", ctypes.c_double), ("which", _P),
                ("column", _P), ("sum_abs", _P), ("sum_sq", _P), ("max_abs", _P),
                ("saturated", _P), ("limit", _P), ("win_off", _P), ("win_lo", _P),
                ("win_hi", _P), ("peak_off", _P), ("members", _P), ("peak", _P)]


def _rows_of(a: np.ndarray, itemsize: int = 8) -> bool:
    """``a`` is (steps, runs) with each row's runs adjacent."""
    return a.ndim == 2 and (a.strides[1] == itemsize or a.shape[1] <= 1)


def _ptr(a: np.ndarray | None) -> Any:
    return None if a is None else ctypes.c_void_p(a.ctypes.data)


def _longs(values: Any) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.int64)


def _bind(lib: Any) -> Any:
    if not getattr(lib, "_metrics_bound", False):
        lib.core_path_tree.restype = None
        lib.core_path_tree.argtypes = [_P]
        lib.core_path_distance.restype = _L
        lib.core_path_distance.argtypes = [_P, _L, _L, _P, _P, _L, _P, _P, _P, _L, _P, _P]
        lib.core_path_signed_at.restype = None
        lib.core_path_signed_at.argtypes = [_P, _L, _P, _P, _P, _P, _P]
        lib.core_metrics_add.restype = None
        lib.core_metrics_add.argtypes = [_P, _L, _L, _P, _P, _P, _P, _L]
        lib._metrics_bound = True
    return lib


_CORE: list[Any] = []


def metrics_core() -> Any:
    """The loaded core for the metrics, or None: numpy (``CONTOURING_CORE=python``, or no
    core that builds; the backends say so themselves)."""
    from fmus.native.core import NativeCoreError, chosen, load

    if chosen() == "python":
        return None
    if not _CORE:
        try:
            _CORE.append(load())
        except NativeCoreError:
            _CORE.append(None)
    return _CORE[0]


class CorePath:
    """The paths of a :class:`PathDistance` with their k-d trees in C."""

    def __init__(self, core: Any, distance: PathDistance) -> None:
        self.lib = _bind(core.lib)
        self.distance = distance
        self.start = _longs(distance.start)
        self.last = _longs(distance.last)
        self.count = _longs(distance.last - distance.start + 2)
        self.px, self.py, self.kappa = (np.ascontiguousarray(a, dtype=np.float64)
                                        for a in (distance.px, distance.py, distance.kappa))
        self.perm = np.empty(len(self.px), dtype=np.int64)
        self.dim = np.zeros(len(self.px), dtype=np.uint8)
        self.tx, self.ty = np.empty(len(self.px)), np.empty(len(self.px))
        self.struct = _CorePath(len(self.start), *(_ptr(a) for a in (
            self.start, self.count, self.last, self.px, self.py, self.kappa, self.perm,
            self.dim, self.tx, self.ty)))
        self.lib.core_path_tree(ctypes.byref(self.struct))

    def measure(self, x: np.ndarray, y: np.ndarray, which: np.ndarray, hint: np.ndarray | None,
                alive: np.ndarray | None, out: np.ndarray, ties: np.ndarray) -> np.ndarray:
        """The signed distance of the points ``(x, y)``, arrays ``(steps, runs)`` (rows may be
        strided alike; ``x`` and ``y`` share their row stride), run ``r`` to its path
        ``which[r]`` (int64), into ``out`` (contiguous ``(steps, runs)``); a dead point
        (``alive`` False) gives 0.  ``ties`` (int64, ``steps * runs``) is the work array of
        the points two vertices are equally near, measured at scipy's pick."""
        steps, runs = x.shape
        if x.strides != y.strides or not _rows_of(x) or out.shape != (steps, runs):
            raise ValueError("x and y must be (steps, runs) rows of doubles with one stride")
        stride = x.strides[0] // 8
        alive_stride = 0 if alive is None else alive.strides[0]
        n = self.lib.core_path_distance(ctypes.byref(self.struct), steps, runs, _ptr(x), _ptr(y),
                                        stride, _ptr(which), _ptr(hint), _ptr(alive),
                                        alive_stride, _ptr(out), _ptr(ties))
        if n:
            flat = ties[:n]
            b, r = np.divmod(flat, runs)
            px, py, w = (np.ascontiguousarray(a) for a in (x[b, r], y[b, r], which[r]))
            k = _longs(self.distance.nearest(px, py, w))
            got = np.empty(n)
            self.lib.core_path_signed_at(ctypes.byref(self.struct), n, _ptr(px), _ptr(py),
                                         _ptr(_longs(w)), _ptr(k), _ptr(got))
            out.reshape(-1)[flat] = got
        return out


class CoreSums:
    """The per-run accumulation of :class:`BatchMetrics` in C, over its own arrays.

    ``sums`` is ``(sum_abs, sum_sq, max_abs)``, each ``(3, runs)`` (e_n, e_t, e_contour),
    ``saturated`` ``(runs,)``, ``limit`` ``(axes, runs)``; ``windows_lo``/``windows_hi``
    each reference's reversal windows, ``peak`` one flat array holding reference ``i``'s
    ``(windows, members[i])`` table at ``peak_off[i]``."""

    def __init__(self, core: Any, um: float, which: np.ndarray, column: np.ndarray,
                 sums: Sequence[np.ndarray], saturated: np.ndarray, limit: np.ndarray,
                 windows_lo: Sequence[np.ndarray], windows_hi: Sequence[np.ndarray],
                 peak_off: np.ndarray, members: np.ndarray, peak: np.ndarray) -> None:
        self.lib = _bind(core.lib)
        self.which, self.column = _longs(which), _longs(column)
        counts = [len(lo) for lo in windows_lo]
        self.win_off = _longs(np.concatenate([[0], np.cumsum(counts)]))
        self.win_lo = _longs(np.concatenate([*windows_lo, np.zeros(0)]))
        self.win_hi = _longs(np.concatenate([*windows_hi, np.zeros(0)]))
        self.peak_off, self.members = _longs(peak_off), _longs(members)
        arrays = (*sums, saturated, limit, peak)
        if not all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays):
            raise ValueError("the sums must be contiguous float64 arrays")
        self._keep = arrays
        self.n_axes = len(limit)
        self.struct = _CoreMetrics(len(which), self.n_axes, um, *(_ptr(a) for a in (
            self.which, self.column, *sums, saturated, limit, self.win_off, self.win_lo,
            self.win_hi, self.peak_off, self.members, peak)))
        self._rows = (ctypes.c_void_p * (2 + self.n_axes))()
        self._strides = np.zeros(2 + self.n_axes, dtype=np.int64)

    def add(self, k0: int, e_n: np.ndarray, e_t: np.ndarray, currents: Sequence[np.ndarray],
            contour: np.ndarray, alive: np.ndarray) -> None:
        """Steps ``k0 ..`` of the ``(steps, runs)`` arrays (rows of doubles, any row stride;
        ``contour`` contiguous, ``alive`` bool)."""
        steps = len(contour)
        for i, a in enumerate((e_n, e_t, *currents)):
            if a.shape != contour.shape or a.dtype != np.float64 or not _rows_of(a):
                raise ValueError("every signal must be (steps, runs) rows of doubles")
            self._rows[i] = a.ctypes.data
            self._strides[i] = a.strides[0] // 8
        if alive.dtype != np.bool_ or not _rows_of(alive, 1):
            raise ValueError("alive must be (steps, runs) rows of bool")
        self.lib.core_metrics_add(ctypes.byref(self.struct), k0, steps, self._rows,
                                  _ptr(self._strides), _ptr(contour), _ptr(alive),
                                  alive.strides[0])


__all__ = ["CorePath", "CoreSums", "metrics_core"]
