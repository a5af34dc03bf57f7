"""RepetitiveControl on the core (:mod:`fmus.native.core.tables`): its native FMU's C behind
the Python block's port view, bit for bit the Python block, with its refusals; the direct
backend and the batch step it (by default: not under ``CONTOURING_CORE=python``), with the
same results as the Python blocks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from components.learning import RepetitiveControl, RepetitiveParams
from components.parameters import ParameterError
from fmus.native.core import CORE_ENV, compiler, load
from fmus.native.core.tables import NativeRepetitive
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.engines.slaves import memory_columns
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.repetitive import lap_period
from orchestration.run import run

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="no C compiler found: the native core cannot be built")

RC = {"Reference": "RepetitiveControl"}


@pytest.fixture(scope="module")
def circle():
    """The paper's circle, three laps (RC learns on laps 2 and 3)."""
    return EXPERIMENTS[0].reference(laps=3)


def _bits(values) -> list[int]:
    return np.asarray(values, dtype=float).view(np.uint64).tolist()


@pytest.mark.parametrize("given", [{}, {"gain": 0.7, "lead": 2, "taps": 10},
                                   {"gain": 2.0, "lead": 0, "taps": 0}])
def test_the_core_block_steps_as_the_python_block_bit_for_bit(circle, given):
    columns = memory_columns(circle)
    # a lap of a fractional number of samples: the interpolated reads of the lap memory
    params = RepetitiveParams(lap_period=lap_period(circle) * (1 + 1e-4), **given)
    python, native = RepetitiveControl(params, columns), NativeRepetitive(load(), params, columns)
    assert _bits(native.output_values()) == _bits(python.output_values())
    rng = np.random.default_rng(1)
    rows = len(columns["t"])
    for k in range(rows + 50):  # past the table's end: its last row held
        row = min(k, rows - 1)
        u = [columns["q_ref.x"][row] + 1e-6 * rng.standard_normal(),
             columns["q_ref.y"][row] + 1e-6 * rng.standard_normal()]
        assert _bits(native.step_values(u, 1e-4)) == _bits(python.step_values(u, 1e-4)), k
    assert native.duration == python.duration == columns["t"][-1]


def test_the_core_block_refuses_what_the_python_block_refuses(circle):
    columns, core = memory_columns(circle), load()
    short = RepetitiveParams(lap_period=1e-3)  # 10 samples, less than m + p + a_ahead + 3 = 51
    for make in (RepetitiveControl, lambda p, c: NativeRepetitive(core, p, c)):
        with pytest.raises(ParameterError, match="'lap_period' must be at least 51 samples"):
            make(short, columns)
        with pytest.raises(ParameterError, match="'table' must name a reference table"):
            make(RepetitiveParams(), None)
        # a lap of 500 s: 5,000,047 samples a ring (ceil(N) + m + 1), refused before any is made
        with pytest.raises(ParameterError) as refused:
            make(RepetitiveParams(lap_period=500.0), columns)
        assert str(refused.value) == (
            "parameter 'lap_period' with taps and look-ahead needs a lap memory of 5000047 "
            "samples, more than the 4194304 a ring holds (a lap of 419.43 s)")
    native = NativeRepetitive(core, RepetitiveParams(lap_period=lap_period(circle)), columns)
    with pytest.raises(ParameterError, match=r"input 'q.y' must be finite, got nan"):
        native.step_values([0.0, math.nan], 1e-4)
    with pytest.raises(ParameterError, match="step size"):
        native.step_values([0.0, 0.0], 0.0)


def test_the_direct_backend_and_the_batch_step_it_on_the_core_with_the_same_results(
        circle, monkeypatch):
    given = {"Reference.lap_period": lap_period(circle), "Reference.lead": 1}
    monkeypatch.setenv(CORE_ENV, "python")
    python = run(circle, backend="direct", blocks=RC, parameters=given)
    monkeypatch.setenv(CORE_ENV, "auto")  # the direct backend on the core: RC's C too
    core = run(circle, backend="direct", blocks=RC, parameters=given)
    np.testing.assert_array_equal(core.df.to_numpy(), python.df.to_numpy())
    assert core.df["Reference.q_ref.x"].sub(circle.data["q_ref.x"]).abs().max() > 1e-8  # learned
    runs = [BatchRun(blocks=RC, parameters={**given, "Reference.gain": g}) for g in (1.0, 0.5)]
    monkeypatch.setenv(CORE_ENV, "python")
    batch_python = run_batch(circle, runs, keep=(0, 1))
    monkeypatch.setenv(CORE_ENV, "auto")  # the batch's RC blocks in C, the loop on numpy
    batch_core = run_batch(circle, runs, keep=(0, 1))
    for a, b in zip(batch_python, batch_core, strict=True):
        assert a.complete and b.complete
        assert a.metrics == b.metrics
        np.testing.assert_array_equal(a.results.df.to_numpy(), b.results.df.to_numpy())
    np.testing.assert_array_equal(batch_core[0].results.df[["Reference.q_ref.x", "q_true.x"]],
                                  python.df[["Reference.q_ref.x", "q_true.x"]])
