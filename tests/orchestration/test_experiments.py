"""The paper's experiments: definitions and the one calibration."""

import pytest

from orchestration.experiments import EXPERIMENTS, FRICTION_SCALE, calibrate


def test_experiment_definitions_match_section_5():
    circle, freeform = EXPERIMENTS
    assert circle.size == pytest.approx(2 * 150e-6) and circle.feed == pytest.approx(15e-3)
    assert freeform.feed == pytest.approx(20e-3)
    assert circle.paper["acceleration"] == (2.511, 1.335)
    assert circle.paper["acceleration+contour"] == (0.272, 0.202)
    assert freeform.paper["acceleration"] == (1.896, 0.710)
    assert freeform.paper["acceleration+contour"] == (0.191, 0.234)


@pytest.mark.parametrize("feedback", ["parallel", "cascaded"])
def test_stored_calibration_is_what_the_fit_gives(feedback):
    # fitted on the acceleration-only circle to the paper's 2.511 um mean |e_n|
    assert calibrate(feedback) == pytest.approx(FRICTION_SCALE[feedback], rel=2e-3)
