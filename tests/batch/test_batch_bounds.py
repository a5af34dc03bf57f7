"""The batch's memory bound (issue 30, "Bounded resources"): a batch larger than the
machine is refused before anything is built, naming what to give less of."""

from __future__ import annotations

import time

import pytest

from orchestration.engines import batch
from orchestration.engines.batch import BatchRun, batch_bytes, run_batch
from orchestration.engines.prerun import RunError
from trajectory.circle import paper_circle


def test_the_estimate_adds_the_runs_state_the_records_and_the_series():
    # 10 runs x 16 kB, plus 100 steps x 8 B x (1 record x 64 signals + 2 series x 10 runs)
    assert batch_bytes(10, 100, 1, 2) == 10 * 16_000 + 8 * 100 * (64 + 20) == 227_200
    assert batch_bytes(0, 100, 0, 3) == 0


def test_a_batch_beyond_the_bound_is_refused_at_once(monkeypatch):
    table = paper_circle()  # 780 rows
    runs = [BatchRun(True, {})] * 50
    need = batch_bytes(50, len(table), 0, 4)
    monkeypatch.setattr(batch, "MAX_BATCH_BYTES", need - 1)
    start = time.perf_counter()
    with pytest.raises(RunError) as caught:
        run_batch(table, runs, series=["Controller.i.x", "Controller.i.y", "Plant.q.x", "Plant.q.y"])
    assert time.perf_counter() - start < 5.0  # refused before any system is built or stepped
    assert "a batch of 50 runs of 780 steps keeping 0 records and 4 series" in str(caught.value)
    assert caught.value.parameters == ("runs", "keep", "series")


def test_a_batch_within_the_bound_runs(monkeypatch):
    table = paper_circle()
    monkeypatch.setattr(batch, "MAX_BATCH_BYTES", batch_bytes(2, len(table), 0, 0))
    outcomes = run_batch(table, [BatchRun(True, {}), BatchRun(False, {})])
    assert all(o.complete for o in outcomes)
