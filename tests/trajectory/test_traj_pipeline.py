"""Section 3.3 end to end: the time-based splines (Eq. 17) against analytic numbers."""

from __future__ import annotations

import numpy as np
import pytest

from trajectory import TrajectoryParameterError, TrajectoryWarning, curve_kinematics, generate

R_PAPER = 150e-6  # Experiment 1: circle of 150 um radius ...
V_PAPER = 0.015  # ... at 15 mm/s


@pytest.fixture(scope="module")
def paper_circle(draw):
    image = draw.coverage_disk((330, 345), (170.3, 160.7), 140.0)
    return generate(image, size=2 * R_PAPER, feed=V_PAPER, harmonics=10)


@pytest.fixture(scope="module")
def freeform():
    from orchestration.experiments import SHAPES_DIR

    image = SHAPES_DIR / "freeform.png"
    return generate(image, size=4e-3, feed=0.020, harmonics=30)


def cruise(gen):
    t = gen.sampled.t
    return (t >= gen.profile.cruise_start) & (t <= gen.profile.cruise_end)


def test_paper_circle_speed_acceleration_and_radius(paper_circle):
    gen = paper_circle
    c = cruise(gen)
    assert c.sum() > 100
    speed = np.hypot(*gen.sampled.v[c].T)
    accel = np.hypot(*gen.sampled.a[c].T)
    radius = np.hypot(*gen.sampled.q.T)
    assert np.max(np.abs(speed / V_PAPER - 1)) < 1e-3
    assert np.max(np.abs(accel / (V_PAPER**2 / R_PAPER) - 1)) < 1e-2
    assert np.max(np.abs(radius - R_PAPER)) < 10e-9
    assert gen.speed_error < 1e-3


def test_one_lap_of_the_circle_takes_what_the_ramps_and_the_perimeter_say(paper_circle):
    gen = paper_circle
    perimeter = 2 * np.pi * R_PAPER
    assert gen.table.path_length == pytest.approx(perimeter, rel=1e-4)
    ramp = V_PAPER / 1.0 + 1.0 / 100.0  # default limits: 1 m/s^2, 100 m/s^3
    expected = perimeter / V_PAPER + ramp  # cruise time + one ramp's worth of lost time
    assert gen.profile.duration == pytest.approx(expected, rel=1e-3)
    assert len(gen.table) == int(np.ceil(gen.profile.duration / 1e-4 - 1e-6)) + 1


@pytest.mark.parametrize("name", ["paper_circle", "freeform"])
def test_spline_agrees_with_analytic_efd_derivatives(request, name):
    gen = request.getfixturevalue(name)
    _, s_dot, s_ddot = gen.profile.sample(gen.sampled.t)
    v, a = curve_kinematics(gen.efd, gen.sampled.u, s_dot, s_ddot)
    feed = gen.parameters.feed
    a_scale = np.hypot(*a.T).max()
    assert np.abs(gen.sampled.v - v).max() < 1e-4 * feed
    assert np.abs(gen.sampled.a - a).max() < 2e-3 * a_scale
    # Positions are the EFD curve at the feed's arc length, exactly.
    np.testing.assert_allclose(gen.sampled.q, gen.efd.position(gen.sampled.u), atol=1e-15)


@pytest.mark.parametrize("name", ["paper_circle", "freeform"])
def test_ramps_respect_limits_and_motion_starts_and_ends_at_rest(request, name):
    gen = request.getfixturevalue(name)
    p = gen.parameters
    t, v, a = gen.sampled.t, gen.sampled.v, gen.sampled.a
    speed = np.hypot(*v.T)
    moving = speed > 1e-3 * p.feed
    tangent = v[moving] / speed[moving, None]
    a_t = np.einsum("ij,ij->i", a[moving], tangent)
    assert np.abs(a_t).max() <= p.max_accel * (1 + 1e-3)
    # The spline follows the planned tangential acceleration to < 0.2 % of the limit; at
    # the profile's jerk switches, which fall between samples, its one-sample jerk
    # overshoots the limit by up to ~11 % (an acceleration deviation < 1e-3 m/s^2).
    _, _, s_ddot = gen.profile.sample(t[moving])
    assert np.abs(a_t - s_ddot).max() < 2e-3 * p.max_accel
    jerk_t = np.diff(a_t) / np.diff(t[moving])
    assert np.abs(jerk_t).max() <= p.max_jerk * 1.2
    assert speed.max() <= p.feed * (1 + 1e-4)
    np.testing.assert_array_equal(v[[0, -1]], 0.0)
    assert np.hypot(*a[0]) < 1e-6 * p.max_accel
    assert np.hypot(*a[-1]) < 1e-2 * p.max_accel
    # A whole lap ends where it started.
    assert np.hypot(*(gen.sampled.q[-1] - gen.sampled.q[0])) < 1e-9


def test_freeform_shape_is_a_few_mm_and_a_second_long(freeform):
    gen = freeform
    width, height = gen.efd.extent()
    assert max(width, height) == pytest.approx(4e-3, rel=1e-9)
    assert 0.4 < gen.table.duration < 2.0
    assert gen.error_px["max"] < 1.0
    assert gen.speed_error < 1e-3


def test_laps_direction_and_pixel_size(draw):
    image = draw.coverage_disk((120, 120), (60.0, 60.0), 40.0)
    one = generate(image, pixel_size=2e-6, feed=0.01, harmonics=5)
    assert max(one.efd.extent()) == pytest.approx(160e-6, rel=1e-3)
    two = generate(image, pixel_size=2e-6, feed=0.01, harmonics=5, laps=2)
    assert two.table.path_length == pytest.approx(2 * one.table.path_length, rel=1e-12)
    assert np.hypot(*(two.sampled.q[-1] - two.sampled.q[0])) < 1e-9
    assert two.sampled.u[-1] == pytest.approx(4 * np.pi, abs=1e-9)
    cw = generate(image, pixel_size=2e-6, feed=0.01, harmonics=5, direction="cw")

    def turning(gen):  # angular momentum about the centre: + for counter-clockwise
        q, v = gen.sampled.q, gen.sampled.v
        return np.sign(np.sum(q[:, 0] * v[:, 1] - q[:, 1] * v[:, 0]))

    assert turning(one) == 1 and turning(cw) == -1
    shifted = generate(image, pixel_size=2e-6, feed=0.01, harmonics=5, center=False)
    assert shifted.efd.a0 == pytest.approx(60.5 * 2e-6, rel=1e-3)
    assert shifted.efd.c0 == pytest.approx((120 - 0.5 - 60.0) * 2e-6, rel=1e-3)


def test_short_path_warns(draw):
    image = draw.coverage_disk((60, 60), (30.0, 30.0), 15.0)
    with pytest.warns(TrajectoryWarning, match="too short to reach the feed"):
        gen = generate(image, size=1e-6, feed=0.05, harmonics=3)
    assert np.isnan(gen.speed_error)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"size": 1e-3, "feed": 0.0}, "feed"),
    ({"size": 1e-3, "feed": -0.01}, "feed"),
    ({"size": 0.0}, "size"),
    ({"pixel_size": -1e-6}, "pixel_size"),
    ({"size": 1e-3, "sample_time": 0.0}, "sample_time"),
    ({"size": 1e-3, "pixel_size": 1e-6}, "exactly one"),
    ({}, "exactly one"),
    ({"size": 1e-3, "harmonics": 0}, "harmonics"),
    ({"size": 1e-3, "laps": 0}, "laps"),
    ({"size": 1e-3, "method": "snake"}, "method"),
    ({"size": 1e-3, "nonsense": 1}, "unknown"),
])
def test_bad_parameters_are_refused_before_reading_the_image(tmp_path, kwargs, match):
    with pytest.raises(TrajectoryParameterError, match=match):
        generate(tmp_path / "never-read.png", **kwargs)
