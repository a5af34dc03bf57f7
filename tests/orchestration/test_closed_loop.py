"""The paper's loop (Fig. 4) through the master with the direct backend."""

import numpy as np
import pytest

from components import StageParams
from components.parameters import flatten
from orchestration.engines.master import simulate
from orchestration.system import SystemDescriptionError, paper_system

R, V = 150e-6, 0.015  # Experiment 1: 150 um radius at 15 mm/s
RAMP = 0.02


def run_circle(circle, contour, stage, duration=0.3, mode="gauss-seidel", **extra):
    ref = circle(R, V, duration, RAMP)
    values = {f"Plant.{k}": v for k, v in flatten(stage).items()}
    values.update({"Plant.q0.x": R, "Plant.q0.y": 0.0, **extra})
    system = paper_system(contour).with_parameters(values)
    res = simulate(system, ref, mode=mode)
    assert res.complete, res.error
    cols = {c: res.values[:, i] for i, c in enumerate(res.columns)}
    steady = cols["t"] > RAMP + 0.01
    e_contour = np.hypot(cols["q_true.x"], cols["q_true.y"]) - R  # true distance, CCW circle
    return cols, steady, e_contour


@pytest.mark.parametrize("feedback", ["parallel", "cascaded"])
def test_ideal_plant_tracks_the_circle_within_10_nm(circle, feedback):
    cols, steady, e_contour = run_circle(circle, False, StageParams.ideal(),
                                         **{"Controller.feedback": feedback})
    assert np.max(np.abs(e_contour[steady])) < 10e-9
    # Eq. 24 estimate agrees with the true contour error on the ideal plant
    np.testing.assert_allclose(cols["e_n"][steady], e_contour[steady], atol=2e-9)


def test_continuous_gain_dob_is_much_worse_on_the_ideal_plant(circle):
    _, steady, e_zoh = run_circle(circle, False, StageParams.ideal())
    _, _, e_cont = run_circle(circle, False, StageParams.ideal(),
                              **{"Controller.discretization": "continuous"})
    # continuous gain: i_dis_hat error ~ (g h / 2) c |a|, a normal bias of ~0.25 um
    assert np.mean(np.abs(e_cont[steady])) > 20 * np.mean(np.abs(e_zoh[steady]))


@pytest.mark.parametrize("mode", ["gauss-seidel", "jacobi"])
def test_contour_controller_lowers_normal_error_with_mismatch_and_friction(circle, mode):
    stage = StageParams()
    heavier = {"Plant.M.x": 0.36, "Plant.M.y": 1.08}  # 20 % payload the controller ignores
    without, steady, _ = run_circle(circle, False, stage, mode=mode, **heavier)
    with_cc, _, _ = run_circle(circle, True, stage, mode=mode, **heavier)
    assert np.mean(np.abs(with_cc["e_n"][steady])) < np.mean(np.abs(without["e_n"][steady]))
    # the disabled contour controller applies nothing but still estimates
    assert np.all(without["i_c.x"] == 0.0) and np.any(without["e_n"] != 0.0)


def test_unknown_parameter_names_the_known_ones():
    with pytest.raises(SystemDescriptionError, match=r"Plant\.mass.*M\.x"):
        paper_system().with_parameters({"Plant.mass": 1.0})
