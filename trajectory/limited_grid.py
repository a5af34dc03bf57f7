"""What the limited feed's planner (:mod:`trajectory.limited`) is given: the stretches
between stops, the bounds checked before anything is built, toppra's grid and the speed
limits of the jerk (the module docstring of :mod:`trajectory.limited`, step 1 and
"Bounds")."""

from __future__ import annotations

import itertools
import math

import numpy as np

from trajectory.defaults import MAX_SAMPLES
from trajectory.errors import TrajectoryParameterError
from trajectory.path import Path

#: toppra's grid: about this many points over the whole motion (at least GRID_MIN per
#: stretch between two stops), plus every segment junction, refined where the path turns.
GRID_POINTS = 3000
GRID_MIN = 64
#: Largest turn of the tangent between two toppra grid points [rad].
TURN_STEP = 0.05
#: Most points of the toppra grid, over the whole motion (about 1 kB each in toppra).
MAX_GRID = 200_000


def stretches(motion) -> list[tuple[float, float]]:
    edges = np.unique(np.concatenate([[0.0], motion.stops, [motion.length]]))
    return [(a, b) for a, b in itertools.pairwise(edges) if b - a > 0.0]


def check_size(path: Path, motion, a_lim: np.ndarray, ts: float) -> None:
    """Refuse, before anything is built, a motion whose samples or toppra grid would be
    beyond the bounds (module docstring): the shortest time between two stops is
    :math:`\\max(\\ell / v_{max}, 2\\sqrt{\\ell / A_{max}})`."""
    name = path.source or "the path"
    grid = len(motion.breaks) + len(motion.stops) + GRID_POINTS
    if grid > MAX_GRID:
        raise TrajectoryParameterError(
            f"{name}: {len(motion.breaks) - 1:,} segments over all laps need a toppra grid of "
            f"more than {grid:,} points, more than the limit of {MAX_GRID:,}: lower laps",
            parameters=("laps",))
    v_max, a_max = float(np.max(motion.feeds)), float(np.max(a_lim))
    shortest = sum(max((b - a) / v_max, 2.0 * math.sqrt((b - a) / a_max))
                   for a, b in stretches(motion)) + float(np.sum(motion.dwells))
    samples = shortest / ts + 1
    if samples > MAX_SAMPLES:
        raise TrajectoryParameterError(
            f"{name}: the limited feed needs at least {shortest:.4g} s ({samples:.3g} samples at "
            f"Ts = {ts:g} s) for {motion.length * 1e3:.4g} mm with axis_accel "
            f"{a_max:g} m/s2 and feed {v_max * 1e3:.4g} mm/s, more than the limit of "
            f"{MAX_SAMPLES:,}: raise axis_accel, feed or sample_time, or lower size or laps",
            parameters=("axis_accel", "feed", "sample_time", "size", "laps"))


def grid_of(path: Path, motion, lo: float, hi: float, points: int) -> np.ndarray:
    """toppra's grid on ``[lo, hi]``: uniform, the junctions, refined where the tangent
    turns by more than :data:`TURN_STEP` between two points."""
    inside = motion.breaks[(motion.breaks > lo) & (motion.breaks < hi)]
    grid = np.unique(np.concatenate([np.linspace(lo, hi, max(points, 2)), inside]))
    end = hi - 1e-12 * (hi - lo)
    tangent = path.evaluate(np.minimum(grid, end))[1]
    tiny = max(1e-12 * (hi - lo), 1e-9)  # corners.KINK_LENGTH: a kink below it is a stop
    for _ in range(60):
        cross = tangent[:-1, 0] * tangent[1:, 1] - tangent[:-1, 1] * tangent[1:, 0]
        dot = np.sum(tangent[:-1] * tangent[1:], axis=1)
        split = (np.abs(np.arctan2(cross, dot)) > TURN_STEP) & (np.diff(grid) > tiny)
        if not split.any():
            break
        mid = 0.5 * (grid[:-1] + grid[1:])[split]
        if len(grid) + len(mid) > MAX_GRID:
            raise TrajectoryParameterError(
                f"{path.source or 'the path'} turns too often: the toppra grid would need more "
                f"than {MAX_GRID:,} points (one per {TURN_STEP} rad of turn)",
                parameters=("laps",))
        order = np.argsort(np.concatenate([grid, mid]), kind="stable")
        grid = np.concatenate([grid, mid])[order]
        tangent = np.concatenate([tangent, path.evaluate(np.minimum(mid, end))[1]])[order]
    return grid


def speed_limits(path: Path, motion, grid: np.ndarray, j_lim: np.ndarray,
                  ts: float) -> tuple[np.ndarray, np.ndarray]:
    """The feed and the jerk's speed limits at the grid points (module docstring, step 1)."""
    feed = motion.feed_at(grid)
    jerk = np.full(len(grid), np.inf)
    s_jump, d_kappa, normal = motion.jumps
    at = np.isin(grid, s_jump)
    if at.any():
        k = np.searchsorted(s_jump, grid[at])
        with np.errstate(divide="ignore"):
            jerk[at] = np.min(np.sqrt(j_lim[None, :] * ts / (d_kappa[k, None] * np.abs(normal[k]))),
                              axis=1)
    if len(grid) > 2:  # kappa' between interval midpoints, not across a junction
        mid = 0.5 * (grid[:-1] + grid[1:])
        _, t, kappa = path.evaluate(mid)
        rate = np.abs(np.diff(kappa)) / np.diff(mid)
        n = np.abs(np.column_stack([-t[1:, 1], t[1:, 0]]))
        inner = ~np.isin(grid[1:-1], motion.breaks)
        with np.errstate(divide="ignore"):
            v = np.min(np.cbrt(j_lim[None, :] / (rate[:, None] * n)), axis=1)
        jerk[1:-1] = np.where(inner, np.minimum(jerk[1:-1], v), jerk[1:-1])
    return feed, jerk
