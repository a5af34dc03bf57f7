"""Eq. 15 and the sliding-mode contour controller (Eqs. 24-28)."""

import math

import numpy as np
import pytest

from components import ContourParams, SlidingModeContour, jacobian

H = 1e-4


@pytest.mark.parametrize("angle", np.linspace(0, 2 * np.pi, 13))
@pytest.mark.parametrize("speed", [1e-4, 0.015, 2.0])
def test_jacobian_is_orthonormal(angle, speed):
    J = np.array(jacobian(speed * math.cos(angle), speed * math.sin(angle))).reshape(2, 2)
    np.testing.assert_allclose(J @ J.T, np.eye(2), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(J), 1.0, rtol=1e-15)
    # Eq. 13: J maps the reference velocity to (0, ||v||)
    np.testing.assert_allclose(J @ [speed * math.cos(angle), speed * math.sin(angle)],
                               [0.0, speed], atol=1e-15 * max(1, speed))


def test_jacobian_undefined_at_zero_speed():
    with pytest.raises(ValueError, match=r"Eq\. 15"):
        jacobian(0.0, 0.0)


def circle_point(theta, R=150e-6, v=0.015):
    """Reference on a CCW circle: position, velocity, outward normal."""
    n = (math.cos(theta), math.sin(theta))
    return (R * n[0], R * n[1]), (-v * n[1], v * n[0]), n


def test_zero_errors_give_zero_output():
    q_ref, v_ref, _ = circle_point(0.7)
    cc = SlidingModeContour()
    assert cc.step(q_ref, v_ref, q_ref, v_ref, H) == (0.0, 0.0)
    assert cc.state["e_n"] == cc.state["e_t"] == cc.state["s_n"] == cc.state["s_t"] == 0.0


def test_normal_offset_is_pushed_back():
    delta = 1e-6
    q_ref, v_ref, n = circle_point(0.7)
    q = (q_ref[0] + delta * n[0], q_ref[1] + delta * n[1])  # outside the CCW circle
    cc = SlidingModeContour()
    i_c = cc.step(q_ref, v_ref, q, v_ref, H)
    np.testing.assert_allclose(cc.state["e_n"], delta, rtol=1e-9)
    np.testing.assert_allclose(cc.state["e_t"], 0.0, atol=1e-20)  # round-off of 1.5e-4 m
    # Eqs. 26-28: s_n = C11 delta, i_c = -k1 C11 delta n (back towards the path)
    np.testing.assert_allclose(i_c, [-10 * 700 * delta * n[0], -10 * 700 * delta * n[1]],
                               rtol=1e-9)


def test_tangential_lag_is_pushed_forward_with_k2():
    delta = 2e-6
    q_ref, v_ref, n = circle_point(2.0)
    tangent = (-n[1], n[0])
    q = (q_ref[0] - delta * tangent[0], q_ref[1] - delta * tangent[1])  # lagging
    cc = SlidingModeContour(ContourParams(k2=4.0, C22=300.0))
    i_c = cc.step(q_ref, v_ref, q, v_ref, H)
    np.testing.assert_allclose(cc.state["e_t"], -delta, rtol=1e-9)
    np.testing.assert_allclose(i_c, [4 * 300 * delta * tangent[0], 4 * 300 * delta * tangent[1]],
                               rtol=1e-9)


def test_velocity_error_enters_the_sliding_surface():
    q_ref, v_ref, n = circle_point(1.0)
    v = (v_ref[0] + 1e-4 * n[0], v_ref[1] + 1e-4 * n[1])
    cc = SlidingModeContour()
    cc.step(q_ref, v_ref, q_ref, v, H)
    np.testing.assert_allclose(cc.state["s_n"], 1e-4, rtol=1e-9)


def test_disabled_estimates_but_outputs_no_current():
    q_ref, v_ref, n = circle_point(0.3)
    q = (q_ref[0] + 1e-6 * n[0], q_ref[1] + 1e-6 * n[1])
    cc = SlidingModeContour(ContourParams(enabled=False))
    assert cc.step(q_ref, v_ref, q, v_ref, H) == (0.0, 0.0)
    np.testing.assert_allclose(cc.state["e_n"], 1e-6, rtol=1e-9)


def test_zero_speed_holds_the_last_frame_and_no_frame_before_motion():
    cc = SlidingModeContour()
    # at rest before any motion: no frame, nothing applied, no estimate
    assert cc.step((0.0, 0.0), (0.0, 0.0), (1e-6, 0.0), (0.0, 0.0), H) == (0.0, 0.0)
    assert not cc.state["has_frame"] and cc.state["e_n"] == 0.0
    # moving in +x: normal is -y (right of travel)
    cc.step((0.0, 0.0), (0.01, 0.0), (0.0, 0.0), (0.0, 0.0), H)
    assert (cc.state["n.x"], cc.state["n.y"]) == (0.0, -1.0)
    # stopped: the +x frame is held, an offset in -y is a positive normal error
    cc.step((0.0, 0.0), (0.0, 0.0), (0.0, -1e-6), (0.0, 0.0), H)
    assert (cc.state["n.x"], cc.state["n.y"]) == (0.0, -1.0)
    np.testing.assert_allclose(cc.state["e_n"], 1e-6, rtol=1e-12)
    # below v_min counts as stopped
    cc.step((0.0, 0.0), (0.0, 1e-6), (0.0, -1e-6), (0.0, 0.0), H)
    assert (cc.state["n.x"], cc.state["n.y"]) == (0.0, -1.0)


def test_bad_parameters():
    with pytest.raises(ValueError, match="'k1'"):
        ContourParams(k1=-1.0)
    with pytest.raises(ValueError, match="'v_min'"):
        ContourParams(v_min=0.0)
    with pytest.raises(ValueError, match="'C11'"):
        ContourParams(C11=float("nan"))


@pytest.mark.parametrize(("alpha", "unit"), [(1.0, 1.0), (1.0, 1e-3), (0.5, 1.0), (0.5, 1e-3)])
def test_reaching_law_exponent_and_length_unit(alpha, unit):
    # travel along +y: the path normal is +x; an error of 1 um along x, no velocity error
    ctrl = SlidingModeContour(ContourParams(alpha=alpha, length_unit=unit))
    i_c = ctrl.step((0.0, 0.0), (0.0, 0.015), (1e-6, 0.0), (0.0, 0.015), 1e-4)
    s_n = 700.0 * 1e-6  # m/s, Eq. 26
    assert ctrl.state["s_n"] == pytest.approx(s_n, rel=1e-12)
    assert i_c[0] == pytest.approx(-10.0 * (s_n / unit) ** alpha, rel=1e-12)  # Eq. 27
    assert i_c[1] == 0.0


def test_reaching_law_keeps_the_sign_and_refuses_a_nonpositive_exponent():
    ctrl = SlidingModeContour(ContourParams(alpha=0.5))
    i_c = ctrl.step((0.0, 0.0), (0.0, 0.015), (-4e-6, 0.0), (0.0, 0.015), 1e-4)
    assert i_c[0] == pytest.approx(10.0 * math.sqrt(700.0 * 4e-6), rel=1e-12)
    with pytest.raises(ValueError, match="'alpha' must be > 0"):
        ContourParams(alpha=0.0)
