"""The batch's running metrics: each run's :func:`orchestration.results.metrics.summarize`
accumulated as the batch steps, in a few hundred bytes a run.

Per run: the mean absolute value, RMS and maximum absolute value of e_n, e_t and the true
contour error (um), the saturated fraction, and the peak |e_contour| in each of its
reference's axis-reversal windows (:func:`orchestration.results.iso230.reversal_windows`).

The cost of a run does not grow with the batch:

- the reversal windows are kept per reference (a window's peak is one row per window of
  that reference's runs), not expanded per run;
- the steps are buffered :attr:`BatchMetrics.steps` at a time, as many as fit
  :data:`BUFFER_BYTES` a signal (at most :data:`MAX_STEPS`), and every array a flush
  works in is allocated once, with the buffer: no allocation of a flush grows with the
  number of runs.  (Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_`` = 64 KiB, which fixes
  glibc's ``mmap`` threshold at 128 KiB: every larger temporary would be a fresh ``mmap``,
  and a heap top freed beyond 64 KiB is given back, both faulted in again page by page.)
- the true contour error of a flush is one query of the paths' k-d tree
  (:class:`orchestration.results.metrics.PathDistance`, itself measuring in chunks of
  bounded bytes; a 2-D tree when the runs share one path).

Bit for bit: each run's sums are added step by step in the order of the steps, as adding
each step alone (and as before the buffer was bounded in bytes: the number of steps a
flush holds changes where a flush starts, not the order of the additions); maxima, counts
and peaks do not depend on order.  ``tests/batch/test_batch_metrics.py`` checks every
metric against the sums of the run's own recorded series.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import SimpleNamespace

import numpy as np

from orchestration.engines.batch_metrics_core import CorePath, CoreSums, metrics_core
from orchestration.results.iso230 import reversal_summary, reversal_windows
from orchestration.results.metrics import ERROR_SIGNALS, UM, PathDistance, error_metrics
from trajectory.table import ReferenceTable

#: Saturation as :func:`orchestration.results.metrics.saturated_fraction` counts it.
AT_LIMIT = 1.0 - 1e-12
#: The bytes of one buffered signal (a row per step, a column per run), below glibc's
#: 128 KiB ``mmap`` threshold.
BUFFER_BYTES = 64 * 1024
#: The most steps buffered before they are measured.
MAX_STEPS = 256
#: The signals the C accumulation sums, in its order.
CORE_SIGNALS = ("e_n", "e_t", "e_contour")


class BatchMetrics:
    """Mean |e|, RMS and max |e| of the error signals, the saturated steps and the reversal
    peaks, per run of a batch.

    Parameters
    ----------
    references : sequence of ReferenceTable
        The batch's distinct references (not fed: the path and its reversals as given).
    which : array of int
        The reference of each run (an index into ``references``).
    i_max : array, shape (axes, runs)
        Each run's amplifier current limit per axis [A].
    """

    def __init__(self, references: Sequence[ReferenceTable], which: np.ndarray,
                 i_max: np.ndarray) -> None:
        self.which = np.asarray(which, int)
        n_runs = len(self.which)
        # each reference's axis reversals (iso230.reversal_windows) and its runs: the peak
        # |e_contour| of window j of reference i for its c-th run is peak[i][j, c]
        self.windows = [reversal_windows(t.data["t"].to_numpy(), t.data["v_ref.x"].to_numpy(),
                                         t.data["v_ref.y"].to_numpy()) for t in references]
        # the windows are in time order, so their first and last rows are sorted too
        self.lo = [np.array([w[2] for w in ws], int) for ws in self.windows]
        self.hi = [np.array([w[3] for w in ws], int) for ws in self.windows]
        self.members = [np.flatnonzero(self.which == i) for i in range(len(references))]
        self.whole = [len(m) == n_runs for m in self.members]
        self.column = np.zeros(n_runs, int)
        for m in self.members:
            self.column[m] = np.arange(len(m))
        # every reference's peak table (windows, members) a view of one array
        sizes = [len(ws) * len(m) for ws, m in zip(self.windows, self.members, strict=True)]
        peak_off = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self._peak = np.zeros(int(peak_off[-1]))
        self.peak = [self._peak[a:a + size].reshape(len(ws), len(m)) for a, size, ws, m in
                     zip(peak_off[:-1], sizes, self.windows, self.members, strict=True)]
        sums = [np.zeros((len(ERROR_SIGNALS), n_runs)) for _ in range(3)]
        self.sum_abs, self.sum_sq, self.max_abs = ({s: a[i] for i, s in enumerate(ERROR_SIGNALS)}
                                                   for a in sums)
        self.saturated = np.zeros(n_runs)
        self.limit = np.ascontiguousarray(np.asarray(i_max, float) * AT_LIMIT)  # (axis, run)
        # the true contour error: each run's point to its own path
        self.path = PathDistance([(t.data["q_ref.x"].to_numpy(), t.data["q_ref.y"].to_numpy())
                                  for t in references])
        core = metrics_core() if ERROR_SIGNALS == CORE_SIGNALS else None
        #: The accumulation in C (:mod:`~orchestration.engines.batch_metrics_core`), or None.
        self.core = core and SimpleNamespace(
            path=CorePath(core, self.path),
            sums=CoreSums(core, UM, self.which, self.column, sums, self.saturated, self.limit,
                          self.lo, self.hi, peak_off[:-1], [len(m) for m in self.members],
                          self._peak),
            which=np.ascontiguousarray(self.which, dtype=np.int64),
            hint=np.full(n_runs, -1, dtype=np.int64))
        #: Steps buffered before they are measured (a signal's buffer :data:`BUFFER_BYTES`).
        self.steps = max(1, min(MAX_STEPS, BUFFER_BYTES // (8 * max(n_runs, 1))))
        shape = (self.steps, n_runs)
        # the buffer: a row per step (e_n, e_t, the true position, the applied currents)
        self.buffer = {name: np.empty(shape) for name in
                       ("e_n", "e_t", "x", "y", *(f"i.{a}" for a in range(len(self.limit))))}
        self.alive = np.empty(shape, bool)
        # the flush's work arrays, made once
        self._which = np.tile(self.which, self.steps)  # each buffered point's path
        self._contour = np.empty(shape)
        self._e, self._abs, self._sq = np.empty(shape), np.empty(shape), np.empty(shape)
        self._dead, self._hit, self._hit_axis = (np.empty(shape, bool) for _ in range(3))
        self._row = np.empty(n_runs)
        self._count = np.empty(n_runs, int)
        self._ties = np.empty(shape[0] * n_runs, dtype=np.int64) if self.core else None
        self.k0 = 0  # the step of the buffer's first row
        self.rows = 0  # rows of the buffer in use

    def add(self, alive: np.ndarray, e_n: np.ndarray, e_t: np.ndarray,
            q_true: Sequence[np.ndarray], i_applied: Sequence[np.ndarray], k: int) -> None:
        """Step ``k``'s estimates ``e_n, e_t``, true position and applied current (the runs
        in ``alive`` counted)."""
        b, buf = self.rows, self.buffer
        if b == 0:
            self.k0 = k
        buf["e_n"][b], buf["e_t"][b] = e_n, e_t
        buf["x"][b], buf["y"][b] = q_true
        for axis, current in enumerate(i_applied):
            buf[f"i.{axis}"][b] = current
        self.alive[b] = alive
        self.rows = b + 1
        if self.rows == self.steps:
            self.flush()

    def flush(self) -> None:
        """Measure the buffered steps."""
        b, buf = self.rows, self.buffer
        if b == 0:
            return
        alive = self.alive[:b]
        if self.core is not None:
            self.add_steps(self.k0, alive, buf["e_n"][:b], buf["e_t"][:b], buf["x"][:b],
                           buf["y"][:b], [buf[f"i.{a}"][:b] for a in range(len(self.limit))],
                           self._contour[:b], self._ties)
            self.rows = 0
            return
        dead = np.logical_not(alive, out=self._dead[:b])
        contour = self._contour[:b]
        self.path(buf["x"][:b].ravel(), buf["y"][:b].ravel(), self._which[:contour.size],
                  out=contour.reshape(-1))
        for name, signal in (("e_n", buf["e_n"][:b]), ("e_t", buf["e_t"][:b]),
                             ("e_contour", contour)):
            e = np.multiply(signal, UM, out=self._e[:b])  # um, as summarize
            np.copyto(e, 0.0, where=dead)
            a = np.abs(e, out=self._abs[:b])
            sq = np.multiply(e, e, out=self._sq[:b])
            sum_abs, sum_sq = self.sum_abs[name], self.sum_sq[name]
            for i in range(b):  # in step order: the sums of adding each step alone
                sum_abs += a[i]
                sum_sq += sq[i]
            np.maximum(self.max_abs[name], np.max(a, axis=0, out=self._row), out=self.max_abs[name])
            if name == "e_contour":
                self._reversal_peaks(a)
        hit, hit_axis = self._hit[:b], self._hit_axis[:b]
        for axis in range(len(self.limit)):
            current = np.abs(buf[f"i.{axis}"][:b], out=self._e[:b])
            np.greater_equal(current, self.limit[axis], out=hit if axis == 0 else hit_axis)
            if axis:
                hit |= hit_axis
        if len(self.limit):
            hit &= alive
            self.saturated += np.sum(hit, axis=0, out=self._count)
        self.rows = 0

    def add_steps(self, k0: int, alive: np.ndarray, e_n: np.ndarray, e_t: np.ndarray,
                  x: np.ndarray, y: np.ndarray, currents: Sequence[np.ndarray],
                  contour: np.ndarray, ties: np.ndarray) -> None:
        """Steps ``k0 ..`` at once, in C: ``(steps, runs)`` arrays whose
        rows may be strided (``x`` and ``y`` alike), ``contour`` a contiguous work array of
        that shape and ``ties`` one of int64 of its size (without the core: step by step)."""
        core = self.core
        if core is None:
            for b in range(len(alive)):
                self.add(alive[b], e_n[b], e_t[b], (x[b], y[b]), [c[b] for c in currents], k0 + b)
            return
        core.path.measure(x, y, core.which, core.hint, alive, contour, ties)
        core.sums.add(k0, e_n, e_t, currents, contour, alive)

    def _reversal_peaks(self, a: np.ndarray) -> None:
        """The peak |e_contour| (``a``, the buffered steps' in um) in each reversal window
        the buffered steps reach, per reference for its runs."""
        k0, k1 = self.k0, self.k0 + len(a)  # the buffered steps k0 .. k1 - 1
        for i, (lo, hi) in enumerate(zip(self.lo, self.hi, strict=True)):
            # the windows that end at k0 or later and start before k1
            for j in range(int(np.searchsorted(hi, k0)), int(np.searchsorted(lo, k1))):
                peak = np.max(a[max(lo[j], k0) - k0:min(hi[j] + 1, k1) - k0], axis=0,
                              out=self._row)
                np.maximum(self.peak[i][j], peak if self.whole[i] else peak[self.members[i]],
                           out=self.peak[i][j])

    def metrics(self, r: int, steps: int) -> dict[str, float]:
        """Run ``r``'s metrics over its first ``steps`` steps (as :func:`summarize`)."""
        out: dict[str, float] = {}
        for name in ERROR_SIGNALS:
            if steps == 0:
                out.update(error_metrics(name, np.nan, np.nan, np.nan))
                continue
            out.update(error_metrics(name, self.sum_abs[name][r] / steps,
                                     self.sum_sq[name][r] / steps, self.max_abs[name][r]))
        out["saturated_fraction"] = float(self.saturated[r] / steps) if steps else float("nan")
        if steps:  # the reversals the run reached, as summarize finds them in its rows
            i, c = self.which[r], self.column[r]
            out.update(reversal_summary([self.peak[i][j, c] for j, w in enumerate(self.windows[i])
                                         if w[1] < steps]))
        return out


__all__ = ["AT_LIMIT", "BUFFER_BYTES", "MAX_STEPS", "BatchMetrics"]
