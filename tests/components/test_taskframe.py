"""The task-frame contour controller ([9], [10]): the law by hand, its closed loop."""

import math

import numpy as np
import pytest

from components.parameters import ParameterError, SignalError
from components.taskframe import TaskFrameContour, TaskFrameParams

H = 1e-4
V = 0.015
R = 150e-6
KP, KI, KD = 7000.0, 490000.0, 10.0


def on_line(angle_deg, t=0.01):
    """Reference on a line at ``angle_deg``: position, velocity, right normal, tangent."""
    th = math.radians(angle_deg)
    c, s = math.cos(th), math.sin(th)
    return (V * t * c, V * t * s), (V * c, V * s), (s, -c), (c, s)


def test_defaults_follow_the_table1_rule():
    p = TaskFrameParams()
    assert (p.Kp_n, p.Ki_n, p.Kd_n, p.Kp_t, p.Ki_t, p.Kd_t, p.Kff) == (
        KP, 0.0, KD, KP, 0.0, KD, 0.0)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, -120.0])
def test_offset_left_of_a_line_is_pushed_right_by_the_normal_pid(angle_deg):
    # delta to the left: e_n = -delta (Eq. 24, n right of travel), e_t = 0; the first
    # step's sum is h e_n, so u_n = -(Kp_n + Ki_n h) delta and i_c = -u_n n = 7049 delta n
    delta = 1e-6
    q_ref, v_ref, n, _ = on_line(angle_deg)
    q = (q_ref[0] - delta * n[0], q_ref[1] - delta * n[1])
    tf = TaskFrameContour(TaskFrameParams(Ki_n=KI))
    i_c = tf.step(q_ref, v_ref, (0.0, 0.0), q, v_ref, H)
    assert tf.state["e_n"] == pytest.approx(-delta, rel=1e-9)
    assert abs(tf.state["e_t"]) < 1e-19
    np.testing.assert_allclose(i_c, [7049e-6 * n[0], 7049e-6 * n[1]], rtol=1e-9, atol=1e-15)


def test_lag_along_a_line_is_pushed_forward_by_the_tangential_pd():
    # delta behind: e_t = -delta; Ki_t = 0: u_t = -Kp_t delta, i_c = -u_t t = 7000 delta t;
    # a tangential velocity deficit dv adds Kd_t dv along t
    delta, dv = 2e-6, 1e-4
    q_ref, v_ref, _, tan = on_line(30.0)
    q = (q_ref[0] - delta * tan[0], q_ref[1] - delta * tan[1])
    v = (v_ref[0] - dv * tan[0], v_ref[1] - dv * tan[1])
    tf = TaskFrameContour()
    i_c = tf.step(q_ref, v_ref, (0.0, 0.0), q, v, H)
    assert tf.state["e_t"] == pytest.approx(-delta, rel=1e-9)
    size = KP * delta + KD * dv
    np.testing.assert_allclose(i_c, [size * tan[0], size * tan[1]], rtol=1e-9)


def test_curvature_feed_forward_on_a_circle():
    # CCW circle, phase 0.7, no error: a_ref = -(V^2 / R) u_r, the right normal is u_r, so
    # a_n = n . a_ref = -V^2 / R = -1.5 m/s2 and i_c = Kff a_n n: with Kff = 0.3 / 4.3
    # A.s2/m (the x axis's Mn / Ktn) 0.1047 A towards the centre.  Kff = 0: nothing.
    phi = 0.7
    out = (math.cos(phi), math.sin(phi))
    q_ref = (R * out[0], R * out[1])
    v_ref = (-V * out[1], V * out[0])
    a_ref = (-V * V / R * out[0], -V * V / R * out[1])
    tf = TaskFrameContour(TaskFrameParams(Kff=0.3 / 4.3))
    i_c = tf.step(q_ref, v_ref, a_ref, q_ref, v_ref, H)
    want = -0.3 / 4.3 * 1.5
    np.testing.assert_allclose(i_c, [want * out[0], want * out[1]], rtol=1e-9)
    assert TaskFrameContour().step(q_ref, v_ref, a_ref, q_ref, v_ref, H) == (0.0, 0.0)


def test_equal_gains_are_the_same_pid_on_each_axis():
    # J^T diag(u) J with equal gains: i_c = -((Kp + Ki h) e + Kd e_v) per axis, any frame
    p = TaskFrameParams(Ki_n=KI, Ki_t=KI)
    tf = TaskFrameContour(p)
    e, ev = (1.3e-6, -0.4e-6), (2e-5, 3e-5)
    q_ref, v_ref, _, _ = on_line(47.0)
    i_c = tf.step(q_ref, v_ref, (0.0, 0.0), (q_ref[0] + e[0], q_ref[1] + e[1]),
                  (v_ref[0] + ev[0], v_ref[1] + ev[1]), H)
    want = [-((KP + KI * H) * e[j] + KD * ev[j]) for j in (0, 1)]
    np.testing.assert_allclose(i_c, want, rtol=1e-9)


def test_low_speed_holds_the_last_frame_and_nothing_before_motion():
    tf = TaskFrameContour(TaskFrameParams(Ki_n=0.0))
    assert tf.step((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 1e-6), (0.0, 0.0), H) == (0.0, 0.0)
    assert not tf.state["has_frame"] and tf.state["e_n"] == tf.state["e_t"] == 0.0
    assert (tf.state["integral_n"], tf.state["integral_t"]) == (0.0, 0.0)
    tf.step((0.0, 0.0), (0.01, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), H)  # +x
    for v_ref in ((0.0, 0.0), (0.0, 0.9e-5)):  # stopped, then slow along y: +x held
        i_c = tf.step((0.0, 0.0), v_ref, (0.0, 0.0), (0.0, 1e-6), v_ref, H)
        assert (tf.state["n.x"], tf.state["n.y"]) == (0.0, -1.0)
        assert tf.state["e_n"] == pytest.approx(-1e-6, rel=1e-12)
        assert i_c == pytest.approx((0.0, -KP * 1e-6), rel=1e-12)


@pytest.mark.parametrize(("name", "value"), [("Kp_n", -1.0), ("Kd_t", float("nan")),
                                             ("Kff", float("inf")), ("v_min", 0.0)])
def test_bad_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        TaskFrameParams(**{name: value})


def test_nan_inputs_are_refused_and_leave_the_state_unchanged():
    tf = TaskFrameContour()
    good = {"q_ref": (0.0, 0.0), "v_ref": (V, 0.0), "a_ref": (0.0, 0.0), "q": (0.0, 1e-6),
            "v": (V, 0.0)}
    tf.step(*good.values(), H)
    state = (dict(tf.state), tf.output_values())
    with pytest.raises(SignalError, match="'v_ref'"):
        tf.step(*{**good, "v_ref": (V, math.nan)}.values(), H)
    for port in ("q_ref", "a_ref", "q", "v"):
        with pytest.raises(SignalError, match="NaN"):
            tf.step(*{**good, port: (math.nan, 0.0)}.values(), H)
    assert (dict(tf.state), tf.output_values()) == state
    with pytest.raises(ParameterError, match="'h'"):
        tf.step(*good.values(), -H)


def test_port_view():
    assert [p.name for p in TaskFrameContour.OUTPUTS] == ["i_c.x", "i_c.y", "e_n", "e_t"]
    a, b = TaskFrameContour(), TaskFrameContour()
    u = [0.0, 0.0, V, 0.0, 0.1, 0.2, 1e-7, 2e-6, V, 1e-5]
    i_c = a.step((0.0, 0.0), (V, 0.0), (0.1, 0.2), (1e-7, 2e-6), (V, 1e-5), H)
    assert b.step_values(u, H) == [*i_c, a.state["e_n"], a.state["e_t"]]


def test_closed_loop_on_a_line_matches_the_hand_derived_transfer_functions(line_loop):
    # On a line the frame is constant; with equal masses each direction is a scalar loop
    # (M = 0.3 kg, Kt = 4.3 N/A, Kp = 600 1/s2, Kv = 500 1/s), a force F along it:
    #   normal:  E / F = 1 / (D0 + Kt (Kd_n s + Kp_n + Ki_n / s)),
    #   tangent: E / F = 1 / (D0 + Kt (Kd_t s + Kp_t)),   D0 = M s^2 + M Kv s + M Kp,
    # at w = 100 rad/s, F = 0.01 N; the line at 30 degrees.
    angle, F, M, Kt, s = math.radians(30.0), 0.01, 0.3, 4.3, 100j
    d0 = M * s**2 + M * 500.0 * s + M * 600.0
    normal = line_loop(TaskFrameContour(TaskFrameParams(Ki_n=KI)), angle, "normal")
    tangent = line_loop(TaskFrameContour(TaskFrameParams(Ki_n=KI)), angle, "tangent")
    assert normal == pytest.approx(F / abs(d0 + Kt * (KD * s + KP + KI / s)), rel=0.01)
    assert tangent == pytest.approx(F / abs(d0 + Kt * (KD * s + KP)), rel=0.01)
