"""AccelerationDOB (Eqs. 19-23, 29): both readings of Eq. 21, the observer of Eq. 22."""

import math

import numpy as np
import pytest

from components import AccelerationDOB, AxisParams, DOBParams, LinearMotorAxis, ParameterError
from components.dob import DOBAxisParams

H = 1e-4
ZERO = (0.0, 0.0)


def test_cascaded_and_parallel_readings_of_eq21():
    e_p, e_v, a_ref, i_c = 1e-6, 1e-4, 0.1, 0.01
    c = 0.3 / 4.3
    for feedback, a_des in (
        ("cascaded", a_ref - 500 * (e_v + 600 * e_p)),  # -0.25 m/s^2
        ("parallel", a_ref - 500 * e_v - 600 * e_p),  # 0.0494 m/s^2
    ):
        dob = AccelerationDOB(DOBParams(feedback=feedback))
        i_x, i_y = dob.step((0.0, 0.0), ZERO, (a_ref, 0.0), (e_p, 0.0), (e_v, 0.0),
                            (i_c, 0.0), H)
        # first step: the observer starts from a zero estimate, so i = c a_des + i_c
        np.testing.assert_allclose(i_x, c * a_des + i_c, rtol=1e-12)
        assert i_y == 0.0


def closed_loop_with_bias(F_bias, discretization, n):
    """DOB + ideal-measurement axis held at 0 against a constant force; i_dis_hat history."""
    axis = LinearMotorAxis(AxisParams(friction=False, resolution=0.0, F_bias=F_bias),
                           velocity_mode="ideal")
    dob = AccelerationDOB(DOBParams(discretization=discretization))
    history = []
    for _ in range(n):
        i_x, _ = dob.step(ZERO, ZERO, ZERO, (axis.q_meas, 0.0), (axis.v_meas, 0.0), ZERO, H)
        history.append(dob.state["i_dis_hat.x"])
        axis.step(i_x, H)
    return np.array(history)


def test_constant_disturbance_is_estimated_within_one_percent_after_5_over_g():
    F, g, Kt = 0.5, 1000.0, 4.3
    n = round(5 / g / H)  # 50 samples
    est = closed_loop_with_bias(F, "zoh", n + 1)
    assert abs(est[n] - F / Kt) < 0.01 * F / Kt


def test_zoh_observer_follows_the_first_order_response_of_eq22_exactly():
    F, g, Kt = 0.5, 1000.0, 4.3
    est = closed_loop_with_bias(F, "zoh", 200)
    k = np.arange(200)
    # Eq. 22 sampled: i_dis (1 - exp(-g k h)); exact for the ZOH-consistent gain
    np.testing.assert_allclose(est, F / Kt * (1 - np.exp(-g * k * H)), rtol=1e-9, atol=1e-15)


def test_continuous_gain_observer_is_first_order_to_within_the_gain_error():
    F, g, Kt = 0.5, 1000.0, 4.3
    est = closed_loop_with_bias(F, "continuous", 200)
    k = np.arange(200)
    expected = F / Kt * (1 - np.exp(-g * k * H))
    # L = g instead of (1 - exp(-g h)) / h: an error of g h / 2 = 5 % of the estimate
    np.testing.assert_allclose(est[20:], expected[20:], rtol=0.06)
    assert abs(est[-1] - F / Kt) < 0.01 * F / Kt


def test_observer_off_means_no_compensation():
    dob = AccelerationDOB(DOBParams(dob=False))
    for _ in range(10):
        dob.step(ZERO, ZERO, ZERO, ZERO, (1e-3, 0.0), ZERO, H)
    assert dob.state["i_dis_hat.x"] == 0.0


def test_port_view_matches_step():
    a, b = AccelerationDOB(), AccelerationDOB()
    u = [1e-6, 2e-6, 1e-3, -1e-3, 0.5, 0.2, 0.0, 3e-6, 1.1e-3, -0.9e-3, 0.01, -0.02]
    for _ in range(5):
        y = a.step_values(u, H)
        i = b.step(tuple(u[0:2]), tuple(u[2:4]), tuple(u[4:6]), tuple(u[6:8]), tuple(u[8:10]),
                   tuple(u[10:12]), H)
        assert y[:2] == list(i)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"Mn": 0.0}, "'Mn'"), ({"Ktn": -4.3}, "'Ktn'"), ({"Kp": math.nan}, "'Kp'")],
)
def test_bad_axis_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        DOBAxisParams(**kwargs)


def test_bad_observer_parameters_and_step():
    with pytest.raises(ValueError, match="'g'"):
        DOBParams(g=0.0)
    with pytest.raises(ValueError, match="'feedback'"):
        DOBParams(feedback="series")
    with pytest.raises(ValueError, match="'h'"):
        AccelerationDOB().step(ZERO, ZERO, ZERO, ZERO, ZERO, ZERO, -1e-4)
