"""The batch's metrics in C (``orchestration/engines/batch_metrics_core.py``,
``fmus/native/core/metrics.c``) equal the numpy accumulation to the bit.

- the true contour error: :class:`CorePath` against :class:`PathDistance` on points near the
  paper's five-lap circle, the free-form contour and several paths at once (each point to its
  own), on vertices, on segment midpoints (two vertices equally near: scipy's pick), far away
  from the path, and on a path at rest (one point);
- the accumulation: the metrics of :class:`BatchMetrics` fed the same random steps, with the
  core and with numpy (``metrics_core`` None), including dead runs and currents at the limit;
- a whole batch: ``run_batch`` with the C metrics and with ``CONTOURING_CORE=python``.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from orchestration.engines import batch_metrics, batch_metrics_core
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.engines.batch_metrics import BatchMetrics
from orchestration.engines.batch_metrics_core import CorePath, metrics_core
from orchestration.experiments import EXPERIMENTS
from orchestration.results.metrics import PathDistance
from trajectory.circle import paper_circle

core = metrics_core()
pytestmark = pytest.mark.skipif(core is None, reason="the native core is not built")


@pytest.fixture(scope="module")
def paths():
    circle = EXPERIMENTS[0].reference()  # five laps: every point near five vertices
    free = EXPERIMENTS[1].reference()
    return [(t.data["q_ref.x"].to_numpy(), t.data["q_ref.y"].to_numpy()) for t in (circle, free)]


def _points(px, py, n, scale, rng):
    """Points near random samples of a path, plus its vertices and segment midpoints."""
    i = rng.integers(0, len(px) - 1, n)
    x = px[i] + rng.normal(0.0, scale, n)
    y = py[i] + rng.normal(0.0, scale, n)
    mid_x, mid_y = 0.5 * (px[i[:50]] + px[i[:50] + 1]), 0.5 * (py[i[:50]] + py[i[:50] + 1])
    return np.concatenate([x, px[i[:50]], mid_x]), np.concatenate([y, py[i[:50]], mid_y])


def _measure(path, x, y, which):
    cp = CorePath(core, path)
    out = np.empty((1, len(x)))
    w = np.ascontiguousarray(which, dtype=np.int64)
    cp.measure(x.reshape(1, -1), y.reshape(1, -1), w, None, None, out, np.empty(len(x), np.int64))
    return out[0]


def _same_bits(a, b):
    assert a.shape == b.shape
    assert np.array_equal(a.view(np.int64), b.view(np.int64)), np.flatnonzero(a != b)[:10]


@pytest.mark.parametrize("scale", [1e-9, 1e-6, 1e-4, 1e-2])
def test_one_path_the_c_distance_is_path_distances_to_the_bit(paths, scale):
    rng = np.random.default_rng(7)
    for px, py in paths:
        path = PathDistance(px, py)
        x, y = _points(px, py, 3000, scale, rng)
        _same_bits(_measure(path, x, y, np.zeros(len(x))), path(x, y))


def test_several_paths_each_point_to_its_own_to_the_bit(paths):
    rng = np.random.default_rng(8)
    extra = paper_circle(radius=200e-6, feed=20e-3)
    every = [*paths, (extra.data["q_ref.x"].to_numpy(), extra.data["q_ref.y"].to_numpy()),
             (np.array([1e-4]), np.array([-2e-4]))]  # a path at rest: one point
    path = PathDistance(every)
    xs, ys, ws = [], [], []
    for i, (px, py) in enumerate(every):
        x, y = _points(px, py, 500, 2e-6, rng) if len(px) > 2 else (px + 1e-6, py)
        xs.append(x)
        ys.append(y)
        ws.append(np.full(len(x), i))
    x, y, w = map(np.concatenate, (xs, ys, ws))
    _same_bits(_measure(path, x, y, w), path(x, y, w))


def test_equally_near_vertices_are_measured_at_scipys_pick():
    # a path through the same points twice: every vertex has a twin at distance 0 apart, and
    # the segments around the twins differ (the second pass is rotated), so the pick matters
    t = np.linspace(0.0, 2.0 * np.pi, 41)[:-1]
    px = np.concatenate([np.cos(t), np.cos(t)[::-1]]) * 1e-4
    py = np.concatenate([np.sin(t), -np.sin(t)[::-1]]) * 1e-4
    path = PathDistance(px, py)
    x, y = px[3:30] + 1e-7, py[3:30]
    cp = CorePath(core, path)
    out, ties = np.empty((1, len(x))), np.empty(len(x), np.int64)
    w = np.zeros(len(x), np.int64)
    n = cp.lib.core_path_distance(
        ctypes.byref(cp.struct), 1, len(x), x.ctypes.data, y.ctypes.data, len(x),
        w.ctypes.data, None, None, 0, out.ctypes.data, ties.ctypes.data)
    assert n > 0  # the twins are ties, handed back
    _same_bits(_measure(path, x, y, w), path(x, y))


def _feed(metrics, rng, steps, n, dead_from):
    for k in range(steps):
        alive = np.arange(n) < n - (k >= dead_from) * 2  # two runs die at dead_from
        e_n, e_t = rng.normal(0, 1e-6, n), rng.normal(0, 1e-6, n)
        x = metrics.path.px[np.minimum(k, len(metrics.path.px) - 1)] + rng.normal(0, 1e-6, n)
        y = metrics.path.py[np.minimum(k, len(metrics.path.py) - 1)] + rng.normal(0, 1e-6, n)
        currents = [np.where(rng.random(n) < 0.1, 3.0, rng.normal(0, 1, n)) for _ in range(2)]
        metrics.add(alive, e_n, e_t, (x, y), currents, k)
    metrics.flush()


def test_the_c_accumulation_is_the_numpy_accumulation_to_the_bit(monkeypatch):
    table = paper_circle()
    n, steps = 40, len(table)
    which, i_max = np.zeros(n, int), np.full((2, n), 3.0)
    got = {}
    for kind in ("core", "numpy"):
        if kind == "numpy":
            monkeypatch.setattr(batch_metrics, "metrics_core", lambda: None)
        m = BatchMetrics([table], which, i_max)
        assert (m.core is not None) == (kind == "core")
        _feed(m, np.random.default_rng(3), steps, n, steps // 2)
        got[kind] = np.array([list(m.metrics(r, steps // 2 if r >= n - 2 else steps).values())
                              for r in range(n)])
    _same_bits(got["core"], got["numpy"])


def test_a_batch_with_the_c_metrics_equals_the_numpy_batch_to_the_bit(monkeypatch):
    table = paper_circle()
    runs = [BatchRun(True, {}), BatchRun(False, {"Plant.M.x": 0.33}),
            BatchRun(True, {"Plant.i_max.x": 0.35, "Plant.i_max.y": 0.5}),
            BatchRun(True, {}, {"Contour": "CrossCoupledContour"})]
    with_c = run_batch(table, runs)
    monkeypatch.setattr(batch_metrics_core, "_CORE", [None])
    with_numpy = run_batch(table, runs)
    for a, b in zip(with_c, with_numpy, strict=True):
        assert list(a.metrics) == list(b.metrics)
        _same_bits(np.array(list(a.metrics.values())), np.array(list(b.metrics.values())))
