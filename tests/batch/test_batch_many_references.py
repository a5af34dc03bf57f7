"""A batch whose runs follow different references (issue 20 item 3).

References of different lengths in one batch: each run equals its direct run on its own
reference to 1e-12 (the tolerance of ``test_batch_equals_direct``), its metrics cover its own
steps only (a reference of half the rows gives half the steps), and the path-dependent
metrics (the true contour error, the reversal windows) are those of its own path.
"""

from __future__ import annotations

import pytest

from orchestration.engines.batch import BatchRun, run_batch
from orchestration.run import RunError, run
from trajectory.circle import paper_circle
from trajectory.table import ReferenceTable


@pytest.fixture(scope="module")
def tables():
    full = paper_circle()  # Experiment 1's circle, one lap: 780 rows
    half = ReferenceTable(full.data.iloc[: len(full) // 2].reset_index(drop=True))
    small = paper_circle(radius=100e-6, feed=10e-3)  # another circle, another length
    return full, half, small


RUNS = [BatchRun(True, {}), BatchRun(True, {"Plant.M.x": 0.36}, {"Contour": "CrossCoupledContour"}),
        BatchRun(False, {}), BatchRun(True, {"Contour.k1": 12.0}),
        BatchRun(True, {}, {"Contour": "none"})]


@pytest.fixture(scope="module")
def batch(tables):
    refs = [tables[0], tables[1], tables[2], tables[1], tables[2]]
    return refs, run_batch(refs, RUNS, keep=range(len(RUNS)))


@pytest.mark.parametrize("r", range(len(RUNS)))
def test_each_run_equals_its_direct_run_on_its_own_reference(batch, r, equals_direct):
    refs, outs = batch
    spec, got = RUNS[r], outs[r]
    want = run(refs[r], contour=spec.contour, backend="direct", parameters=spec.parameters,
               blocks=spec.blocks)
    equals_direct(got, want)


def test_a_reference_of_half_the_rows_gives_half_the_steps(tables, batch):
    full, half, _ = tables
    _, outs = batch
    assert len(half) * 2 == len(full)
    assert outs[1].steps * 2 == outs[0].steps
    assert outs[0].simulated_time_s == pytest.approx(2 * outs[1].simulated_time_s, rel=1e-12)


def test_the_shorter_runs_metrics_are_its_own_steps_means(tables):
    """One run alone on the half reference and the same run beside a longer one: the same."""
    full, half, _ = tables
    alone = run_batch(half, [RUNS[0]])[0]
    beside = run_batch([full, half], [RUNS[0], RUNS[0]])[1]
    assert beside.steps == alone.steps == len(half)
    for key, value in alone.metrics.items():
        assert beside.metrics[key] == pytest.approx(value, rel=1e-12, nan_ok=True), key


def test_a_shared_reference_is_still_one_table():
    table = paper_circle()
    one = run_batch(table, RUNS[:2])
    many = run_batch([table, table], RUNS[:2])
    for a, b in zip(one, many, strict=True):
        assert a.metrics == b.metrics


def test_one_table_per_run_is_asked_for():
    with pytest.raises(RunError, match="one table per run"):
        run_batch([paper_circle()], RUNS[:2])
