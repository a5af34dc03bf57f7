"""The polar contour controller ([11]) and its circle check."""

import math

import numpy as np
import pytest

from components.parameters import ParameterError, SignalError
from components.polar import (
    NotACircleError,
    PolarContour,
    PolarParams,
    check_circle_reference,
    check_reference,
)

H = 1e-4
V = 0.015
R = 150e-6
#: the first step's proportional + integral gain: Kp + Ki h = 7000 A/m (Ki = 0 by default)
KPI = 7000.0


@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_outside_the_circle_is_pulled_in_whatever_the_sense(sense):
    # delta outward at phase 0.7: e_r = delta, u = (Kp + Ki h) delta, i_c = -u u_r
    delta, phi = 1e-6, 0.7
    u_r = (math.cos(phi), math.sin(phi))
    q = ((R + delta) * u_r[0], (R + delta) * u_r[1])
    v = (-sense * V * u_r[1], sense * V * u_r[0])
    pc = PolarContour()
    i_c = pc.step(q, v, H)
    assert pc.state["e_r"] == pytest.approx(delta, rel=1e-9)
    np.testing.assert_allclose(i_c, [-KPI * delta * u_r[0], -KPI * delta * u_r[1]], rtol=1e-9)


def test_radial_velocity_is_the_derivative_term_and_tangential_offsets_do_not_count():
    # on the circle 2 um along it from the reference point (its phase is not an input):
    # e_r = 0; a radial velocity dv = 1e-4 m/s outward: u = Kd dv = 1 mA, inward
    phi, dv = 2.2 + 2e-6 / R, 1e-4
    u_r = (math.cos(phi), math.sin(phi))
    pc = PolarContour()
    i_c = pc.step((R * u_r[0], R * u_r[1]),
                  (-V * u_r[1] + dv * u_r[0], V * u_r[0] + dv * u_r[1]), H)
    assert abs(pc.state["e_r"]) < 1e-19
    np.testing.assert_allclose(i_c, [-10.0 * dv * u_r[0], -10.0 * dv * u_r[1]], rtol=1e-9,
                               atol=1e-15)


def test_another_centre_and_radius():
    # centre (1, -2) mm, R = 1 mm; the stage 3 um inside at the top: e_r = -3 um,
    # i_c = +7000 * 3e-6 (0, 1): outward
    p = PolarParams(centre_x=1e-3, centre_y=-2e-3, R=1e-3)
    pc = PolarContour(p)
    i_c = pc.step((1e-3, -2e-3 + 1e-3 - 3e-6), (-V, 0.0), H)
    assert pc.state["e_r"] == pytest.approx(-3e-6, rel=1e-9)
    np.testing.assert_allclose(i_c, [0.0, KPI * 3e-6], rtol=1e-9, atol=1e-15)


def test_at_the_centre_the_last_direction_is_held_and_none_before():
    pc = PolarContour(PolarParams(Ki=0.0))
    assert pc.step((0.0, 0.0), (0.0, 0.0), H) == (0.0, 0.0)  # no direction yet
    assert not pc.state["has_frame"] and pc.state["e_r"] == 0.0 and pc.state["integral"] == 0.0
    pc.step((R, 0.0), (0.0, V), H)
    assert (pc.state["u_r.x"], pc.state["u_r.y"]) == (1.0, 0.0)
    i_c = pc.step((0.0, 0.0), (0.0, 0.0), H)  # at the centre: r - R = -R along +x held
    assert (pc.state["u_r.x"], pc.state["u_r.y"]) == (1.0, 0.0)
    assert pc.state["e_r"] == -R
    assert i_c == pytest.approx((7000.0 * R, 0.0), rel=1e-12)


def test_nan_inputs_and_bad_parameters():
    pc = PolarContour()
    pc.step((R, 0.0), (0.0, V), H)
    before = (dict(pc.state), pc.output_values())
    with pytest.raises(SignalError, match="'q'"):
        pc.step((math.nan, 0.0), (0.0, V), H)
    with pytest.raises(SignalError, match="'v'"):
        pc.step((R, 0.0), (0.0, math.nan), H)
    assert (dict(pc.state), pc.output_values()) == before
    for name, value in (("R", 0.0), ("tolerance", -1e-9), ("Kd", -1.0), ("centre_x", math.inf)):
        with pytest.raises(ParameterError, match=f"'{name}'"):
            PolarParams(**{name: value})
    assert [p.name for p in PolarContour.INPUTS] == ["q.x", "q.y", "v.x", "v.y"]
    assert PolarContour().step_values([R, 0.0, 0.0, V], H) == [0.0, 0.0, 0.0]


def test_circle_check_accepts_the_circle_in_any_sequence(circle):
    ref = circle(R, V, 0.1)
    check_circle_reference(ref["q_ref.x"], ref["q_ref.y"])  # numpy arrays
    check_circle_reference(list(ref["q_ref.x"]), tuple(ref["q_ref.y"]))
    # within the tolerance (0.1 um), not beyond
    check_circle_reference(ref["q_ref.x"] * (1 + 0.09e-6 / R), ref["q_ref.y"])
    with pytest.raises(NotACircleError):
        check_circle_reference(ref["q_ref.x"] * (1 + 0.11e-6 / R), ref["q_ref.y"])


def test_circle_check_names_what_is_wrong(circle):
    ref = circle(R, V, 0.1)
    x, y = ref["q_ref.x"], ref["q_ref.y"]
    # the right circle about another centre: the message names the parameters to set and
    # the centre the path's extent has, (5, 0) um
    with pytest.raises(NotACircleError) as info:
        check_circle_reference(x + 5e-6, y, name="Contour")
    message = str(info.value)
    for text in ("Contour.R", "Contour.centre_x", "Contour.tolerance", "150 um",
                 "centred at (5,"):
        assert text in message
    # an ellipse: refused, not a circle of R about the origin
    with pytest.raises(NotACircleError, match="off the circle"):
        check_circle_reference(x, 0.8 * y)
    with pytest.raises(NotACircleError, match="sample 3 "):
        check_circle_reference([R, 0.0, -R, math.nan], [0.0, R, 0.0, 0.0])
    with pytest.raises(NotACircleError, match="as many"):
        check_circle_reference([R, 0.0], [0.0])
    with pytest.raises(NotACircleError, match="at least one"):
        check_circle_reference([], [])
    assert issubclass(NotACircleError, ParameterError)


def test_the_pre_run_hook_reads_the_table_columns(circle):
    ref = circle(R, V, 0.1)
    check_reference(ref, PolarParams())
    with pytest.raises(NotACircleError, match=r"Contour\.R = 140 um"):
        check_reference(ref, PolarParams(R=140e-6))
