"""A feed the stage can follow: per-axis acceleration and jerk limits along an exact path.

The constant feed (:mod:`trajectory.feed`) asks a corner of radius r for
:math:`v_f^2/r` on one axis; :func:`plan_limited` slows down where the axes cannot give it
and drives exactly the feed everywhere else. It finds the arc-length motion
:math:`s(t)` from rest to rest over ``laps`` lengths of the path with, on every axis i,

.. math::

    |\\ddot q_i| = |T_i\\,\\ddot s + \\kappa N_i\\,\\dot s^2| \\le A_i, \\qquad
    |\\dddot q_i| \\lesssim J_i, \\qquad 0 \\le \\dot s \\le v_f,

in four steps:

1. **time-optimal path parametrisation with toppra** (TOPP-RA, Pham & Pham 2018): the
   path's exact derivatives :math:`\\mathbf{q}' = \\mathbf{T}`,
   :math:`\\mathbf{q}'' = \\kappa\\mathbf{N}` (:mod:`trajectory.path`), the per-axis
   acceleration limits (``JointAccelerationConstraint``) and the path-velocity limit
   :math:`\\dot s \\le V(s)` as per-axis velocity limits :math:`|T_i| V(s)`
   (``JointVelocityConstraintVarying``), with :math:`V = v_f` except at the points where
   the curvature jumps (a line meeting an arc), where the normal acceleration
   :math:`\\kappa\\dot s^2` steps within one sample: there
   :math:`V = \\min_i \\sqrt{J_i T_s / (|\\Delta\\kappa|\\,|N_i|)}`, so the step is
   at most :math:`J_i T_s`;
2. **jerk-limited smoothing** of toppra's :math:`x = \\dot s^2(s)`: a running minimum
   over a window w, then a running mean over w. The result never exceeds toppra's
   profile (so the velocity limits hold), keeps its slope bound
   :math:`|x'| = 2|\\ddot s| \\le 2 a_t` and bounds :math:`|x''| \\le 4 a_t / w`, so
   :math:`|\\dddot s| = |x''|\\,\\dot s/2 \\le 2 a_t v_f / w`; the window
   :math:`w = 2 a_t v_f / J_t` (:math:`J_t = \\min_i J_i`) makes that :math:`J_t`.
   Where the window sees only the feed, the result is exactly :math:`v_f^2`: the straight
   parts run at exactly the feed;
3. **time from arc length**, exactly for the piecewise-linear :math:`x(s)` (constant
   :math:`\\ddot s` per interval): :math:`\\Delta t = 2\\Delta s/(\\dot s_k + \\dot s_{k+1})`;
4. **a check on the samples** (:mod:`trajectory.exact` computes the analytic
   :math:`\\ddot{\\mathbf{q}}` at every sample): if an axis exceeds its acceleration, or
   its acceleration changes by more than :math:`J_i T_s` between two samples, the limits
   given to toppra are lowered by 10 % and the plan is made again.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from trajectory.errors import TrajectoryError, check_positive
from trajectory.path import Path, path_kinematics

#: toppra's grid: about this many points, plus every curvature jump of every lap.
GRID_POINTS = 3000
#: Retries of the check of step 4, each with the limits lowered by RETRY_FACTOR.
RETRIES = 12
RETRY_FACTOR = 0.9


@dataclass(frozen=True)
class LimitedProfile:
    """An arc-length profile :math:`s(t)` on a fine grid of arc length (SI units).

    Has the interface of :class:`trajectory.feed.FeedProfile` that the samplers use:
    ``length``, ``feed``, ``duration``, ``sample(t)``, ``summary()``, ``reaches_feed``.
    """

    length: float
    feed: float
    axis_accel: tuple[float, float]
    axis_jerk: tuple[float, float]
    scale: float
    s_grid: np.ndarray
    sd_grid: np.ndarray
    t_grid: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t_grid[-1])

    @property
    def reaches_feed(self) -> bool:
        return bool(np.any(self.sd_grid == self.feed))

    def cruising(self, t: np.ndarray) -> np.ndarray:
        """Which of the times ``t`` [s] are at exactly the feed."""
        return self.sample(t)[1] == self.feed

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length, speed and tangential acceleration at times ``t`` (held after the end)."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t_grid, t, side="right") - 1, 0, len(self.t_grid) - 2)
        ds = np.diff(self.s_grid)[k]
        x0, x1 = self.sd_grid[k] ** 2, self.sd_grid[k + 1] ** 2
        sdd = (x1 - x0) / (2.0 * ds)
        tau = t - self.t_grid[k]
        sd = np.maximum(self.sd_grid[k] + sdd * tau, 0.0)
        s = self.s_grid[k] + self.sd_grid[k] * tau + 0.5 * sdd * tau**2
        s = np.minimum(s, self.s_grid[k + 1])
        end = t >= self.duration
        s[end], sd[end], sdd[end] = self.length, 0.0, 0.0
        return s, sd, sdd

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
            "planner": "toppra (per-axis acceleration, path velocity <= feed, speed limit at "
                       "curvature jumps) + running min/mean smoothing of sd^2(s) for the "
                       "jerk; checked on the samples",
        }


class _ToppraPath:
    """The exact path over ``laps`` lengths for toppra: q, q' = T, q'' = kappa N."""

    def __init__(self, path: Path, total: float) -> None:
        self.path, self.total = path, total

    def __call__(self, s, order: int = 0):
        s = np.atleast_1d(np.asarray(s, float))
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
        return np.array([0.0, self.total])

    def eval(self, s):
        return self(s, 0)

    def evald(self, s):
        return self(s, 1)

    def evaldd(self, s):
        return self(s, 2)


def curvature_jumps(path: Path, laps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc lengths (over all laps) where the curvature jumps, the jump
    :math:`|\\Delta\\kappa|` [1/m] and the normal there."""
    starts = path.starts * path.scale
    points = []
    for lap in range(laps):
        points.extend(lap * path.length + starts[:len(starts) - (0 if lap < laps - 1 else 1)])
    s = np.unique(np.clip(np.asarray(points, float), 0.0, laps * path.length))
    eps = 1e-9 * path.length
    before = path.evaluate(np.maximum(s - eps, 0.0))[2]
    _, t, after = path.evaluate(s + eps)
    jump = np.abs(after - before)
    keep = jump > 1e-6 / path.length
    normal = np.column_stack([-t[:, 1], t[:, 0]])
    return s[keep], jump[keep], normal[keep]


def plan_limited(path: Path, laps: int, feed: float, axis_accel: tuple[float, float],
                 axis_jerk: tuple[float, float], sample_time: float,
                 check: Callable[[LimitedProfile], str | None] | None = None) -> LimitedProfile:
    """Plan the axis-limited feed along ``path`` (module docstring).

    Parameters
    ----------
    path : Path
    laps : int
    feed : float
        Path-velocity limit :math:`v_f`, m/s.
    axis_accel, axis_jerk : tuple of float
        :math:`A_x, A_y` [m/s2] and :math:`J_x, J_y` [m/s3].
    sample_time : float
        :math:`T_s` [s] (the jerk is checked as the acceleration step per sample).
    check : callable, optional
        ``check(profile) -> None`` or why the samples break a limit; default
        :func:`sample_violation`.

    Raises
    ------
    TrajectoryError
        toppra finds no parametrisation, or the limits cannot be met.
    """
    feed = check_positive("feed", feed, "m/s")
    a_lim = np.array([check_positive(f"axis_accel.{a}", v, "m/s2")
                      for a, v in zip("xy", axis_accel, strict=True)])
    j_lim = np.array([check_positive(f"axis_jerk.{a}", v, "m/s3")
                      for a, v in zip("xy", axis_jerk, strict=True)])
    check = check or (lambda p: sample_violation(path, p, sample_time))
    scale = 1.0
    why = None
    for _ in range(RETRIES):
        profile = _plan(path, laps, feed, a_lim * scale, j_lim * scale, a_lim, j_lim,
                        sample_time, scale)
        why = check(profile)
        if why is None:
            return profile
        scale *= RETRY_FACTOR
    raise TrajectoryError(f"the limited feed keeps breaking a limit after lowering them to "
                          f"{scale / RETRY_FACTOR:.3g} of the given ones: {why}")


def _plan(path: Path, laps: int, feed: float, a_lim: np.ndarray, j_lim: np.ndarray,
          a_given: np.ndarray, j_given: np.ndarray, ts: float, scale: float) -> LimitedProfile:
    import toppra.algorithm as algo
    import toppra.constraint as constraint
    from scipy.ndimage import minimum_filter1d, uniform_filter1d

    logging.getLogger("toppra").setLevel(logging.ERROR)
    total = laps * path.length
    s_jump, d_kappa, normal = curvature_jumps(path, laps)
    with np.errstate(divide="ignore"):
        v_jump = np.min(np.sqrt(j_lim[None, :] * ts / (d_kappa[:, None] * np.abs(normal))),
                        axis=1) if len(s_jump) else np.zeros(0)
    grid = np.unique(np.concatenate([np.linspace(0.0, total, GRID_POINTS), s_jump]))
    limit_at = dict(zip(np.round(s_jump, 15), np.minimum(v_jump, feed), strict=True))

    def vlim(s: float) -> np.ndarray:
        # slightly above the feed, so toppra's solver (tolerance ~1e-5) cruises at it after the clip
        v = limit_at.get(round(float(s), 15), feed * (1.0 + 1e-4))
        t = np.abs(path.evaluate(np.array([s]))[1][0])
        bound = t * v + 1e-12 * feed
        return np.column_stack([-bound, bound])

    accel = constraint.JointAccelerationConstraint(
        np.column_stack([-a_lim, a_lim]),
        discretization_scheme=constraint.DiscretizationType.Interpolation)
    velocity = constraint.JointVelocityConstraintVarying(vlim)
    solver = algo.TOPPRA([velocity, accel], _ToppraPath(path, total), gridpoints=grid,
                         solver_wrapper="seidel")
    _sdd, sd, _, _ = solver.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None or not np.all(np.isfinite(sd)):
        raise TrajectoryError(f"toppra found no feed profile for {path.source or 'the path'} "
                              f"with axis accel {a_lim.tolist()} m/s2")
    x = np.minimum(np.maximum(np.asarray(sd, float), 0.0) ** 2, feed**2)
    a_t = max(float(np.max(np.abs(np.diff(x) / (2.0 * np.diff(grid))))), 1e-12)
    j_t = float(np.min(j_lim))
    window = 2.0 * a_t * feed / j_t
    step = min(window / 16.0, feed * ts, total / 2000.0)
    n = math.ceil(total / step) + 1
    s_fine = np.linspace(0.0, total, n)
    x_fine = np.interp(s_fine, grid, x)
    width = max(round(window / (s_fine[1] - s_fine[0])) | 1, 1)
    eroded = minimum_filter1d(x_fine, width, mode="nearest")
    smooth = uniform_filter1d(eroded, width, mode="nearest")
    smooth = np.minimum(smooth, x_fine)  # round-off of the mean: never above toppra's
    at_feed = minimum_filter1d(x_fine, 2 * width + 1, mode="nearest") >= feed**2
    smooth[at_feed] = feed**2
    smooth[0] = smooth[-1] = 0.0
    sd_fine = np.sqrt(np.maximum(smooth, 0.0))
    sd_fine[at_feed] = feed
    mean_speed = 0.5 * (sd_fine[:-1] + sd_fine[1:])
    if np.any(mean_speed <= 0):
        raise TrajectoryError(f"the limited feed stops part-way along {path.source or 'the path'}"
                              " (a speed limit of zero)")
    dt = np.diff(s_fine) / mean_speed
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    return LimitedProfile(length=total, feed=feed, axis_accel=tuple(a_given.tolist()),
                          axis_jerk=tuple(j_given.tolist()), scale=scale, s_grid=s_fine,
                          sd_grid=sd_fine, t_grid=t_grid)


def sample_violation(path: Path, profile: LimitedProfile, ts: float) -> str | None:
    """Why the samples of ``profile`` at :math:`kT_s` break an axis limit, or None."""
    t = np.arange(math.ceil(profile.duration / ts) + 1) * ts
    s, sd, sdd = profile.sample(t)
    _, _, a = path_kinematics(path, s, sd, sdd)
    for i, axis in enumerate("xy"):
        peak = float(np.max(np.abs(a[:, i])))
        if peak > profile.axis_accel[i] * (1 + 1e-9):
            return f"{axis} acceleration {peak:.4g} m/s2 > {profile.axis_accel[i]:g}"
        step = float(np.max(np.abs(np.diff(a[:, i])))) / ts
        if step > profile.axis_jerk[i] * (1 + 1e-9):
            return f"{axis} jerk {step:.4g} m/s3 > {profile.axis_jerk[i]:g}"
    return None
