"""A feed the stage can follow: per-axis acceleration and jerk limits along an exact path.

The constant feed (:mod:`trajectory.feed`) asks a corner of radius r for
:math:`v_f^2/r` on one axis; :func:`plan_limited` slows down where the axes cannot give it
and drives exactly the feed everywhere else. It finds the arc-length motion
:math:`s(t)` over ``laps`` lengths of the path with, on every axis i,

.. math::

    |\\ddot q_i| = |T_i\\,\\ddot s + \\kappa N_i\\,\\dot s^2| \\le A_i, \\qquad
    |\\dddot q_i| \\lesssim J_i, \\qquad 0 \\le \\dot s \\le V(s),

where :math:`V(s)` is the feed of the segment at s (:class:`Motion`: a G-code program
has one per segment). The motion comes to rest at every *stop*: the start, the end, every
corner (a tangent discontinuity, :mod:`trajectory.corners`: the velocity
:math:`\\mathbf{T}\\dot s` would jump there otherwise) and every dwell. Between two
stops it is planned in four steps:

1. **time-optimal path parametrisation with toppra** (TOPP-RA, Pham & Pham 2018): the
   path's exact derivatives :math:`\\mathbf{q}' = \\mathbf{T}`,
   :math:`\\mathbf{q}'' = \\kappa\\mathbf{N}` (:mod:`trajectory.path`), the per-axis
   acceleration limits (``JointAccelerationConstraint``) and the path-velocity limit
   :math:`\\dot s \\le V(s)` as per-axis velocity limits :math:`|T_i| V(s)`
   (``JointVelocityConstraintVarying``). The grid is refined until the tangent turns by
   at most :data:`TURN_STEP` between two points (a thin ellipse's vertex turns by
   :math:`\\pi` within nanometres). :math:`V` is lowered where the normal acceleration
   :math:`\\kappa\\dot s^2` changes fast: at a curvature jump (a line meeting an arc) it
   steps within one sample, so :math:`V = \\min_i \\sqrt{J_i T_s / (|\\Delta\\kappa|\\,|N_i|)}`
   bounds the step by :math:`J_i T_s`; where the curvature varies at the rate
   :math:`\\kappa'`, :math:`\\kappa' N_i \\dot s^3 \\le J_i` gives
   :math:`V = \\min_i (J_i / |\\kappa' N_i|)^{1/3}`;
2. **jerk-limited smoothing** of toppra's :math:`x = \\dot s^2(s)` on a uniform fine grid
   (each fine point takes the smallest x of the toppra points in its cell, so no dip is
   lost): the slope is first capped at :math:`|x'| \\le 2 a_c`,
   :math:`a_c = \\min(a_t, \\sqrt{v_p J_t / 2})` (:math:`a_t` toppra's largest tangential
   acceleration, :math:`v_p` the peak speed, :math:`J_t = \\min_i J_i`; the ramp time
   :math:`v_p/a_c + 2 a_c/J_t` is least there, so a looser acceleration limit never makes
   the ramps slower), then a running minimum over a window w, then a running mean over
   w. The result never exceeds the capped profile, keeps the slope bound and bounds
   :math:`|x''| \\le 4 a_c / w`, so :math:`|\\dddot s| = |x''|\\,\\dot s/2 \\le 2 a_c v_p / w`;
   the window :math:`w = 2 a_c v_p / J_t` makes that :math:`J_t`. Where the window sees
   only the feed, the result is exactly :math:`V^2`: the straight parts run at exactly
   the feed;
3. **time from arc length**, exactly for the piecewise-linear :math:`x(s)` (constant
   :math:`\\ddot s` per interval): :math:`\\Delta t = 2\\Delta s/(\\dot s_k + \\dot s_{k+1})`;
   a dwell adds its time at rest;
4. **a check on the samples** (:mod:`trajectory.exact` computes the analytic
   :math:`\\ddot{\\mathbf{q}}` at every sample): if an axis exceeds its acceleration, its
   acceleration changes by more than :math:`J_i T_s` between two samples, or its
   velocity changes by more than :math:`A_i T_s` between two samples (what a feature
   shorter than a sample would hide from the analytic acceleration), the limits given to
   toppra are lowered by 10 % and the plan is made again.

Bounds (``docs/reliability.md``): before anything is built the shortest possible motion
(bang-bang at the largest axis acceleration between the stops, the feed as a speed
limit, the rest-to-rest move at the jerk bound) is compared with
:data:`~trajectory.defaults.MAX_SAMPLES`, and the planned motion again before it is
sampled; the toppra grid is at
most :data:`MAX_GRID` points and the fine grid :data:`FINE_POINTS`, so memory is bounded
whatever the limits (the jerk limit :math:`J_i` is used as :math:`\\min(J_i, 2A_i/T_s)`:
a looser one cannot be seen in samples at :math:`T_s`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from trajectory.errors import TrajectoryError, check_positive
from trajectory.limited_grid import (
    GRID_MIN,
    GRID_POINTS,
    MAX_GRID,
    TURN_STEP,
    check_planned,
    check_size,
    grid_of,
    grid_points,
    speed_limits,
    stretches,
)
from trajectory.path import Path, path_kinematics

#: Most points of the fine grid of the smoothing, over the whole motion (8 B per array).
FINE_POINTS = 4_000_000
#: Retries of the check of step 4, each with the limits lowered by RETRY_FACTOR.
RETRIES = 12
RETRY_FACTOR = 0.9
#: What bounds the speed, by code in :attr:`LimitedProfile.binds`.
LIMIT_NAMES = ("feed", "acceleration", "jerk", "stop")


@dataclass(frozen=True)
class Motion:
    """What the limited feed must respect along the whole motion (all laps), SI units.

    Attributes
    ----------
    length : float
        Arc length of the whole motion, m.
    breaks : numpy.ndarray
        Arc lengths of the segment junctions, 0 and ``length`` included (sorted).
    feeds : numpy.ndarray
        Speed limit [m/s] between consecutive breaks.
    jumps : tuple of numpy.ndarray
        ``(s, dkappa, normal)``: arc lengths of the curvature jumps, :math:`|\\Delta\\kappa|`
        [1/m] and the unit normal there ``(n, 2)``.
    stops : numpy.ndarray
        Interior arc lengths where the motion comes to rest (corners, dwells), sorted.
    dwells : numpy.ndarray
        Seconds at rest at each stop (0 for a corner).
    laps : int
        Laps of the path the motion drives (toppra's grid has :data:`GRID_POINTS` per lap,
        :func:`~trajectory.limited_grid.grid_points`).
    """

    length: float
    breaks: np.ndarray
    feeds: np.ndarray
    jumps: tuple[np.ndarray, np.ndarray, np.ndarray]
    stops: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dwells: np.ndarray = field(default_factory=lambda: np.zeros(0))
    laps: int = 1

    def feed_at(self, s: np.ndarray) -> np.ndarray:
        """The speed limit at arc lengths ``s`` (the smaller of both at a junction)."""
        s = np.asarray(s, float)
        k = np.clip(np.searchsorted(self.breaks, s, side="right") - 1, 0, len(self.feeds) - 1)
        before = np.clip(np.searchsorted(self.breaks, s, side="left") - 1, 0, len(self.feeds) - 1)
        return np.minimum(self.feeds[k], self.feeds[before])


@dataclass(frozen=True)
class LimitedProfile:
    """An arc-length profile :math:`s(t)` on a fine grid of arc length (SI units).

    Has the interface of :class:`trajectory.feed.FeedProfile` that the samplers use:
    ``length``, ``feed``, ``duration``, ``sample(t)``, ``summary()``, ``reaches_feed``.
    A dwell is an interval of the grid with no arc length (at rest for its time).
    ``cap`` is the speed limit at each grid point and ``binds`` the code
    (:data:`LIMIT_NAMES`) of what bounds the speed there.
    """

    length: float
    feed: float
    axis_accel: tuple[float, float]
    axis_jerk: tuple[float, float]
    scale: float
    s_grid: np.ndarray
    sd_grid: np.ndarray
    t_grid: np.ndarray
    cap: np.ndarray
    binds: np.ndarray
    stops: int = 0

    @property
    def duration(self) -> float:
        return float(self.t_grid[-1])

    @property
    def reaches_feed(self) -> bool:
        return bool(np.any((self.sd_grid == self.cap) & (self.cap > 0)))

    def _interval(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.t_grid, t, side="right") - 1, 0, len(self.t_grid) - 2)

    def cruising(self, t: np.ndarray) -> np.ndarray:
        """Which of the times ``t`` [s] are at exactly the segment's feed."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        cap = self.cap[self._interval(t)]
        return (self.sample(t)[1] == cap) & (cap > 0)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length, speed and tangential acceleration at times ``t`` (held after the end)."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        k = self._interval(t)
        ds = np.diff(self.s_grid)[k]
        x0, x1 = self.sd_grid[k] ** 2, self.sd_grid[k + 1] ** 2
        dwell = ds <= 0.0
        sdd = np.where(dwell, 0.0, (x1 - x0) / (2.0 * np.where(dwell, 1.0, ds)))
        tau = t - self.t_grid[k]
        sd = np.where(dwell, 0.0, np.maximum(self.sd_grid[k] + sdd * tau, 0.0))
        s = np.where(dwell, self.s_grid[k],
                     self.s_grid[k] + self.sd_grid[k] * tau + 0.5 * sdd * tau**2)
        s = np.minimum(s, self.s_grid[k + 1])
        end = t >= self.duration
        s[end], sd[end], sdd[end] = self.length, 0.0, 0.0
        return s, sd, sdd

    def binding(self) -> dict:
        """Share of the time and of the length bound by each limit (:data:`LIMIT_NAMES`)
        and the stretches [m] where the speed is below the feed, for the summary."""
        dt, ds = np.diff(self.t_grid), np.diff(self.s_grid)
        code = np.maximum(self.binds[:-1], self.binds[1:])  # an interval: its tighter end
        time = {n: float(dt[code == i].sum() / max(self.duration, 1e-300))
                for i, n in enumerate(LIMIT_NAMES)}
        length = {n: float(ds[code == i].sum() / max(self.length, 1e-300))
                  for i, n in enumerate(LIMIT_NAMES)}
        change = np.flatnonzero(np.diff(code)) + 1
        starts, ends = np.r_[0, change], np.r_[change, len(code)]
        spans = [[float(self.s_grid[a]), float(self.s_grid[b]), LIMIT_NAMES[code[a]]]
                 for a, b in zip(starts, ends, strict=True) if code[a] in (1, 2)]
        return {"time_share": time, "length_share": length, "slow_spans_m": spans[:50],
                "slow_spans_total": len(spans)}

    def summary(self) -> dict:
        return {
            "profile": "limited",
            "length_m": self.length,
            "feed_m_s": self.feed,
            "axis_accel_m_s2": list(self.axis_accel),
            "axis_jerk_m_s3": list(self.axis_jerk),
            "limits_scale": self.scale,
            "duration_s": self.duration,
            "reaches_feed": self.reaches_feed,
            "stops": self.stops,
            "binds": self.binding(),
            "planner": "toppra (per-axis acceleration, path velocity <= feed, speed limits where "
                       "the curvature jumps or varies fast, rest at every stop) + slope cap and "
                       "running min/mean smoothing of sd^2(s) for the jerk; checked on the "
                       "samples",
        }


class _ToppraPath:
    """The exact path over ``[lo, hi]`` for toppra: q, q' = T, q'' = kappa N.

    The last point is taken a hair before ``hi`` so that a stretch ending at a corner sees
    the tangent of its own segment, not the next one's.
    """

    def __init__(self, path: Path, lo: float, hi: float) -> None:
        self.path, self.lo, self.hi = path, lo, hi
        # a hair inside (at most 1 nm, corners.KINK_LENGTH): a kink's curvature is not seen
        inset = min(1e-9, 1e-6 * (hi - lo))
        self._start, self._end = lo + inset, hi - inset

    def __call__(self, s, order: int = 0):
        s = np.clip(np.atleast_1d(np.asarray(s, float)), self._start, self._end)
        r, t, kappa = self.path.evaluate(s)
        if order == 0:
            return r
        if order == 1:
            return t
        if order == 2:
            return np.column_stack([-t[:, 1], t[:, 0]]) * kappa[:, None]
        raise ValueError(f"order {order} not supported")

    @property
    def dof(self) -> int:
        return 2

    @property
    def path_interval(self):
        return np.array([self.lo, self.hi])

    def eval(self, s):
        return self(s, 0)

    def evald(self, s):
        return self(s, 1)

    def evaldd(self, s):
        return self(s, 2)


def plan_limited(path: Path, laps: int, feed: float, axis_accel: tuple[float, float],
                 axis_jerk: tuple[float, float], sample_time: float,
                 check: Callable[[LimitedProfile], str | None] | None = None, *,
                 motion: Motion | None = None, progress: bool = False) -> LimitedProfile:
    """Plan the axis-limited feed along ``path`` (module docstring).

    Parameters
    ----------
    path : Path
    laps : int
    feed : float
        Path-velocity limit :math:`v_f`, m/s (of every segment unless ``motion`` says).
    axis_accel, axis_jerk : tuple of float
        :math:`A_x, A_y` [m/s2] and :math:`J_x, J_y` [m/s3].
    sample_time : float
        :math:`T_s` [s] (the jerk is checked as the acceleration step per sample).
    check : callable, optional
        ``check(profile) -> None`` or why the samples break a limit; default
        :func:`sample_violation`.
    motion : Motion, optional
        Per-segment feeds, stops and dwells; default
        :func:`trajectory.corners.motion_of` (one feed, a stop at every corner).
    progress : bool
        Show a tqdm bar on stderr (a terminal only) over the stretches planned.

    Raises
    ------
    TrajectoryError
        toppra finds no parametrisation, the limits cannot be met, or the motion would
        be larger than the bounds (module docstring).
    """
    feed = check_positive("feed", feed, "m/s")
    a_lim = np.array([check_positive(f"axis_accel.{a}", v, "m/s2")
                      for a, v in zip("xy", axis_accel, strict=True)])
    j_lim = np.array([check_positive(f"axis_jerk.{a}", v, "m/s3")
                      for a, v in zip("xy", axis_jerk, strict=True)])
    ts = check_positive("sample_time", sample_time, "s")
    if motion is None:
        from trajectory.corners import motion_of

        motion = motion_of(path, laps, feed)
    check_size(path, motion, a_lim, ts, j_lim)
    check = check or (lambda p: sample_violation(path, p, ts))
    from tqdm import tqdm

    scale = 1.0
    why = None
    with tqdm(total=len(stretches(motion)), desc="limited feed", unit="stretch",
              disable=None if progress else True, leave=False) as bar:
        for attempt in range(RETRIES):
            bar.reset()
            if attempt:
                bar.set_postfix_str(f"limits x{scale:.3g}: {why}")
            profile = _plan(path, motion, a_lim * scale, j_lim * scale, a_lim, j_lim, ts, scale,
                            bar.update)
            check_planned(path, profile, ts)  # before any sample is made
            why = check(profile)
            if why is None:
                return profile
            scale *= RETRY_FACTOR
    raise TrajectoryError(f"the limited feed keeps breaking a limit after lowering them to "
                          f"{scale / RETRY_FACTOR:.3g} of the given ones: {why}")


def _plan(path: Path, motion: Motion, a_lim: np.ndarray, j_lim: np.ndarray,
          a_given: np.ndarray, j_given: np.ndarray, ts: float, scale: float,
          done: Callable[[int], object] = lambda n: None) -> LimitedProfile:
    pieces = stretches(motion)
    total = motion.length
    points = grid_points(motion)
    dwell_at = dict(zip(np.round(motion.stops, 15), motion.dwells, strict=True))
    s_all, sd_all, t_all, cap_all, bind_all = [], [], [], [], []
    t0 = 0.0
    for a, b in pieces:
        share = (b - a) / total
        s, sd, cap, binds = _stretch(path, motion, a, b, a_lim, j_lim, ts,
                                     max(GRID_MIN, round(points * share)),
                                     max(256, int(FINE_POINTS * share)))
        mean_speed = 0.5 * (sd[:-1] + sd[1:])
        if np.any(mean_speed <= 0):
            where = path.evaluate(np.array([s[np.argmax(mean_speed <= 0)]]))[0][0] * 1e3
            raise TrajectoryError(f"the limited feed comes to a standstill part-way along "
                                  f"{path.source or 'the path'}, at ({where[0]:.4g}, "
                                  f"{where[1]:.4g}) mm: its curvature changes too fast there "
                                  f"for the axis jerk")
        t = t0 + np.concatenate([[0.0], np.cumsum(np.diff(s) / mean_speed)])
        dwell = float(dwell_at.get(round(float(b), 15), 0.0))
        if dwell > 0.0:  # at rest at s = b for the dwell: an interval of no length
            s, sd, t = np.r_[s, b], np.r_[sd, 0.0], np.r_[t, t[-1] + dwell]
            cap, binds = np.r_[cap, 0.0], np.r_[binds, 3]
        if s_all:  # the stop is the last point of the stretch before
            s, sd, t, cap, binds = s[1:], sd[1:], t[1:], cap[1:], binds[1:]
        s_all.append(s)
        sd_all.append(sd)
        t_all.append(t)
        cap_all.append(cap)
        bind_all.append(binds)
        t0 = float(t[-1])
        done(1)
    return LimitedProfile(length=total, feed=float(np.max(motion.feeds)),
                          axis_accel=tuple(a_given.tolist()), axis_jerk=tuple(j_given.tolist()),
                          scale=scale, s_grid=np.concatenate(s_all), sd_grid=np.concatenate(sd_all),
                          t_grid=np.concatenate(t_all), cap=np.concatenate(cap_all),
                          binds=np.concatenate(bind_all).astype(np.int8),
                          stops=len(pieces) - 1)


def _stretch(path: Path, motion: Motion, lo: float, hi: float, a_lim: np.ndarray,
             j_lim: np.ndarray, ts: float, points: int, fine_points: int):
    """One stretch from rest at ``lo`` to rest at ``hi``: ``(s, sd, cap, binds)`` on the
    fine grid (module docstring, steps 1-2)."""
    import toppra.algorithm as algo
    import toppra.constraint as constraint
    from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

    logging.getLogger("toppra").setLevel(logging.ERROR)
    grid = grid_of(path, motion, lo, hi, points)
    feed, v_jerk = speed_limits(path, motion, grid, j_lim, ts)
    limit = np.minimum(feed, v_jerk)
    toppra_path = _ToppraPath(path, lo, hi)
    slack = 1e-12 * float(np.max(feed))
    # slightly above the feed, so toppra's solver (tolerance ~1e-5) cruises at it after the
    # clip; the bounds at the grid points computed at once (toppra asks point by point)
    bounds = np.abs(toppra_path(grid, 1)) * (limit * (1.0 + 1e-4))[:, None] + slack
    bound_at = dict(zip(grid.tolist(), bounds, strict=True))

    def vlim(s: float) -> np.ndarray:
        bound = bound_at.get(float(s))
        if bound is None:
            v = float(np.minimum(motion.feed_at(np.array([s]))[0], np.interp(s, grid, limit)))
            bound = np.abs(toppra_path(s, 1)[0]) * v * (1.0 + 1e-4) + slack
        return np.column_stack([-bound, bound])

    accel = constraint.JointAccelerationConstraint(
        np.column_stack([-a_lim, a_lim]),
        discretization_scheme=constraint.DiscretizationType.Interpolation)
    velocity = constraint.JointVelocityConstraintVarying(vlim)
    solver = algo.TOPPRA([velocity, accel], toppra_path, gridpoints=grid, solver_wrapper="seidel")
    _sdd, sd, _, _ = solver.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None or not np.all(np.isfinite(sd)):
        raise TrajectoryError(f"toppra found no feed profile for {path.source or 'the path'} "
                              f"with axis accel {a_lim.tolist()} m/s2")
    x_top = np.minimum(np.maximum(np.asarray(sd, float), 0.0) ** 2, limit**2)
    x_top[[0, -1]] = 0.0
    a_t = max(float(np.max(np.abs(np.diff(x_top) / (2.0 * np.diff(grid))))), 1e-12)
    j_t = float(min(np.min(j_lim), 2.0 * np.min(a_lim) / ts))
    length = hi - lo
    v_peak = math.sqrt(max(float(x_top.max()), 1e-300))
    a_c = min(a_t, math.sqrt(v_peak * j_t / 2.0), j_t * length / (8.0 * v_peak))
    window = 2.0 * a_c * v_peak / j_t
    step = max(min(window / 16.0, v_peak * ts, length / 2000.0), length / fine_points)
    n = math.ceil(length / step) + 1
    s_fine = np.linspace(lo, hi, n)
    h = s_fine[1] - s_fine[0]
    x_fine = np.interp(s_fine, grid, x_top)
    np.minimum.at(x_fine, np.clip(np.rint((grid - lo) / h).astype(int), 0, n - 1), x_top)
    # the slope cap |x'| <= 2 a_c: the lower envelope of cones (forward and backward)
    x_cap = np.minimum(np.minimum.accumulate(x_fine - 2 * a_c * s_fine) + 2 * a_c * s_fine,
                       (np.minimum.accumulate((x_fine + 2 * a_c * s_fine)[::-1])
                        - 2 * a_c * s_fine[::-1])[::-1])
    width = max(round(window / h) | 1, 1)
    eroded = minimum_filter1d(x_cap, width, mode="nearest")
    smooth = np.minimum(uniform_filter1d(eroded, width, mode="nearest"), x_cap)
    cap = motion.feed_at(s_fine)
    steady = minimum_filter1d(cap, 2 * width + 1, mode="nearest") == maximum_filter1d(
        cap, 2 * width + 1, mode="nearest")
    at_feed = steady & (minimum_filter1d(x_cap - cap**2 * (1 - 1e-12), 2 * width + 1,
                                          mode="nearest") >= 0)
    smooth[at_feed] = cap[at_feed] ** 2
    smooth[0] = smooth[-1] = 0.0
    sd_fine = np.minimum(np.sqrt(np.maximum(smooth, 0.0)), cap)
    sd_fine[at_feed] = cap[at_feed]
    # what binds: the feed, toppra's acceleration, the jerk (its speed limits, the cap, the
    # smoothing), the stop
    jerk_v = np.interp(s_fine, grid, np.minimum(v_jerk, feed))
    binds = np.where(smooth < x_fine * (1 - 1e-6), 2, 1).astype(np.int8)
    binds[(jerk_v < np.interp(s_fine, grid, feed)) & (x_fine >= jerk_v**2 * (1 - 1e-6))] = 2
    binds[at_feed] = 0
    binds[[0, -1]] = 3
    return s_fine, sd_fine, cap, binds


def sample_violation(path: Path, profile: LimitedProfile, ts: float) -> str | None:
    """Why the samples of ``profile`` at :math:`kT_s` break an axis limit, or None:
    :math:`|a_i| \\le A_i`, :math:`|\\Delta a_i| \\le J_i T_s` and
    :math:`|\\Delta v_i| \\le A_i T_s` between samples (module docstring, step 4)."""
    t = np.arange(math.ceil(profile.duration / ts) + 1) * ts
    s, sd, sdd = profile.sample(t)
    _, v, a = path_kinematics(path, s, sd, sdd)
    for i, axis in enumerate("xy"):
        limit = profile.axis_accel[i] * (1 + 1e-9)
        peak = float(np.max(np.abs(a[:, i])))
        if peak > limit:
            return f"{axis} acceleration {peak:.4g} m/s2 > {profile.axis_accel[i]:g}"
        change = float(np.max(np.abs(np.diff(v[:, i])))) / ts
        if change > limit:
            return f"{axis} velocity change per sample {change:.4g} m/s2 > {profile.axis_accel[i]:g}"
        step = float(np.max(np.abs(np.diff(a[:, i])))) / ts
        if step > profile.axis_jerk[i] * (1 + 1e-9):
            return f"{axis} jerk {step:.4g} m/s3 > {profile.axis_jerk[i]:g}"
    return None

__all__ = ["FINE_POINTS", "GRID_MIN", "GRID_POINTS", "LIMIT_NAMES", "MAX_GRID", "TURN_STEP",
           "LimitedProfile",
           "Motion", "plan_limited", "sample_violation"]
