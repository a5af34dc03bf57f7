"""The targets of issue 28 on the paper's Experiment 1 (whole experiments: integration)."""

from __future__ import annotations

import pytest

from orchestration.experiments import EXPERIMENTS
from orchestration.learning.ilc import LearningDesign
from orchestration.learning.repetitive import run_repetitive
from orchestration.learning.trials import run_trials

pytestmark = pytest.mark.integration
#: docs/tuning.md (c)'s bound: twice Table 1's loop's 0.0601 A.
NOISE_BOUND = 0.1202


@pytest.fixture(scope="module")
def circle():
    return EXPERIMENTS[0].reference()


def test_repetitive_control_last_lap_ten_times_below_the_first(circle):
    _, laps = run_repetitive(circle)
    whole = laps[laps["lap"] != "rest"]
    assert len(whole) == 5
    first, last = whole["mean_abs_e_contour_um"].iloc[0], whole["mean_abs_e_contour_um"].iloc[-1]
    assert last * 10 <= first
    assert (laps["saturated_fraction"] == 0).all()
    assert (laps["current_noise_A"] <= NOISE_BOUND).all()


def test_iterative_learning_trial_five_at_or_below_the_baseline(circle):
    trials = run_trials(circle, "circle", LearningDesign(), 5)
    table = trials.table
    assert table["mean_abs_e_contour_um"].iloc[5] <= 0.0264
    assert table["mean_abs_e_contour_um"].is_monotonic_decreasing  # above the floor
    assert table["current_noise_A"].iloc[-1] <= NOISE_BOUND
    assert (table["saturated_fraction"] == 0).all()
