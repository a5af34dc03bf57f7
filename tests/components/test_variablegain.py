"""Koren and Lo's variable-gain cross-coupled controller: the curvature terms by hand."""

import math

import numpy as np
import pytest

from components.arrays import SCALAR
from components.crosscoupled import CrossCoupledContour, CrossCoupledParams
from components.parameters import SignalError
from components.variablegain import VariableGainCrossCoupled, path_curvature

H = 1e-4
V = 0.015
R = 150e-6
KP, KI = 7000.0, 490000.0
PID = CrossCoupledParams(Ki=KI)


def circle(phi, sense=1.0):
    """Reference on a circle of radius R about the origin at phase ``phi``; ``sense`` +1
    counter-clockwise, -1 clockwise: position, velocity, acceleration, outward unit."""
    out = (math.cos(phi), math.sin(phi))
    return ((R * out[0], R * out[1]), (-sense * V * out[1], sense * V * out[0]),
            (-V * V / R * out[0], -V * V / R * out[1]), out)


@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_curvature_of_a_circle_from_velocity_and_acceleration(sense):
    # v x a = V^3 / R turning left (counter-clockwise), -V^3 / R clockwise: kappa = +-1/R
    _, v, a, _ = circle(0.7, sense)
    assert path_curvature(SCALAR, 1e-5, 0.0, *v, *a) == pytest.approx(sense / R, rel=1e-12)
    # R = |v|^3 / |v x a| for any a: a tangential part adds nothing
    t = (v[0] / V, v[1] / V)
    k = path_curvature(SCALAR, 1e-5, 0.0, *v, a[0] + 3.0 * t[0], a[1] + 3.0 * t[1])
    assert k == pytest.approx(sense / R, rel=1e-9)


def test_curvature_is_held_below_v_min():
    assert path_curvature(SCALAR, 1e-5, 123.0, 0.0, 0.9e-5, 1.0, 0.0) == 123.0
    assert path_curvature(SCALAR, 1e-5, 123.0, 0.0, 0.0, 0.0, 0.0) == 123.0


@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_tangential_offset_on_a_circle_is_seen_by_its_curvature_term(sense):
    # The stage delta = 3 um along the tangent from the reference point: it is outside the
    # circle by sqrt(R^2 + delta^2) - R = delta^2 / 2R = 30 nm (to 1e-4), which the
    # cross-coupled estimate (direction only) does not see: eps_CCC = 0.  With the signed
    # curvature kappa = sense / R and e = delta t (e_n = 0):
    #   eps = -e_n - kappa |e|^2 / 2 = -sense delta^2 / 2R,
    # negative (right of travel) counter-clockwise, positive (left) clockwise: outside both.
    # i_c = (Kp + Ki h) eps (Cx, -Cy), Cx = sin th + kappa e_x / 2, Cy = cos th - kappa e_y / 2.
    delta, phi = 3e-6, 0.7
    q_ref, v_ref, a_ref, out = circle(phi, sense)
    t = (v_ref[0] / V, v_ref[1] / V)
    e = (delta * t[0], delta * t[1])
    q = (q_ref[0] + e[0], q_ref[1] + e[1])
    vg = VariableGainCrossCoupled(PID)
    i_c = vg.step(q_ref, v_ref, a_ref, q, v_ref, H)
    assert vg.state["kappa"] == pytest.approx(sense / R, rel=1e-12)
    assert vg.state["eps"] == pytest.approx(-sense * delta**2 / (2 * R), rel=1e-9)
    outside = math.hypot(*q) - R
    assert -sense * vg.state["eps"] == pytest.approx(outside, rel=1e-4)
    sin_t, cos_t = t[1], t[0]  # theta = atan2(v_y, v_x)
    cx = sin_t + 0.5 * vg.state["kappa"] * e[0]
    cy = cos_t - 0.5 * vg.state["kappa"] * e[1]
    u = (KP + KI * H) * vg.state["eps"]
    np.testing.assert_allclose(i_c, [u * cx, -u * cy], rtol=1e-9)
    assert i_c[0] * out[0] + i_c[1] * out[1] < 0  # inward, back onto the circle
    ccc = CrossCoupledContour()
    assert ccc.step(q_ref, v_ref, q, v_ref, H) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_radial_offset_on_a_circle():
    # delta = 1 um outward on the counter-clockwise circle: e_n = delta, |e| = delta,
    # eps = -delta - delta^2 / 2R = -1.00333 um (Koren and Lo's (r^2 - R^2) / 2R), and the
    # correction u (Cx, -Cy) with Cx = sin th + delta cos(phi) / 2R, -Cy = -cos th +
    # delta sin(phi) / 2R, i.e. (1 + delta / 2R) times the outward unit: inward, of size
    # (Kp + Ki h) delta (1 + delta / 2R)^2.
    delta, phi = 1e-6, 0.7
    q_ref, v_ref, a_ref, out = circle(phi)
    q = (q_ref[0] + delta * out[0], q_ref[1] + delta * out[1])
    vg = VariableGainCrossCoupled(PID)
    i_c = vg.step(q_ref, v_ref, a_ref, q, v_ref, H)
    assert vg.state["eps"] == pytest.approx(-delta - delta**2 / (2 * R), rel=1e-9)
    size = (KP + KI * H) * delta * (1 + delta / (2 * R)) ** 2
    np.testing.assert_allclose(i_c, [-size * out[0], -size * out[1]], rtol=1e-9)


def test_on_a_straight_line_it_is_the_cross_coupled_controller():
    # a_ref = 0: kappa = 0, the coefficients are sin, cos: the same numbers, step by step
    vg, ccc = VariableGainCrossCoupled(), CrossCoupledContour()
    th = math.radians(35.0)
    v_ref = (V * math.cos(th), V * math.sin(th))
    for k in range(5):
        q_ref = (v_ref[0] * k * H, v_ref[1] * k * H)
        q = (q_ref[0] + 1e-7 * k, q_ref[1] - 2e-7)
        v = (v_ref[0] + 1e-5, v_ref[1])
        assert vg.step(q_ref, v_ref, (0.0, 0.0), q, v, H) == ccc.step(q_ref, v_ref, q, v, H)
        assert (vg.state["eps"], vg.state["integral"]) == (ccc.state["eps"], ccc.state["integral"])


def test_ports_and_nan_acceleration():
    vg = VariableGainCrossCoupled(CrossCoupledParams(Ki=0.0))
    assert [p.name for p in vg.INPUTS] == ["q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y",
                                           "a_ref.x", "a_ref.y", "q.x", "q.y", "v.x", "v.y"]
    q_ref, v_ref, a_ref, _ = circle(1.1)
    u = [*q_ref, *v_ref, *a_ref, q_ref[0] + 1e-6, q_ref[1], *v_ref]
    assert vg.output_values() == [0.0, 0.0, 0.0, 0.0]
    got = vg.step_values(u, H)
    assert got[3] == pytest.approx(1 / R, rel=1e-12)
    assert got[:3] == [vg.state["i_c.x"], vg.state["i_c.y"], vg.state["eps"]]
    before = vg.output_values()
    with pytest.raises(SignalError, match="a_ref"):
        vg.step_values([*u[:4], math.nan, 0.0, *u[6:]], H)
    assert vg.output_values() == before
