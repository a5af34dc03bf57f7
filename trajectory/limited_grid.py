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

#: toppra's grid: about this many points per lap (at most UNIFORM_MAX in all, at least
#: GRID_MIN per stretch between two stops), plus every segment junction, refined where the
#: path turns. toppra's time grows with the points (measured: 100 laps of the rounded
#: square took 285 s with 150 000 points, 66 s with 20 000), so many laps get a coarser grid.
GRID_POINTS = 3000
UNIFORM_MAX = 20_000
GRID_MIN = 64
#: Largest turn of the tangent between two toppra grid points [rad].
TURN_STEP = 0.05
#: Most points of the toppra grid, over the whole motion.
MAX_GRID = 400_000
#: Share of the jerk budget J_i Ts of one sample that a curvature jump may take (the rest
#: is left to the tangential acceleration changing in the same sample).
JUMP_SHARE = 0.5


def stretches(motion) -> list[tuple[float, float]]:
    edges = np.unique(np.concatenate([[0.0], motion.stops, [motion.length]]))
    return [(a, b) for a, b in itertools.pairwise(edges) if b - a > 0.0]


def grid_points(motion) -> int:
    """The uniform points of toppra's grid over the whole motion (:data:`GRID_POINTS`)."""
    return min(GRID_POINTS * motion.laps, UNIFORM_MAX)


def check_size(path: Path, motion, a_lim: np.ndarray, ts: float, j_lim: np.ndarray) -> None:
    """Refuse, before anything is built, a motion whose samples or toppra grid would be
    beyond the bounds (module docstring): the shortest time between two stops is
    :math:`\\max(\\ell / v_{max}, 2\\sqrt{\\ell / A_{max}}, (32 \\ell / J)^{1/3})`, the last
    the rest-to-rest move of length :math:`\\ell` at the jerk bound alone (jerk +J, -J, +J
    for a quarter, a half and a quarter of the time:
    :math:`\\ell = J T^3 / 32`), with :math:`J = \\|(J_x, J_y)\\|`, the most the path's
    tangential jerk can be."""
    name = path.source or "the path"
    grid = len(motion.breaks) + len(motion.stops) + grid_points(motion)
    if grid > MAX_GRID:
        raise TrajectoryParameterError(
            f"{name}: {len(motion.breaks) - 1:,} segments over all laps need a toppra grid of "
            f"more than {grid:,} points, more than the limit of {MAX_GRID:,}: lower laps",
            parameters=("laps",))
    v_max, a_max = float(np.max(motion.feeds)), float(np.max(a_lim))
    j_max = float(np.hypot(*j_lim))
    shortest = sum(max((b - a) / v_max, 2.0 * math.sqrt((b - a) / a_max),
                       (32.0 * (b - a) / j_max) ** (1.0 / 3.0))
                   for a, b in stretches(motion)) + float(np.sum(motion.dwells))
    _check_samples(name, shortest, ts, motion.length, "at least ", a_lim, j_lim, v_max)


def check_planned(path: Path, profile, ts: float) -> None:
    """Refuse a planned profile longer than :data:`MAX_SAMPLES` samples before it is
    sampled (the jerk limit along a curved path can lengthen the motion far beyond
    :func:`check_size`'s bound, which is a lower one)."""
    _check_samples(path.source or "the path", profile.duration, ts, profile.length, "",
                   profile.axis_accel, profile.axis_jerk, float(np.max(profile.feed)))


def _check_samples(name: str, duration: float, ts: float, length: float, bound: str,
                   a_lim, j_lim, v_max: float) -> None:
    samples = duration / ts + 1
    if samples > MAX_SAMPLES:
        raise TrajectoryParameterError(
            f"{name}: the limited profile needs {bound}{duration:.4g} s ({samples:.3g} samples "
            f"at Ts = {ts:g} s) for {length * 1e3:.4g} mm with axis_accel "
            f"{float(np.max(a_lim)):g} m/s2, axis_jerk {float(np.max(j_lim)):g} m/s3 and feed "
            f"{v_max * 1e3:.4g} mm/s, more than the limit of {MAX_SAMPLES:,}: raise "
            f"axis_accel, axis_jerk, feed or sample_time, "
            f"or lower size or laps",
            parameters=("axis_accel", "axis_jerk", "feed", "sample_time", "size", "laps"))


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
            jerk[at] = np.min(np.sqrt(JUMP_SHARE * j_lim[None, :] * ts
                                      / (d_kappa[k, None] * np.abs(normal[k]))), axis=1)
    if len(grid) > 2:  # kappa' between interval midpoints, not across a junction
        mid = 0.5 * (grid[:-1] + grid[1:])
        _, t, kappa = path.evaluate(mid)
        # the normal jerk kappa' v^3 and the turning of the normal kappa^2 v^3
        rate = np.abs(np.diff(kappa)) / np.diff(mid) + np.minimum(kappa[1:] ** 2, kappa[:-1] ** 2)
        n = np.abs(np.column_stack([-t[1:, 1], t[1:, 0]]))
        inner = ~np.isin(grid[1:-1], motion.breaks)
        with np.errstate(divide="ignore"):
            v = np.min(np.cbrt(j_lim[None, :] / (rate[:, None] * n)), axis=1)
        jerk[1:-1] = np.where(inner, np.minimum(jerk[1:-1], v), jerk[1:-1])
    return feed, jerk
