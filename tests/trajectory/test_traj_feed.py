"""The feed profile: ruckig's jerk-limited ramps round a constant tangential feed."""

from __future__ import annotations

import numpy as np
import pytest

from trajectory import TrajectoryParameterError, plan_feed


@pytest.mark.parametrize(("length", "feed", "accel", "jerk"),
                         [(0.942e-3, 0.015, 1.0, 100.0), (11e-3, 0.020, 2.0, 50.0)])
def test_ramps_respect_limits_and_cruise_at_the_feed(length, feed, accel, jerk):
    profile = plan_feed(length, feed, max_accel=accel, max_jerk=jerk)
    ts = 1e-5
    t = np.arange(0, profile.duration + 3 * ts, ts)
    s, v, a = profile.sample(t)
    assert profile.reaches_feed
    assert s[0] == 0.0 and v[0] == 0.0 and a[0] == 0.0
    assert s[-1] == pytest.approx(length, rel=1e-12) and v[-1] == 0.0 and a[-1] == 0.0
    assert np.all(np.diff(s) >= -1e-18)
    assert v.max() <= feed * (1 + 1e-12)
    assert np.abs(a).max() <= accel * (1 + 1e-9)
    assert np.abs(np.diff(a) / ts).max() <= jerk * (1 + 1e-6)
    cruise = (t >= profile.cruise_start) & (t <= profile.cruise_end)
    np.testing.assert_allclose(v[cruise], feed, rtol=1e-12)
    # Time-optimal ramp: v/a + a/j if the acceleration limit is reached (v j >= a^2),
    # else the jerk-only ramp 2 sqrt(v/j).
    ramp = feed / accel + accel / jerk if feed * jerk >= accel**2 else 2 * np.sqrt(feed / jerk)
    assert profile.cruise_start == pytest.approx(ramp, rel=1e-9)


def test_short_path_never_cruises():
    profile = plan_feed(1e-5, 0.015)
    assert not profile.reaches_feed
    _, v, _ = profile.sample(np.linspace(0, profile.duration, 200))
    assert v.max() < 0.015


@pytest.mark.parametrize("kwargs", [{"feed": 0.0}, {"feed": -1.0}, {"feed": float("nan")},
                                    {"max_accel": 0.0}, {"max_jerk": -5.0}])
def test_non_positive_limits(kwargs):
    args = {"length": 1e-3, "feed": 0.01, **kwargs}
    with pytest.raises(TrajectoryParameterError, match="positive"):
        plan_feed(args.pop("length"), args.pop("feed"), **args)
