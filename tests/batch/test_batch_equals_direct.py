"""The batched backend equals the scalar direct backend, run by run (issue 13, item 3).

Tolerance: 1e-12 relative to each signal's largest magnitude, and for the true contour
error (a difference of two positions of about 0.3 mm, whose last bits are 5e-20 m) 1e-12
of the position scale.  The two backends differ only where numpy's exp, hypot and pow
round differently from the C library's (components/arrays.py); a loop that chatters at
its current limit amplifies that (see docs/performance.md) and is not in this batch.
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestration.engines.batch import BatchRun, run_batch
from orchestration.run import RunError, run
from trajectory.circle import paper_circle

MIXED = [
    {},
    {"Controller.feedback": "cascaded", "Controller.Kp.x": 1.2, "Controller.Kp.y": 1.2},
    {"Plant.friction.x": False, "Plant.friction.y": False},
    {"Plant.M.x": 0.36, "Plant.M.y": 0.8, "Plant.Kt.x": 4.6, "Plant.Fc.y": 0.5},
    {"Plant.ripple_amplitude.x": 0.2, "Plant.F_bias.y": 0.05, "Plant.velocity_mode": "ideal"},
    {"Contour.alpha": 0.8, "Contour.k1": 12.0, "Controller.discretization": "continuous"},
    {"Controller.feedback": "cascaded", "Controller.Kp.x": 1.2, "Controller.Kp.y": 1.2,
     "Plant.friction.y": False, "Plant.resolution.x": 0.0, "Plant.n_substeps": 2},
    {"Controller.dob": False, "Plant.velocity_cutoff": 1500.0},
]
#: Blocks mixed in the contour role: the paper's, Koren's cross-coupled one and none (the
#: Eq. 24 errors then come from the reference frame) -- the batch groups the runs by block.
RUNS = [BatchRun(contour, p) for contour in (True, False) for p in MIXED] + [
    BatchRun(True, MIXED[1], {"Contour": "none"}), BatchRun(True, {}, {"Contour": "none"}),
    BatchRun(True, MIXED[3], {"Contour": "CrossCoupledContour"})]


@pytest.fixture(scope="module")
def table():
    return paper_circle()  # one lap of Experiment 1's circle: 780 steps


@pytest.fixture(scope="module")
def outcomes(table):
    return run_batch(table, RUNS, keep=range(len(RUNS)))


@pytest.mark.parametrize("r", range(len(RUNS)))
def test_each_run_of_a_mixed_batch_equals_its_direct_run(table, outcomes, r, equals_direct):
    run_spec, got = RUNS[r], outcomes[r]
    want = run(table, contour=run_spec.contour, backend="direct", parameters=run_spec.parameters,
               blocks=run_spec.blocks)
    equals_direct(got, want)
    assert got.results.attrs["parameters"] == want.attrs["parameters"]


def test_the_batch_mixes_what_the_issue_asks_for():
    params = [r.parameters for r in RUNS]
    assert {r.contour for r in RUNS} == {True, False}
    assert {(r.blocks or {}).get("Contour") for r in RUNS} == {None, "none", "CrossCoupledContour"}
    assert {p.get("Controller.feedback", "parallel") for p in params} == {"parallel", "cascaded"}
    assert any(p.get("Plant.friction.x", True) is False for p in params)
    assert len({p.get("Plant.M.x", 0.3) for p in params}) > 1


def test_metrics_without_time_series_are_the_same(table, outcomes):
    lean = run_batch(table, RUNS[:3])
    for got, full in zip(lean, outcomes[:3], strict=True):
        assert got.results is None
        assert got.metrics == full.metrics


def test_a_failing_run_stops_alone_with_the_direct_backends_error(table):
    # 20 N of bias force against the 12.9 N the amplifier can give: out of travel at 31 ms
    tight = {"Plant.F_bias.x": 20.0}
    outs = run_batch(table, [BatchRun(True, tight), BatchRun(True, {})], keep=[0])
    want = run(table, backend="direct", parameters=tight)
    assert not want.complete and outs[0].error == want.error
    assert outs[0].steps == len(want.df) == len(outs[0].results.df)
    for key, value in want.metrics.items():
        assert outs[0].metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-9), key
    assert outs[1].complete and outs[1].steps == len(table)


def test_a_run_that_cannot_start_is_refused_alone(table):
    outs = run_batch(table, [BatchRun(True, {"Plant.travel.x": 1e-4}), BatchRun(True, {})])
    assert isinstance(outs[0].refused, RunError) and "beyond the travel" in str(outs[0].refused)
    assert outs[1].complete


def test_jacobi_order_equals_the_direct_backend(table):
    runs = [RUNS[0], RUNS[3], RUNS[8]]
    outs = run_batch(table, runs, order="jacobi", keep=range(3))
    for spec_, got in zip(runs, outs, strict=True):
        want = run(table, contour=spec_.contour, backend="direct", order="jacobi",
                   parameters=spec_.parameters)
        position = np.abs(want.df[["q_true.x", "q_true.y"]].to_numpy()).max()
        np.testing.assert_allclose(got.results.df["e_n"], want.df["e_n"], rtol=0,
                                   atol=1e-12 * position)
        assert got.results.attrs["execution_mode"] == "jacobi"


def test_the_numpy_namespace_has_the_names_of_the_scalar_one_and_the_array_protocol():
    from components.arrays import ARRAY_NAMES, SCALAR
    from orchestration.engines.batch import XP

    def names(xp):  # SCALAR is a module: its __name__, __doc__ ... are not the namespace's
        return {name for name in vars(xp) if not name.startswith("__")}

    assert names(XP) == names(SCALAR) | set(ARRAY_NAMES)
    assert XP.where(np.array([True, False]), 1.0, 2.0).tolist() == [1.0, 2.0]
    assert SCALAR.where(False, 1.0, 2.0) == 2.0 and SCALAR.rint(2.5) == XP.rint(2.5) == 2.0
