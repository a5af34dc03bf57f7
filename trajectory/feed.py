"""Feed profile along the path: constant tangential feed with jerk-limited start and stop.

The paper drives its contours at constant tangential velocity (Section 3.3). A stage at
rest cannot jump to that speed, so the arc length :math:`s(t)` follows a time-optimal,
jerk-limited profile from rest at :math:`s = 0` to rest at :math:`s = L`, planned by
`ruckig <https://ruckig.com>`_:

.. math::

    0 \\le \\dot s \\le v_f, \\qquad |\\ddot s| \\le a_{max}, \\qquad |\\dddot s| \\le j_{max},

which ramps up, cruises at exactly the feed :math:`v_f` and ramps down (seven phases).
If the path is too short to reach the feed the profile never cruises and
:attr:`FeedProfile.reaches_feed` is ``False``.

The profile is planned with continuous duration (the cruise speed is then exactly the feed)
and sampled at :math:`t_k = k T_s`; the last sample is the first one at or after the end of
the motion, where the state is the final one: at rest at :math:`s = L`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from trajectory.defaults import DEFAULT_MAX_ACCEL, DEFAULT_MAX_JERK
from trajectory.errors import TrajectoryError, check_positive


@dataclass(frozen=True)
class FeedProfile:
    """A planned arc-length profile :math:`s(t)` (SI units).

    Attributes
    ----------
    length : float
        Path length L, m.
    feed, max_accel, max_jerk : float
        Limits the profile was planned with: m/s, m/s2, m/s3.
    duration : float
        Time from rest to rest, s.
    cruise_start, cruise_end : float
        Interval of constant feed, s (equal when the feed is not reached).
    """

    length: float
    feed: float
    max_accel: float
    max_jerk: float
    duration: float
    cruise_start: float
    cruise_end: float
    _trajectory: Trajectory = field(repr=False, compare=False)

    @property
    def reaches_feed(self) -> bool:
        """Whether the profile cruises at the feed for a while."""
        return self.cruise_end > self.cruise_start

    def cruising(self, t: np.ndarray) -> np.ndarray:
        """Which of the times ``t`` [s] are in the cruise at the feed."""
        t = np.asarray(t, float)
        return (t >= self.cruise_start) & (t <= self.cruise_end)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length, speed and tangential acceleration at times t (held after the end).

        Returns
        -------
        s, s_dot, s_ddot : numpy.ndarray
            m, m/s, m/s2.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, len(t)))
        traj = self._trajectory
        end = traj.duration
        for i, ti in enumerate(t):
            p, v, a = traj.at_time(min(max(ti, 0.0), end))
            out[:, i] = p[0], v[0], a[0]
        out[0, t >= end] = 1.0
        out[1:, t >= end] = 0.0
        out *= self.length  # planned on the path normalised to unit length
        return out[0], out[1], out[2]

    def summary(self) -> dict:
        """JSON-ready description."""
        return {
            "length_m": self.length,
            "feed_m_s": self.feed,
            "max_accel_m_s2": self.max_accel,
            "max_jerk_m_s3": self.max_jerk,
            "duration_s": self.duration,
            "cruise_start_s": self.cruise_start,
            "cruise_end_s": self.cruise_end,
            "reaches_feed": self.reaches_feed,
            "planner": "ruckig (time-optimal, jerk-limited, continuous duration)",
        }


def plan_feed(
    length: float,
    feed: float,
    *,
    max_accel: float = DEFAULT_MAX_ACCEL,
    max_jerk: float = DEFAULT_MAX_JERK,
) -> FeedProfile:
    """Plan the jerk-limited, constant-feed arc-length profile with ruckig.

    Parameters
    ----------
    length : float
        Path length L to cover, m (> 0).
    feed : float
        Tangential feed :math:`v_f`, m/s (> 0).
    max_accel : float
        Tangential acceleration limit, m/s2 (> 0).
    max_jerk : float
        Tangential jerk limit, m/s3 (> 0).

    Returns
    -------
    FeedProfile

    Raises
    ------
    TrajectoryParameterError
        If a value is not a positive number.
    TrajectoryError
        If ruckig cannot plan the motion.
    """
    length = check_positive("path length", length, "m")
    feed = check_positive("feed", feed, "m/s")
    max_accel = check_positive("max_accel", max_accel, "m/s2")
    max_jerk = check_positive("max_jerk", max_jerk, "m/s3")
    # Plan on the path normalised to unit length so ruckig's tolerances are relative.
    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.current_velocity = [0.0]
    inp.current_acceleration = [0.0]
    inp.target_position = [1.0]
    inp.target_velocity = [0.0]
    inp.target_acceleration = [0.0]
    inp.max_velocity = [feed / length]
    inp.max_acceleration = [max_accel / length]
    inp.max_jerk = [max_jerk / length]
    trajectory = Trajectory(1)
    result = Ruckig(1).calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise TrajectoryError(
            f"ruckig could not plan the feed profile (result {result}) for L = {length} m, "
            f"feed {feed} m/s, accel {max_accel} m/s2, jerk {max_jerk} m/s3"
        )
    profile = trajectory.profiles[0][0]
    phases = np.asarray(profile.t, dtype=float)
    start = float(phases[:3].sum())
    cruise = float(phases[3])
    cruising = cruise > 0.0 and abs(profile.v[3] - feed / length) <= 1e-9 * feed / length
    end = start + cruise if cruising else start
    return FeedProfile(
        length=length,
        feed=feed,
        max_accel=max_accel,
        max_jerk=max_jerk,
        duration=float(trajectory.duration),
        cruise_start=start,
        cruise_end=end,
        _trajectory=trajectory,
    )
