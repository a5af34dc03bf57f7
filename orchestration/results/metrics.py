"""Contour error and run metrics.

The *true* contour error is the shortest distance from the stage's true position to the
reference path (the paper's definition in Section 2, Fig. 1), not the Eq. 24 estimate
``e_n``.  It is signed like ``e_n``: positive to the right of the direction of travel
(outside a counter-clockwise contour).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from components import AxisParams
from components.contour import ContourParams, frame_errors, hold_frame
from components.roles import AXES, PLANT

# the names live in orchestration.metric_keys (standard library only); re-exported here
from orchestration.metric_keys import (  # noqa: F401
    ERROR_SIGNALS,
    ESTIMATES,
    METRIC_KEYS,
    STATS,
    UM,
    metric_key,
)


def error_metrics(signal: str, mean_abs: float, mean_square: float, max_abs: float
                  ) -> dict[str, float]:
    """The metrics of one error signal from its mean |e|, mean e^2 and max |e| (um, um^2)."""
    return {metric_key("mean_abs", signal): float(mean_abs),
            metric_key("rms", signal): float(np.sqrt(mean_square)),
            metric_key("max_abs", signal): float(max_abs)}


def reference_frame(v_ref_x: np.ndarray, v_ref_y: np.ndarray,
                    v_min: float = ContourParams().v_min) -> tuple[np.ndarray, np.ndarray]:
    """The path frame of each row, Eq. 15, as the sliding-mode contour controller holds it.

    The blocks' frame rule (:func:`components.contour.hold_frame`: the unit normal of
    the fed reference velocity where its speed is at least ``v_min``), held over the
    series as the blocks hold it step by step: below ``v_min`` the last such frame;
    before the first, no frame (a zero normal, so zero errors).
    """
    vx, vy = np.asarray(v_ref_x, float), np.asarray(v_ref_y, float)
    fresh, _, nx, ny, _ = hold_frame(np, v_min, False, 0.0, 0.0, vx, vy)  # Eqs. 7, 15
    last = np.maximum.accumulate(np.where(fresh, np.arange(len(vx)), -1)) if len(vx) else fresh
    held = last >= 0
    pick = np.where(held, last, 0)
    return np.where(held, nx[pick], 0.0), np.where(held, ny[pick], 0.0)


def path_errors(frame: tuple[np.ndarray, np.ndarray], q_x: np.ndarray, q_y: np.ndarray,
                q_ref_x: np.ndarray, q_ref_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(e_n, e_t)`` of Eq. 24 from the measured position and the reference, in ``frame``
    (:func:`reference_frame`): the estimate the sliding-mode controller records, for a run
    whose contour block records none (or that has no contour block), so every controller is
    judged alike."""
    nx, ny = frame
    return frame_errors(nx, ny, np.asarray(q_x) - q_ref_x, np.asarray(q_y) - q_ref_y)


def contour_error(
    x: np.ndarray, y: np.ndarray, path_x: np.ndarray, path_y: np.ndarray
) -> np.ndarray:
    """Signed shortest distance [m] from points (x, y) to the reference path.

    The nearest path sample is found with a k-d tree; the distance is the smaller of the
    projections onto the two segments that meet there, each corrected for the path's
    curvature: a 10 kHz reference at 15 mm/s has samples 1.5 um apart, whose chords cut
    a 150 um circle by ``d^2 / 8R`` = 1.9 nm, too much against nanometre errors.  The
    curve between two samples is taken as the arc of the local curvature (from the
    turning of three consecutive samples), so the remaining error is third order in the
    sample spacing (below a picometre there).

    Parameters
    ----------
    x, y : array_like
        Points [m].
    path_x, path_y : array_like
        Reference path samples in the order of travel [m].
    """
    return PathDistance(path_x, path_y)(x, y)


class PathDistance:
    """:func:`contour_error` to one reference path or several, their k-d tree and
    curvature built once.

    One path: a 2-D k-d tree over its samples.  Several (a batch of runs
    (:mod:`orchestration.engines.batch`), each run to its own reference path): one k-d tree
    over every path, a third coordinate ``PATH_APART`` times the path's index keeping each
    point to its own path, so a block of steps of every run is one query.  With one path
    the third coordinate would be zero for every sample and point: the 2-D tree splits and
    searches alike (a k-d tree never splits along a coordinate of no spread) and its
    squared distances are the same sums less a ``+ 0.0``, so it finds the same vertices.

    The points are measured :attr:`CHUNK` at a time, so every temporary of a call is at
    most ``CHUNK`` doubles (8 KiB, the query array 16 KiB) whatever the number of points:
    the temporaries alive at once stay under the 64 KiB trim threshold Dask's nanny sets
    (``MALLOC_TRIM_THRESHOLD_``), so the allocator reuses its heap instead of returning it
    and faulting it in again at the next call (measured: 0 minor faults a call of 8,192
    points with chunks of 1,024, 290 with chunks of 4,096).  Each point's distance depends
    on that point alone, so the chunks change no bit.

    Parameters
    ----------
    path_x, path_y : array_like
        One path's samples [m]; or, with ``path_y`` None, ``path_x`` a sequence of
        ``(x, y)`` paths.
    """

    #: The distance [m] between paths in the k-d tree's third coordinate (far beyond any travel).
    PATH_APART = 1e3
    #: Points measured at once (each temporary of a chunk ``8 CHUNK`` bytes).
    CHUNK = 1024

    def __init__(self, path_x: Any, path_y: np.ndarray | None = None) -> None:
        paths = [(path_x, path_y)] if path_y is not None else list(path_x)
        pieces = [_distinct(np.asarray(x, float), np.asarray(y, float)) for x, y in paths]
        # a path of one point (a reference at rest) is given a zero-length second vertex
        pieces = [(x, y) if len(x) >= 2 else (np.repeat(x, 2), np.repeat(y, 2)) for x, y in pieces]
        lengths = np.array([len(x) for x, _ in pieces])
        self.start = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self.last = self.start + lengths - 2  # the last segment's first vertex
        self.px = np.concatenate([x for x, _ in pieces])
        self.py = np.concatenate([y for _, y in pieces])
        self.kappa = np.concatenate([np.append(_segment_curvature(x, y), 0.0) for x, y in pieces])
        self.several = len(pieces) > 1
        if self.several:
            which = np.repeat(np.arange(len(pieces)), lengths)
            self.tree = cKDTree(np.column_stack([self.px, self.py, which * self.PATH_APART]))
        else:
            self.tree = cKDTree(np.column_stack([self.px, self.py]))

    def __call__(self, x: np.ndarray, y: np.ndarray, which: Any = 0,
                 out: np.ndarray | None = None) -> np.ndarray:
        """Signed shortest distance [m] from the points (x, y) to the path (point ``i`` to
        path ``which[i]``; one index: every point to that path), into ``out`` if given (an
        array of ``len(x)`` doubles)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        which = np.broadcast_to(np.asarray(which, int), x.shape)
        out = np.empty(len(x)) if out is None else out
        for a in range(0, len(x), self.CHUNK):
            b = min(a + self.CHUNK, len(x))
            out[a:b] = self._signed(x[a:b], y[a:b], which[a:b])
        return out

    def nearest(self, x: np.ndarray, y: np.ndarray, which: np.ndarray) -> np.ndarray:
        """The nearest vertex of each point's own path (an index into :attr:`px`): the k-d
        tree's (of least squared distance; among vertices equally near, the tree's pick)."""
        if self.several:
            return self.tree.query(np.column_stack([x, y, which * self.PATH_APART]))[1]
        return self.tree.query(np.column_stack([x, y]))[1]

    def _signed(self, x: np.ndarray, y: np.ndarray, which: np.ndarray) -> np.ndarray:
        """:meth:`__call__` of one chunk of points."""
        px, py = self.px, self.py
        k = self.nearest(x, y, which)
        lo, hi = self.start[which], self.last[which]
        kappa = self.kappa
        best = np.full(len(x), np.inf)
        signed = np.zeros(len(x))
        for j0 in (k - 1, k):  # segment before and after the nearest vertex
            j0 = np.clip(j0, lo, hi)
            ax, ay = px[j0], py[j0]
            dx, dy = px[j0 + 1] - ax, py[j0 + 1] - ay
            length2 = dx * dx + dy * dy
            with np.errstate(invalid="ignore", divide="ignore"):
                u = np.clip(((x - ax) * dx + (y - ay) * dy) / length2, 0.0, 1.0)
            u = np.where(length2 > 0, u, 0.0)
            rx = x - (ax + u * dx)
            ry = y - (ay + u * dy)
            # right-hand normal of the travel direction (dy, -dx): the first row of Eq. 15
            length = np.sqrt(length2)
            with np.errstate(invalid="ignore", divide="ignore"):
                e_chord = np.where(length > 0, (rx * dy - ry * dx) / length, np.hypot(rx, ry))
                along = np.where(length > 0, np.abs((rx * dx + ry * dy) / length), 0.0)
            # a left-turning arc bulges to the right of its chord by kappa L^2 u (1 - u) / 2
            e = e_chord - 0.5 * kappa[j0] * length2 * u * (1.0 - u)
            dist = np.hypot(e, along)
            closer = dist < best
            best = np.where(closer, dist, best)
            signed = np.where(closer, np.where(e < 0, -dist, dist), signed)
        return signed


def _segment_curvature(px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Signed curvature (left turn positive) per segment: mean of its two vertices'."""
    ax, ay = px[:-2], py[:-2]
    bx, by = px[1:-1], py[1:-1]
    cx, cy = px[2:], py[2:]
    cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
    denom = np.hypot(bx - ax, by - ay) * np.hypot(cx - bx, cy - by) * np.hypot(cx - ax, cy - ay)
    vertex = np.zeros(len(px))
    with np.errstate(invalid="ignore", divide="ignore"):
        vertex[1:-1] = np.where(denom > 0, 2.0 * cross / denom, 0.0)
    return 0.5 * (vertex[:-1] + vertex[1:])


def _distinct(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop repeated consecutive samples (the reference at rest)."""
    keep = np.ones(len(px), bool)
    keep[1:] = (np.diff(px) != 0) | (np.diff(py) != 0)
    return px[keep], py[keep]


def saturated_fraction(
    applied: Mapping[str, np.ndarray], i_max: Mapping[str, float]
) -> float:
    """Fraction of steps in which either axis is at its amplifier current limit.

    Parameters
    ----------
    applied : mapping
        ``{"x": i_applied_x, "y": i_applied_y}``, the current the stage applied [A]
        (its input limited to +/- ``i_max``).
    i_max : mapping
        The current limit of each axis [A].
    """
    at_limit = None
    for axis, current in applied.items():
        hit = np.abs(np.asarray(current, float)) >= i_max[axis] * (1.0 - 1e-12)
        at_limit = hit if at_limit is None else at_limit | hit
    if at_limit is None or at_limit.size == 0:
        return float("nan")
    return float(np.mean(at_limit))


def _plant_i_max(signals: object) -> dict[str, float]:
    """The plant's current limits from a run's recorded parameters (defaults otherwise)."""
    attrs = getattr(signals, "attrs", None) or {}
    plant = attrs.get("parameters", {}).get(PLANT, {})
    default = AxisParams().i_max
    return {axis: float(plant.get(f"i_max.{axis}", default)) for axis in AXES}


def summarize(signals: dict[str, np.ndarray] | object) -> dict[str, float]:
    """Mean absolute, RMS and maximum absolute value of each error signal, in um.

    Keys are ``mean_abs_<signal>_um``, ``rms_<signal>_um``, ``max_abs_<signal>_um`` for
    ``e_n``, ``e_t`` and ``e_contour``, computed over every recorded step (as the paper's
    means are over its recorded runs); and ``saturated_fraction``, the fraction of steps
    with either axis at the amplifier limit (:func:`saturated_fraction`, with the limits
    recorded in the run's ``attrs["parameters"]["Plant"]``) when the applied currents
    ``i_applied.x``, ``i_applied.y`` are there; for a run's DataFrame also the peaks of
    the contour error at axis reversals and, for a circle, the ISO 230-4 F and G
    (:func:`orchestration.results.iso230.path_metrics`).
    """
    out: dict[str, float] = {}
    for name in ERROR_SIGNALS:
        if name not in signals:
            continue
        e = np.asarray(signals[name], float) * UM
        if e.size == 0:
            out.update(error_metrics(name, math.nan, math.nan, math.nan))
            continue
        out.update(error_metrics(name, np.mean(np.abs(e)), np.mean(e * e), np.max(np.abs(e))))
    if "i_applied.x" in signals and "i_applied.y" in signals:
        out["saturated_fraction"] = saturated_fraction(
            {axis: signals[f"i_applied.{axis}"] for axis in AXES}, _plant_i_max(signals))
    if hasattr(signals, "iloc"):  # a run's DataFrame: the reversal peaks (iso230)
        from orchestration.results.iso230 import path_metrics

        out.update(path_metrics(signals))
    return out


#: The frequency above which the commanded current counts as noise [Hz] (``docs/tuning.md`` (c)).
NOISE_CUTOFF = 1000.0


def high_frequency_power(signal: np.ndarray, h: float, f_c: float = NOISE_CUTOFF) -> float:
    """Mean square of the part of ``signal`` above ``f_c`` [unit^2] (``docs/tuning.md`` (c)).

    The one-sided power spectral density of the whole series (Hann window, the mean
    removed, :func:`scipy.signal.periodogram`), integrated over :math:`f > f_c`:

    .. math::

        P_{>f_c} = \\sum_{f_j > f_c} \\Phi(f_j)\\, \\Delta f

    so that a sine of amplitude :math:`A` above :math:`f_c` gives :math:`A^2 / 2` (its RMS
    :math:`A / \\sqrt 2`).  ``h`` is the sample period [s]; NaN for fewer than 2 samples.
    """
    return high_frequency_powers([signal], h, f_c)[0]


def high_frequency_powers(signals: Sequence[np.ndarray], h: float,
                          f_c: float = NOISE_CUTOFF) -> list[float]:
    """:func:`high_frequency_power` of each of ``signals``, the series of one length in one
    periodogram (its rows are the single series' to the bit; each row's sum is its own)."""
    from scipy.signal import periodogram

    xs = [np.asarray(s, float) for s in signals]
    out = [math.nan] * len(xs)
    lengths: dict[int, list[int]] = {}
    for i, x in enumerate(xs):
        if x.size >= 2:
            lengths.setdefault(x.size, []).append(i)
    for members in lengths.values():
        f, pxx = periodogram(np.stack([xs[i] for i in members]), fs=1.0 / h, window="hann",
                             scaling="density", axis=-1)
        above, df = f > f_c, f[1] - f[0]
        for i, row in zip(members, pxx, strict=True):
            out[i] = float(np.sum(row[above]) * df)
    return out
