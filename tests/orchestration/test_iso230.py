"""ISO 230-4 figures and the reversal peaks against hand-made data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from orchestration.results.iso230 import (
    bidirectional_deviation,
    circle_figures,
    circular_deviation,
    least_squares_circle,
    radial_deviation,
    reversal_windows,
    reversals,
)

R, D = 5e-3, 0.7e-6           # nominal radius, radial deviation
CENTRE = (12e-6, -31e-6)      # offset of the measured circle
A = 0.4e-6                    # ripple amplitude: peak-to-peak 2 A


def circle(n=3600, ripple=A, k=4, radius=R + D, centre=CENTRE, phase=0.0):
    theta = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius + ripple * np.cos(k * theta + phase)
    return centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta)


def test_offset_circle_with_ripple_gives_F_and_G():
    x, y = circle()
    xc, yc, _r = least_squares_circle(x, y)
    # a ripple cos(k theta), k >= 2, is orthogonal to the centre's and radius' directions
    assert (xc, yc) == pytest.approx(CENTRE, abs=1e-12)
    assert radial_deviation(x, y, R) == pytest.approx(D, abs=1e-12)
    assert circular_deviation(x, y) == pytest.approx(2 * A, abs=1e-12)
    df = pd.DataFrame({"t": np.arange(len(x)) * 1e-4, "q_true.x": x, "q_true.y": y,
                       "q_ref.x": x, "q_ref.y": y, "v_ref.x": np.ones_like(x),
                       "v_ref.y": np.zeros_like(x)})
    figures = circle_figures(df, R, CENTRE)  # the whole "cruise": one revolution
    assert figures["F_um"] == pytest.approx(D * 1e6, abs=1e-6)
    assert figures["G_um"] == pytest.approx(2 * A * 1e6, abs=1e-6)
    assert figures["F_max_um"] == pytest.approx((D + A) * 1e6, abs=1e-6)
    assert figures["F_min_um"] == pytest.approx((D - A) * 1e6, abs=1e-6)


def test_bidirectional_band_of_two_shifted_circles():
    # cw and ccw radii differ by 2 d about the same centre, without ripple: G(b) = 2 d
    d = 0.25e-6
    cw, ccw = circle(ripple=0, radius=R + d), circle(ripple=0, radius=R - d)
    assert circular_deviation(*cw) == pytest.approx(0, abs=1e-12)
    assert bidirectional_deviation([cw, ccw]) == pytest.approx(2 * d, abs=1e-12)


def test_reversal_peaks_at_the_quadrants_of_a_circle():
    # v_ref of a ccw circle from just past (R, 0): v_y changes sign at 90 and 270 deg, v_x
    # at 180 and 360 deg; a bump of |e_contour| at each reversal is found there, with its height
    w = 2 * np.pi
    t = np.arange(0, 1.0, 1e-4)
    theta = w * t + 1e-3
    bumps = np.zeros_like(t)
    heights = {np.pi / 2: 1e-6, np.pi: 2e-6, 3 * np.pi / 2: 3e-6, 2 * np.pi: 4e-6}
    for angle, h in heights.items():
        bumps += h * np.exp(-(((theta - angle) / 0.01) ** 2))
    df = pd.DataFrame({"t": t, "q_ref.x": R * np.cos(theta), "q_ref.y": R * np.sin(theta),
                       "v_ref.x": -R * w * np.sin(theta), "v_ref.y": R * w * np.cos(theta),
                       "e_contour": bumps})
    found = reversals(df)
    assert [r["axis"] for r in found] == ["y", "x", "y", "x"]
    # the sampled peak of each bump: its height at the sample nearest its angle
    expected = [h * 1e6 * np.exp(-(np.min(np.abs(theta - angle)) / 0.01) ** 2)
                for angle, h in heights.items()]
    assert [r["peak_e_contour_um"] for r in found] == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx([1, 2, 3, 4], rel=1e-2)


def test_reversal_window_is_5_ms_before_to_50_ms_after():
    # reversals of x every 40 ms (v_x = cos(2 pi t / 80 ms)); y never reverses
    t = np.arange(0, 0.2, 1e-4)
    v_x = np.cos(2 * np.pi * (t + 0.01) / 0.08)
    windows = reversal_windows(t, v_x, np.ones_like(t))
    flips = [k for _, k, _, _ in windows]
    assert np.allclose(t[flips], [0.01, 0.05, 0.09, 0.13, 0.17], atol=1.5e-4)
    for _, k, lo, hi in windows:
        assert t[k] - t[lo] == pytest.approx(0.005, abs=1.5e-4)
        assert t[hi] - t[k] == pytest.approx(min(0.05, t[-1] - t[k]), abs=1.5e-4)


# --- the cruise (docs/metrics.md): exact circles unchanged, a rippled circle's cruise found

def _old_cruise_mask(df):
    """The cruise before the change: the speed within 1e-9 of the largest speed."""
    speed = np.hypot(df["v_ref.x"].to_numpy(), df["v_ref.y"].to_numpy())
    return np.abs(speed - speed.max()) <= 1e-9 * speed.max()


@pytest.mark.parametrize("diameter_mm, feed_mm_s, profile, laps", [
    (10.0, 15.0, "constant", 2),  # contouring circle-test's defaults
    *[(10.0, f, p, 2) for f in (5.0, 30.0) for p in ("constant", "limited")],  # docs/contours.md
    (10.0, 15.0, "limited", 2),
    *[(10.0, f, "limited", 1) for f in (5.0, 15.0, 30.0)],  # contouring benchmark
    (5.0, 30.0, "constant", 1),  # a ramp sample 2.5e-9 below the feed: the default's edge
])
def test_exact_circles_keep_their_cruise_bit_for_bit(diameter_mm, feed_mm_s, profile, laps):
    import warnings

    from orchestration.cli.trajectory import exact_reference
    from orchestration.results.iso230 import cruise_mask

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table, _ = exact_reference(None, f"circle:radius={diameter_mm / 2!r}", size_mm=None,
                                   feed_mm_s=feed_mm_s, laps=laps, feed_profile=profile)
    old = _old_cruise_mask(table.data)
    assert np.array_equal(cruise_mask(table.data), old)
    kept = np.flatnonzero(old)
    assert len(kept) == kept[-1] - kept[0] + 1  # one block: the span of the new rule is it


N_REV = 3600                  # samples per revolution of the synthetic cruise
H = 1e-4
R_REF = 1e-3                  # reference radius
V = R_REF * 2 * np.pi / (N_REV * H)
RAMP, BODY, TAIL = 400, int(2.5 * N_REV), 5


def _rippled_circle(ripple, overshoot, last):
    """A ccw circle of radius R_REF: a raised-cosine start ramp (its last sample 1.5e-5
    below V), a cruise at V (1 + ripple sin(2 pi k / 97)), then TAIL samples at
    V (1 + overshoot) (as the paper circle's spline before its stop ramp) and the stop
    ramp.  The reference angle integrates the speed and is shifted so that sample ``last``
    is at pi/8 (where cos 4 theta = 0: the seam of the last revolution weighs nothing).
    The true position: R + D + A cos 4 theta about CENTRE in the cruise (body and tail),
    20 um off the radius on the ramps."""
    j = np.arange(RAMP)
    v = np.concatenate([V * (1 - np.cos(np.pi * j / RAMP)) / 2,
                        V * (1 + ripple * np.sin(2 * np.pi * np.arange(BODY) / 97)),
                        np.full(TAIL, V * (1 + overshoot)),
                        V * (1 + np.cos(np.pi * (j + 1) / RAMP)) / 2])
    theta = np.concatenate([[0.0], np.cumsum(v[:-1] * H / R_REF)])
    theta += np.pi / 8 - theta[last]
    cruise = (np.arange(len(v)) >= RAMP) & (np.arange(len(v)) < RAMP + BODY + TAIL)
    r = np.where(cruise, R + D + A * np.cos(4 * theta), R + 20e-6)
    return pd.DataFrame({"t": np.arange(len(v)) * H,
                         "q_ref.x": R_REF * np.cos(theta), "q_ref.y": R_REF * np.sin(theta),
                         "v_ref.x": -v * np.sin(theta), "v_ref.y": v * np.cos(theta),
                         "q_true.x": CENTRE[0] + r * np.cos(theta),
                         "q_true.y": CENTRE[1] + r * np.sin(theta)})


def test_a_circle_whose_largest_speed_is_an_overshoot_gives_F_and_G():
    """The paper circle's case: the cruise holds V to 3e-10 (its ripple) but the largest
    speed is a 1.4e-6 overshoot in the last TAIL samples.  The band about the largest speed
    holds those TAIL samples only; the feed is the moving samples' median (within 3e-10 of
    V), so the cruise is the body, its last revolution ends at the body's last sample, and
    F = D, G = 2 A (the offset circle with its cos 4 theta ripple) to 1e-12 m."""
    from orchestration.results.iso230 import cruise_mask, feed_speed

    last = RAMP + BODY - 1
    df = _rippled_circle(3e-10, 1.4e-6, last)
    assert np.flatnonzero(_old_cruise_mask(df)).tolist() == list(range(last + 1, last + 1 + TAIL))
    speed = np.hypot(df["v_ref.x"], df["v_ref.y"]).to_numpy()
    assert feed_speed(speed) == pytest.approx(V, rel=3e-10)
    assert np.flatnonzero(cruise_mask(df)).tolist() == list(range(RAMP, last + 1))
    f = circle_figures(df, R, (0.0, 0.0))
    assert f["F_um"] * 1e-6 == pytest.approx(D, abs=1e-12)
    assert f["G_um"] * 1e-6 == pytest.approx(2 * A, abs=1e-12)
    assert (f["lsc_centre_x_um"] * 1e-6, f["lsc_centre_y_um"] * 1e-6) == pytest.approx(CENTRE,
                                                                                       abs=1e-12)


def test_a_wider_tolerance_takes_a_rippled_cruise_whole():
    """A cruise rippling 1e-6 (more than the default 1e-9): with rel = 1e-5 every cruise
    sample is at the feed (the ramps' nearest, 1.5e-5 below V, is not), the tail included,
    so the last revolution ends at the tail's last sample: F = D, G = 2 A to 1e-12 m."""
    from orchestration.results.iso230 import cruise_mask

    last = RAMP + BODY + TAIL - 1
    df = _rippled_circle(1e-6, 1.4e-6, last)
    assert np.flatnonzero(cruise_mask(df, rel=1e-5)).tolist() == list(range(RAMP, last + 1))
    f = circle_figures(df, R, (0.0, 0.0), rel=1e-5)
    assert f["F_um"] * 1e-6 == pytest.approx(D, abs=1e-12)
    assert f["G_um"] * 1e-6 == pytest.approx(2 * A, abs=1e-12)
    # the same with the feed given instead of estimated
    g = circle_figures(df, R, (0.0, 0.0), feed=V, rel=1e-5)
    assert (g["F_um"], g["G_um"]) == (f["F_um"], f["G_um"])


def test_feed_speed_is_the_median_of_the_moving_samples():
    from orchestration.results.iso230 import feed_speed

    # moving (> 2.5): 3, 4, 4, 4, 5 -> 4; the largest, 5, is an overshoot
    assert feed_speed(np.array([0.0, 1.0, 3.0, 4.0, 4.0, 4.0, 5.0, 2.0])) == 4.0
    assert np.isnan(feed_speed(np.zeros(4)))


@pytest.mark.parametrize("rel", [-1e-9, float("nan"), "wide"])
def test_a_bad_cruise_tolerance_is_refused(rel):
    from orchestration.results.iso230 import cruise_mask

    df = _rippled_circle(0.0, 0.0, RAMP)
    with pytest.raises(ValueError, match="cruise tolerance rel: expected a nonnegative fraction"):
        cruise_mask(df, rel=rel)


def test_the_paper_circle_has_a_cruise():
    """The paper's 150 um circle (EFD + spline): the band about its largest speed holds at
    most a sample; the cruise now starts where the feed planner's does and ends inside it,
    at most 1 ms before (the spline's overshoot at the end), and spans more than a lap."""
    from orchestration.experiments import EXPERIMENTS
    from orchestration.results.iso230 import cruise_mask

    ref = EXPERIMENTS[0].reference()
    df, planned = ref.data, ref.metadata["feed"]
    t = df["t"].to_numpy()
    assert _old_cruise_mask(df).sum() <= 1
    kept = np.flatnonzero(cruise_mask(df))
    h = ref.sample_time
    assert t[kept[0]] == pytest.approx(planned["cruise_start_s"], abs=h)
    assert planned["cruise_end_s"] - 1e-3 < t[kept[-1]] <= planned["cruise_end_s"]
    lap = np.pi * EXPERIMENTS[0].size / EXPERIMENTS[0].feed  # [s]
    assert t[kept[-1]] - t[kept[0]] > lap
