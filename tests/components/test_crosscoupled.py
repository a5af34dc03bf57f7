"""Koren's cross-coupled contour controller (ref. [4]): the law by hand, its closed loop."""

import math

import numpy as np
import pytest

from components.crosscoupled import CrossCoupledContour, CrossCoupledParams
from components.parameters import ParameterError, SignalError

H = 1e-4
V = 0.015
#: Kp, Kd by default (Table 1 rule): k C, k with k = 10 A.s/m, C = 700 1/s; and an integral
#: gain for the tests of the PID (its zero a decade below the PD zero, k C^2 / 10)
KP, KI, KD = 7000.0, 490000.0, 10.0
PID = CrossCoupledParams(Ki=KI)


def line(angle, t=0.0, speed=V):
    """A straight reference at ``angle`` [rad]: position at t, velocity, left unit normal."""
    c, s = math.cos(angle), math.sin(angle)
    return (speed * t * c, speed * t * s), (speed * c, speed * s), (-s, c)


def test_default_gains_follow_the_table1_rule():
    p = CrossCoupledParams()
    assert (p.Kp, p.Ki, p.Kd) == (KP, 0.0, KD)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 135.0, -100.0])
def test_offset_left_of_a_straight_line_is_pushed_back_right(angle_deg):
    # theta = angle: Cx = sin, Cy = cos.  The stage delta to the left of travel,
    # e = delta (-sin, cos): eps = -sin (-delta sin) + cos (delta cos) = delta (= -e_n).
    # First step: the sum is h delta (backward Euler), so u = (Kp + Ki h) delta and
    # i_c = u (sin, -cos): |i_c| = 7049 delta, along the right normal (back onto the line).
    delta, theta = 1e-6, math.radians(angle_deg)
    q_ref, v_ref, left = line(theta, 0.01)
    q = (q_ref[0] + delta * left[0], q_ref[1] + delta * left[1])
    ccc = CrossCoupledContour(PID)
    i_c = ccc.step(q_ref, v_ref, q, v_ref, H)
    assert ccc.state["eps"] == pytest.approx(delta, rel=1e-9)
    u = (KP + KI * H) * delta
    np.testing.assert_allclose(i_c, [u * math.sin(theta), -u * math.cos(theta)],
                               rtol=1e-9, atol=1e-15)
    assert i_c[0] * left[0] + i_c[1] * left[1] == pytest.approx(-7049e-6, rel=1e-9)


def test_tangential_error_gives_no_correction():
    # an error along the path has no component on the normal: eps = 0, i_c = 0
    theta = math.radians(30.0)
    q_ref, v_ref, _ = line(theta, 0.01)
    q = (q_ref[0] - 2e-6 * math.cos(theta), q_ref[1] - 2e-6 * math.sin(theta))
    ccc = CrossCoupledContour()
    i_c = ccc.step(q_ref, v_ref, q, v_ref, H)
    assert abs(ccc.state["eps"]) < 1e-19  # round-off of 1.5e-4 m: 1e-13 of the 2 um error
    np.testing.assert_allclose(i_c, [0.0, 0.0], atol=1e-15)


def test_outside_a_counter_clockwise_circle_is_pulled_in():
    # CCW circle of R = 150 um at phase 0.7 rad: theta = 0.7 + pi/2, so Cx = cos 0.7,
    # Cy = -sin 0.7 and the right normal (Cx, -Cy) is the outward radial (cos, sin).
    # delta outward: eps = -delta, i_c = -(Kp + Ki h) delta (cos 0.7, sin 0.7), inward.
    R, phi, delta = 150e-6, 0.7, 1e-6
    out = (math.cos(phi), math.sin(phi))
    q_ref = (R * out[0], R * out[1])
    v_ref = (-V * out[1], V * out[0])
    q = (q_ref[0] + delta * out[0], q_ref[1] + delta * out[1])
    ccc = CrossCoupledContour(PID)
    i_c = ccc.step(q_ref, v_ref, q, v_ref, H)
    assert ccc.state["eps"] == pytest.approx(-delta, rel=1e-9)
    np.testing.assert_allclose(i_c, [-7049e-6 * out[0], -7049e-6 * out[1]], rtol=1e-9)


def test_integral_sums_each_sample_and_derivative_uses_the_velocity_error():
    # along +x (Cx = 0, Cy = 1): eps = e_y.  Three steps at e_y = 1 um: the sum after
    # step k is k h e_y; u_3 = Kp e + Ki 3 h e = 7147 uA.  Then a velocity error of
    # 1e-4 m/s along +y at zero position error: u = Ki 3 h e + Kd 1e-4 = 147 + 1000 uA.
    ccc = CrossCoupledContour(PID)
    for _ in range(3):
        i_c = ccc.step((0.0, 0.0), (V, 0.0), (0.0, 1e-6), (V, 0.0), H)
    assert ccc.state["integral"] == pytest.approx(3 * H * 1e-6, rel=1e-12)
    assert i_c == pytest.approx((0.0, -(KP + 3 * KI * H) * 1e-6), rel=1e-12)
    i_c = ccc.step((0.0, 0.0), (V, 0.0), (0.0, 0.0), (V, 1e-4), H)
    assert i_c[1] == pytest.approx(-(KI * 3 * H * 1e-6 + KD * 1e-4), rel=1e-12)


def test_disabled_estimates_but_outputs_no_current():
    ccc = CrossCoupledContour(CrossCoupledParams(enabled=False))
    assert ccc.step((0.0, 0.0), (V, 0.0), (0.0, 1e-6), (V, 0.0), H) == (0.0, 0.0)
    assert ccc.state["eps"] == pytest.approx(1e-6, rel=1e-12)


def test_low_speed_holds_the_last_direction_and_nothing_before_motion():
    ccc = CrossCoupledContour(CrossCoupledParams(Ki=0.0))
    # at rest before any motion: no frame, no current, no estimate, nothing integrated
    assert ccc.step((0.0, 0.0), (0.0, 0.0), (0.0, 1e-6), (0.0, 0.0), H) == (0.0, 0.0)
    assert not ccc.state["has_frame"] and ccc.state["eps"] == 0.0 and ccc.state["integral"] == 0.0
    ccc.step((0.0, 0.0), (0.01, 0.0), (0.0, 0.0), (0.0, 0.0), H)  # +x: right normal -y
    assert (ccc.state["n.x"], ccc.state["n.y"]) == (0.0, -1.0)
    # stopped, and then below v_min along y: the +x direction is held, e_y = 1 um left
    for v_ref in ((0.0, 0.0), (0.0, 0.9e-5)):
        i_c = ccc.step((0.0, 0.0), v_ref, (0.0, 1e-6), v_ref, H)
        assert (ccc.state["n.x"], ccc.state["n.y"]) == (0.0, -1.0)
        assert ccc.state["eps"] == pytest.approx(1e-6, rel=1e-12)
        assert i_c == pytest.approx((0.0, -KP * 1e-6), rel=1e-12)


@pytest.mark.parametrize(("name", "value"), [("Kp", -1.0), ("Ki", float("nan")),
                                             ("Kd", float("inf")), ("v_min", 0.0)])
def test_bad_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        CrossCoupledParams(**{name: value})


def test_nan_inputs_are_refused_and_leave_the_state_unchanged():
    ccc = CrossCoupledContour()
    ccc.step((0.0, 0.0), (V, 0.0), (0.0, 1e-6), (V, 0.0), H)
    state = dict(ccc.state)
    with pytest.raises(SignalError, match="'v_ref'"):
        ccc.step((0.0, 0.0), (math.nan, 0.0), (0.0, 1e-6), (V, 0.0), H)
    for bad in ({"q": (0.0, math.nan)}, {"v": (math.nan, 0.0)}, {"q_ref": (math.nan, 0.0)}):
        args = {"q_ref": (0.0, 0.0), "v_ref": (V, 0.0), "q": (0.0, 1e-6), "v": (V, 0.0), **bad}
        with pytest.raises(SignalError, match="NaN"):
            ccc.step(args["q_ref"], args["v_ref"], args["q"], args["v"], H)
    assert dict(ccc.state) == state


def test_port_view_matches_the_typed_step():
    a, b = CrossCoupledContour(), CrossCoupledContour()
    u = [0.0, 0.0, V, 0.0, 1e-7, 2e-6, V, 1e-5]
    assert b.output_values() == [0.0, 0.0, 0.0]
    out = b.step_values(u, H)
    i_c = a.step((0.0, 0.0), (V, 0.0), (1e-7, 2e-6), (V, 1e-5), H)
    assert out == [i_c[0], i_c[1], a.state["eps"]]
    assert [p.name for p in CrossCoupledContour.OUTPUTS] == ["i_c.x", "i_c.y", "eps"]
    with pytest.raises(ParameterError, match="'h'"):
        b.step_values(u, 0.0)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_closed_loop_on_a_straight_line_matches_the_hand_derived_transfer_function(
        angle_deg, line_loop):
    # Along the left normal m the correction is i_c . m = u (Cx, -Cy) . (-Cx, Cy) = -u, so
    #   M s^2 E = -M (Kv s + Kp) E - Kt (Kd s + Kp_c + Ki / s) E + F:
    #   E / F = 1 / D1,  D1 = M s^2 + (M Kv + Kt Kd) s + (M Kp + Kt Kp_c) + Kt Ki / s,
    # against D0 = M s^2 + M Kv s + M Kp with the acceleration controller alone
    # (M = 0.3 kg, Kt = 4.3 N/A, Kp = 600 1/s2, Kv = 500 1/s).  At w = 100 rad/s, F = 0.01 N.
    angle, w, F, M, Kt = math.radians(angle_deg), 100.0, 0.01, 0.3, 4.3
    s = 1j * w
    d0 = M * s**2 + M * 500.0 * s + M * 600.0
    d1 = d0 + Kt * (KD * s + KP + KI / s)
    on = line_loop(CrossCoupledContour(PID), angle)
    off = line_loop(None, angle)
    assert on == pytest.approx(F / abs(d1), rel=0.01)
    assert off / on == pytest.approx(abs(d1) / abs(d0), rel=0.01)
    # along the tangent the block does nothing: the acceleration controller's D0 alone
    along = line_loop(CrossCoupledContour(PID), angle, "tangent")
    assert along == pytest.approx(F / abs(d0), rel=0.01)
