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
