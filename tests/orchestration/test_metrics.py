"""True contour error and metrics, against geometry done by hand."""

import numpy as np
import pandas as pd
import pytest

from orchestration.results.metrics import contour_error, saturated_fraction, summarize


def test_distance_to_a_circle_is_radial_and_signed_outside_positive_for_ccw():
    R = 150e-6
    th = np.linspace(0, 2 * np.pi, 6284)  # 0.15 um between samples
    px, py = R * np.cos(th), R * np.sin(th)
    a = np.array([0.3, 1.7, 4.0])
    off = np.array([1e-6, -2e-6, 0.5e-6])
    e = contour_error((R + off) * np.cos(a), (R + off) * np.sin(a), px, py)
    # with the curvature correction the remaining error is far below a picometre
    np.testing.assert_allclose(e, off, atol=1e-12)
    # clockwise travel flips the sign (right of travel is inside)
    e_cw = contour_error((R + off) * np.cos(a), (R + off) * np.sin(a), px[::-1], py[::-1])
    np.testing.assert_allclose(e_cw, -off, atol=1e-12)


def test_distance_to_a_straight_path_with_repeated_samples():
    px = np.array([0.0, 0.0, 1.0, 2.0, 2.0])  # at rest at both ends
    py = np.zeros(5)
    e = contour_error(np.array([0.5, 1.5, 3.0]), np.array([-0.1, 0.2, 0.0]), px, py)
    # moving in +x, right of travel is -y; beyond the end the distance is to the end point
    np.testing.assert_allclose(e, [0.1, -0.2, 1.0])


def test_summarize_in_micrometres():
    m = summarize({"e_n": np.array([1e-6, -3e-6]), "e_t": np.array([0.0, 2e-6])})
    assert m["mean_abs_e_n_um"] == pytest.approx(2.0)
    assert m["rms_e_n_um"] == pytest.approx(np.sqrt(5.0))
    assert m["max_abs_e_t_um"] == pytest.approx(2.0)
    assert "mean_abs_e_contour_um" not in m


def test_saturated_fraction_counts_steps_with_either_axis_at_the_limit():
    x = np.array([0.0, 3.0, -3.0, 1.0, 2.999])
    y = np.array([0.0, 0.0, 0.0, -2.0, 0.0])
    assert saturated_fraction({"x": x, "y": y}, {"x": 3.0, "y": 2.0}) == pytest.approx(3 / 5)
    df = pd.DataFrame({"i_applied.x": x, "i_applied.y": y, "e_n": np.zeros(5)})
    df.attrs["parameters"] = {"Plant": {"i_max.x": 3.0, "i_max.y": 2.0}}
    assert summarize(df)["saturated_fraction"] == pytest.approx(3 / 5)
    df.attrs["parameters"] = {}  # the stage's default limit, 3 A
    assert summarize(df)["saturated_fraction"] == pytest.approx(2 / 5)
