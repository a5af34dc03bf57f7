"""The batch's running metrics are its runs' own series summed step by step, to the bit
(issue 27 item 4: the accumulator made flat in N changed no metric).

Each run of a batch is kept (its full time series recorded) and its metrics are worked out
again from its own rows, the old way: every sum added in the order of the steps (``numpy``'s
``cumsum`` is sequential), the maxima and the reversal peaks from the whole series
(:func:`orchestration.results.iso230.path_metrics`), the saturated steps counted.  The batch
must give exactly those numbers, with the flush buffer as it is and with one of two steps
(so the buffer's bound in bytes moves every flush boundary and changes no bit), for one
reference and for several of different lengths (the k-d tree over several paths and the
reversal windows of a reference shared by a subset of the runs).
"""

from __future__ import annotations

import numpy as np
import pytest

from components import AxisParams
from orchestration.engines import batch_metrics
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.metric_keys import UM
from orchestration.results.iso230 import path_metrics
from orchestration.results.metrics import ERROR_SIGNALS, PathDistance
from trajectory.circle import paper_circle
from trajectory.table import ReferenceTable

RUNS = [
    BatchRun(True, {}),
    BatchRun(False, {"Plant.M.x": 0.33}),
    BatchRun(True, {}, {"Contour": "none"}),
    BatchRun(True, {"Plant.M.y": 0.8}, {"Contour": "CrossCoupledContour"}),
    BatchRun(True, {}, {"Contour": "TaskFrameContour"}),
    BatchRun(True, {"Plant.i_max.x": 0.35, "Plant.i_max.y": 0.5}),  # at its current limit
    BatchRun(True, {"Plant.F_bias.x": 20.0}),  # leaves its travel at 35 ms
]


@pytest.fixture(scope="module")
def tables():
    full = paper_circle()  # one lap: 780 steps, 3 reversals
    half = ReferenceTable(full.data.iloc[: len(full) // 2].reset_index(drop=True))
    return full, half, paper_circle(radius=200e-6, feed=20e-3)  # another path and length


def _summed(df, i_max: tuple[float, float]) -> dict[str, float]:
    """A run's metrics from its own rows, each sum added step by step."""
    n = len(df)
    out: dict[str, float] = {}
    for name in ERROR_SIGNALS:
        e = df[name].to_numpy() * UM
        out[f"mean_abs_{name}_um"] = float(np.cumsum(np.abs(e))[-1] / n)
        out[f"rms_{name}_um"] = float(np.sqrt(np.cumsum(e * e)[-1] / n))
        out[f"max_abs_{name}_um"] = float(np.max(np.abs(e)))
    hit = ((np.abs(df["i_applied.x"].to_numpy()) >= i_max[0] * batch_metrics.AT_LIMIT)
           | (np.abs(df["i_applied.y"].to_numpy()) >= i_max[1] * batch_metrics.AT_LIMIT))
    out["saturated_fraction"] = float(np.count_nonzero(hit) / n)
    out.update(path_metrics(df))
    return out


def _check(outs, runs) -> None:
    for spec, got in zip(runs, outs, strict=True):
        params = spec.parameters or {}
        i_max = (params.get("Plant.i_max.x", AxisParams().i_max),
                 params.get("Plant.i_max.y", AxisParams().i_max))
        assert got.results is not None and len(got.results.df) == got.steps
        want = _summed(got.results.df, i_max)
        assert {k: repr(v) for k, v in got.metrics.items()} == {k: repr(v) for k, v in want.items()}


@pytest.fixture(params=["bounded in bytes", "two steps", "numpy metrics", "core, chunks",
                        "core, chunks of a few steps"])
def buffer(request, monkeypatch):
    """How the steps reach the metrics: the numpy blocks step by step into the buffer (its
    bound in bytes, a flush every other step), accumulated in C or in numpy; the runs on the
    core (``CONTOURING_CORE=native``), a chunk of steps at once (as large as fits, or 2)."""
    if request.param == "two steps":  # a flush every other step, whatever N
        monkeypatch.setattr(batch_metrics, "BUFFER_BYTES", 16 * len(RUNS))
    if request.param == "numpy metrics":
        monkeypatch.setattr(batch_metrics, "metrics_core", lambda: None)
    if request.param.startswith("core"):
        if batch_metrics.metrics_core() is None:
            pytest.skip("the native core is not built")
        monkeypatch.setenv("CONTOURING_CORE", "native")
    if request.param == "core, chunks of a few steps":
        from orchestration.engines import batch_native

        monkeypatch.setattr(batch_native, "CHUNK_BYTES", 3 * 8 * 6 * len(RUNS))
    return request.param


def test_one_reference_the_metrics_are_each_runs_own_step_order_sums(tables, buffer):
    outs = run_batch(tables[0], RUNS, keep=range(len(RUNS)))
    assert not outs[6].complete and outs[6].steps < len(tables[0])  # the failing corner
    assert outs[5].metrics["saturated_fraction"] > 0  # the saturating corner
    _check(outs, RUNS)


def test_several_references_the_metrics_are_each_runs_own_step_order_sums(tables, buffer):
    refs = [tables[i % 3] for i in range(len(RUNS))]
    outs = run_batch(refs, RUNS, keep=range(len(RUNS)))
    assert outs[1].steps == len(tables[1]) and outs[2].steps == len(tables[2])
    _check(outs, RUNS)


def test_the_accumulator_buffer_is_bounded_in_bytes_not_steps_times_runs(tables):
    # 1 run: the most steps; 10,000 runs: one step a flush (80 kB a signal, one row)
    full = tables[0]
    one = batch_metrics.BatchMetrics([full], np.zeros(1, int), np.ones((2, 1)))
    many = batch_metrics.BatchMetrics([full], np.zeros(10_000, int), np.ones((2, 10_000)))
    assert one.steps == batch_metrics.MAX_STEPS
    assert many.steps == 1
    fifty = batch_metrics.BatchMetrics([full], np.zeros(50, int), np.ones((2, 50)))
    assert fifty.steps == batch_metrics.BUFFER_BYTES // (8 * 50) == 163
    # the reversal windows are kept per reference: one peak per window and run.  The lap
    # starts at the circle's right (velocity +y): y reverses at the top, x at the left, y at
    # the bottom; the lap ends at the right as x would turn: 3 windows
    assert [p.shape for p in many.peak] == [(3, 10_000)]


def test_one_path_its_2d_tree_gives_the_distances_of_the_tree_of_several(tables, monkeypatch):
    full, _, big = tables
    x, y = full.data["q_ref.x"].to_numpy(), full.data["q_ref.y"].to_numpy()
    rng = np.random.default_rng(3)
    px, py = x + rng.normal(0, 5e-6, len(x)), y + rng.normal(0, 5e-6, len(x))
    one = PathDistance(x, y)
    several = PathDistance([(x, y), (big.data["q_ref.x"], big.data["q_ref.y"])])
    assert one.tree.m == 2 and several.tree.m == 3
    want = several(px, py, 0)
    assert one(px, py).tobytes() == want.tobytes()
    monkeypatch.setattr(PathDistance, "CHUNK", 7)  # chunks of 7 points: the same bits
    assert one(px, py).tobytes() == want.tobytes()
