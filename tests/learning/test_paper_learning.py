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


def test_every_block_at_or_below_the_baseline_at_every_trial_reading_q_true(circle):
    """Issue 28's targets, like for like (its baseline read q_true): its plain per-axis ILC
    (u <- u - 0.7 Q[e], Q 2nd-order 300 Hz forward and backward) against each block's
    default design, trials 0 .. 10, within (L5)'s floor tolerance of 1 nm; trial 10 at or
    below 0.0110 um; no trial above the one before by more than 1 nm."""
    delta = 0.001
    baseline = LearningDesign(q_cutoff=300.0, q_order=2, filter_u=False, gamma_first=None,
                              pad="odd")
    base = run_trials(circle, "circle", baseline, 10, signal="q_true").table
    for design in (LearningDesign(), LearningDesign("CrossCoupledILC", gamma_n=0.7,
                                                    gamma_t=0.35)):
        m = run_trials(circle, "circle", design, 10, signal="q_true").table
        mine, theirs = m["mean_abs_e_contour_um"].to_numpy(), base["mean_abs_e_contour_um"].to_numpy()
        assert (mine <= theirs + delta).all()
        assert mine[5] <= 0.0264 and mine[10] <= 0.0110
        assert (mine[1:] <= mine[:-1] + delta).all()
        assert m["current_noise_A"].iloc[-1] <= NOISE_BOUND
