"""XYStage (Eq. 18): exactness, friction, measurement, limits, parameter checks."""

import dataclasses
import math

import numpy as np
import pytest

from components import AxisParams, LinearMotorAxis, ParameterError, StageParams, XYStage
from components.parameters import SignalError, flatten, with_values

H = 1e-4


def ideal_axis(**changes):
    base = {"friction": False, "resolution": 0.0, "travel": 10.0}
    return LinearMotorAxis(AxisParams(**{**base, **changes}), velocity_mode="ideal")


def test_constant_current_gives_kt_i_over_m_exactly():
    axis = ideal_axis(M=0.3, Kt=4.3, q0=1e-3)
    i = 0.25
    a = 4.3 * i / 0.3
    n = 5000
    for _ in range(n):
        axis.step(i, H)
    t = n * H
    np.testing.assert_allclose(axis.v, a * t, rtol=1e-12)
    np.testing.assert_allclose(axis.q, 1e-3 + 0.5 * a * t**2, rtol=1e-12)
    assert axis.F_dis == 0.0


def test_both_axes_use_their_own_mass():
    stage = XYStage(StageParams.ideal())
    for _ in range(100):
        stage.step(0.1, 0.1, H)
    np.testing.assert_allclose(stage.state["v.x"] / stage.state["v.y"], 0.9 / 0.3, rtol=1e-12)


def test_current_limit_clamps():
    axis = ideal_axis(i_max=2.0)
    axis.step(10.0, H)
    assert axis.i_applied == 2.0
    np.testing.assert_allclose(axis.v, 4.3 * 2.0 / 0.3 * H, rtol=1e-12)
    axis.step(-10.0, H)
    assert axis.i_applied == -2.0


def test_friction_opposes_motion_and_gives_terminal_velocity():
    # force above breakaway: terminal velocity where Kt i = Fc + sigma2 v (v >> vs)
    p = AxisParams(resolution=0.0, travel=10.0, Fc=0.3, Fs=0.36, sigma2=2.0, vs=1e-3)
    axis = LinearMotorAxis(p, velocity_mode="ideal")
    i = 0.5 / 4.3
    for _ in range(int(2.0 / H)):  # 13 mechanical time constants M / sigma2
        axis.step(i, H)
    v_term = (0.5 - 0.3) / 2.0
    np.testing.assert_allclose(axis.v, v_term, rtol=1e-3)
    assert axis.F_dis > 0  # opposes the positive velocity
    # coasting with zero current: friction decelerates and opposes the motion
    v_before = axis.v
    axis.step(0.0, H)
    assert axis.F_dis > 0 and axis.v < v_before


def test_sticks_below_breakaway_with_presliding_displacement():
    p = AxisParams(resolution=0.0, travel=10.0)
    axis = LinearMotorAxis(p, velocity_mode="ideal")
    F = 0.5 * p.Fs
    for k in range(int(0.3 / H)):
        axis.step(F / p.Kt, H)
        if k == int(0.15 / H):
            q_half = axis.q
    # at rest the bristles carry the whole force: sigma0 z = F (Eq. of LuGre, v = 0)
    np.testing.assert_allclose(axis.z, F / p.sigma0, rtol=1e-9)
    assert abs(axis.v) < 1e-12
    # stuck: a pre-sliding displacement of a few um, then no further motion
    assert 0 < axis.q < 3 * F / p.sigma0
    assert abs(axis.q - q_half) < 1e-12


def test_substeps_converge():
    """4 sub-steps (default) against 40 through velocity reversals."""
    results = []
    for n_sub in (4, 40):
        axis = LinearMotorAxis(AxisParams(resolution=0.0), "ideal", 2000.0, n_sub)
        q = []
        for k in range(3000):
            axis.step(0.2 * math.sin(2 * math.pi * 20 * k * H), H)
            q.append(axis.q)
        results.append(np.array(q))
    # second-order scheme: about 7 nm apart over +/-230 um strokes, 1e-4 relative
    assert np.max(np.abs(results[0] - results[1])) < 1e-8


def test_quantization_rounds_to_resolution():
    axis = LinearMotorAxis(AxisParams(resolution=1e-7, q0=0.123456789e-3, friction=False))
    np.testing.assert_allclose(axis.q_meas, 1235e-7, rtol=1e-12)
    assert axis.q == 0.123456789e-3


def test_filtered_velocity_lags_by_filter_and_half_sample():
    fc = 1000.0
    axis = LinearMotorAxis(AxisParams(friction=False, resolution=0.0, travel=10.0),
                           "filtered", fc)
    i = 0.1
    a = 4.3 * i / 0.3
    for _ in range(2000):
        axis.step(i, H)
    alpha = 1 - math.exp(-2 * math.pi * fc * H)
    # raw difference = v at mid-sample; first-order filter delays a ramp by (1-alpha)/alpha
    expected_lag = a * H * (0.5 + (1 - alpha) / alpha)
    np.testing.assert_allclose(axis.v - axis.v_meas, expected_lag, rtol=1e-6)


def test_ideal_plant_helper_switches_every_disturbance_off():
    p = StageParams.ideal()
    for axis in (p.x, p.y):
        assert not axis.disturbed and axis.resolution == 0.0
    assert p.velocity_mode == "ideal"


def test_nan_current_is_refused():
    with pytest.raises(SignalError, match=r"i\.x"):
        ideal_axis().step(float("nan"), H)


def test_travel_limit():
    axis = ideal_axis(travel=1e-6)
    with pytest.raises(RuntimeError, match="travel"):
        for _ in range(100):
            axis.step(1.0, H)


@pytest.mark.parametrize(
    ("changes", "name"),
    [({"M": 0.0}, "'M'"), ({"M": -1.0}, "'M'"), ({"Kt": float("nan")}, "'Kt'"),
     ({"sigma0": 0.0}, "'sigma0'"), ({"i_max": float("inf")}, "'i_max'")],
)
def test_bad_axis_parameters_name_the_parameter(changes, name):
    with pytest.raises(ParameterError, match=name):
        AxisParams(**changes)


def test_bad_stage_parameters_and_step():
    with pytest.raises(ValueError, match="'velocity_cutoff'"):
        StageParams(velocity_cutoff=0.0)
    with pytest.raises(ValueError, match="'velocity_mode'"):
        StageParams(velocity_mode="guess")
    with pytest.raises(ValueError, match="'h'"):
        ideal_axis().step(0.1, 0.0)
    with pytest.raises(ValueError, match="'h'"):
        ideal_axis().step(0.1, float("nan"))


def test_flat_parameter_names_round_trip():
    p = StageParams()
    flat = flatten(p)
    assert flat["M.x"] == 0.3 and flat["M.y"] == 0.9 and flat["n_substeps"] == 4
    q = with_values(p, {"M.y": 1.1, "friction.x": "false", "n_substeps": 8.0})
    assert q.y.M == 1.1 and q.x.friction is False and q.n_substeps == 8
    assert dataclasses.replace(q.y, M=0.9) == p.y
    with pytest.raises(ParameterError, match="known"):
        with_values(p, {"mass.x": 1.0})


def test_flat_axis_parameter_errors_name_the_axis():
    with pytest.raises(ParameterError, match=r"'M\.y' must be > 0"):
        with_values(StageParams(), {"M.y": 0.0})
