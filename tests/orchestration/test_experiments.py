"""The paper's experiments: definitions, readings, the one calibration, the score."""

import math

import pandas as pd
import pytest

from components import AxisParams, StageParams
from components.stage import CALIBRATED_FRICTION_SCALE, NOMINAL_FC, NOMINAL_FS
from orchestration.experiments import (
    DEFAULT_READING,
    EXPERIMENTS,
    FRICTION_SCALE,
    NOMINAL_PLANT,
    READINGS,
    calibrate,
    reading,
    score,
)
from orchestration.run import RunError


def test_experiment_definitions_match_section_5():
    circle, freeform = EXPERIMENTS
    assert circle.size == pytest.approx(2 * 150e-6) and circle.feed == pytest.approx(15e-3)
    assert freeform.feed == pytest.approx(20e-3)
    assert circle.paper["acceleration"] == (2.511, 1.335)
    assert circle.paper["acceleration+contour"] == (0.272, 0.202)
    assert freeform.paper["acceleration"] == (1.896, 0.710)
    assert freeform.paper["acceleration+contour"] == (0.191, 0.234)


# the readings whose acceleration-only circle differs (Eq. 27's readings do not act there)
@pytest.mark.parametrize("name", ["literal", "cascaded", "zero-delay"])
def test_stored_calibration_is_what_the_fit_gives(name):
    # fitted on the acceleration-only circle to the paper's 2.511 um mean |e_n|
    assert calibrate(name) == pytest.approx(READINGS[name].friction_scale, rel=2e-3)


def test_readings_of_eq27_share_the_literal_calibration():
    # they only change the contour controller, which is off on the calibration run
    literal = READINGS["literal"]
    shared = [r for r in READINGS.values()
              if {k: v for k, v in r.parameters.items() if not k.startswith("Contour.")}
              == literal.parameters and (r.v_ahead, r.a_ahead) == (literal.v_ahead, literal.a_ahead)]
    assert {r.name for r in shared} >= {"literal", "k-per-mm", "power-rate"}
    assert {r.friction_scale for r in shared} == {literal.friction_scale}


def test_the_plant_default_is_the_calibrated_stage_of_the_default_reading():
    assert READINGS[DEFAULT_READING].friction_scale == CALIBRATED_FRICTION_SCALE
    assert FRICTION_SCALE["parallel"] == CALIBRATED_FRICTION_SCALE
    for axis in (StageParams().x, StageParams().y, AxisParams()):
        assert axis.Fc == pytest.approx(NOMINAL_FC * CALIBRATED_FRICTION_SCALE, rel=1e-12)
        assert axis.Fs == pytest.approx(NOMINAL_FS * CALIBRATED_FRICTION_SCALE, rel=1e-12)
    nominal = StageParams.nominal()
    assert (nominal.x.Fc, nominal.x.Fs, nominal.y.Fc, nominal.y.Fs) == (0.3, 0.36, 0.3, 0.36)
    assert NOMINAL_PLANT == {"Plant.Fc.x": 0.3, "Plant.Fs.x": 0.36,
                             "Plant.Fc.y": 0.3, "Plant.Fs.y": 0.36}


def test_at_least_three_readings_and_unknown_names_refused():
    assert len(READINGS) >= 3 and DEFAULT_READING in READINGS
    with pytest.raises(RunError, match="unknown reading 'bogus'; known: literal"):
        reading("bogus")


def test_score_is_the_mean_abs_log_ratio_over_the_seven_predicted_numbers():
    rows = []
    for exp in EXPERIMENTS:
        for controller, (n, t) in exp.paper.items():
            rows.append({"experiment": exp.name, "controller": controller,
                         "mean_abs_e_n_um": 2 * n, "mean_abs_e_t_um": t / 2,
                         "paper_mean_abs_e_n_um": n, "paper_mean_abs_e_t_um": t})
    assert score(pd.DataFrame(rows)) == pytest.approx(math.log(2), rel=1e-12)
    rows[0]["mean_abs_e_n_um"] = 1000.0  # the fitted number does not count
    assert score(pd.DataFrame(rows)) == pytest.approx(math.log(2), rel=1e-12)
