"""RepetitiveControl on the batch backend (issue 28 item 1): its array protocol steps each
run's lap memory, so every run of a batch with the repetitive controller in the Reference
role equals its direct run (to the batch's 1e-12 tolerance, tests/batch/conftest.py), runs
with other gains and without the block mixed in."""

from __future__ import annotations

import numpy as np
import pytest

from components.learning import RepetitiveControl, RepetitiveParams
from orchestration.engines.batch import XP, BatchRun, run_batch
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.repetitive import lap_period
from orchestration.run import run

pytestmark = pytest.mark.integration

RC = {"Reference": "RepetitiveControl"}


@pytest.fixture(scope="module")
def circle(tmp_path_factory):
    """The paper's circle (Experiment 1, 5 laps) and its table's CSV."""
    table = EXPERIMENTS[0].reference()
    return table, str(table.to_csv(tmp_path_factory.mktemp("rc") / "circle.csv"))


def test_each_run_of_a_batch_with_the_repetitive_controller_equals_its_direct_run(
        circle, equals_direct):
    table, csv = circle
    given = {"Reference.table": csv, "Reference.lap_period": lap_period(table)}
    runs = [BatchRun(True, given, RC), BatchRun(True, {**given, "Reference.gain": 0.5}, RC),
            BatchRun(True, {})]
    outcomes = run_batch(table, runs, keep=range(len(runs)))
    for spec, got in zip(runs, outcomes, strict=True):
        equals_direct(got, run(table, backend="direct", parameters=spec.parameters,
                               blocks=spec.blocks))
    # the gains learn differently: the runs are not one run three times
    means = [o.metrics["mean_abs_e_contour_um"] for o in outcomes]
    assert len(set(means)) == 3


def test_a_run_whose_input_is_not_finite_is_reported_alone(circle) -> None:
    table, csv = circle
    params = RepetitiveParams(table=csv, lap_period=lap_period(table))
    blocks = [RepetitiveControl(params) for _ in range(2)]
    # the batch's namespace (components.arrays: numpy itself has no take, put, lerp)
    state = RepetitiveControl.array_state(XP, blocks, 1e-4)
    y, faults = RepetitiveControl.array_step(XP, state, [np.array([0.0, np.nan]),
                                                         np.array([0.0, 0.0])], 1e-4)
    mask, message = faults[0]
    assert list(mask) == [False, True] and message(1) == "input 'q.x' must be finite, got nan"
    assert not faults[1][0].any()
    assert [v[1] for v in y] == blocks[1].output_values()  # sample 0: no NaN in it
    assert [v[0] for v in y] == blocks[0].output_values()  # stepped: its step's outputs
