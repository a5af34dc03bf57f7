"""The contour blocks on arrays of N runs (their array protocol) equal the scalar blocks.

Each block of issue 18 is one step function of the array namespace ``xp``
(``components/arrays.py``) behind the array protocol the batch backend calls
(``array_state``, ``array_step``); here it steps four runs at once with the batch
backend's numpy namespace, runs that take different branches (one starts at rest with no
frame, one slows below ``v_min`` and holds its frame, one is disabled, gains differ),
against each run's scalar block, and refuses a NaN input in the scalar block's words.
Tolerance 1e-12 of each signal's scale, as for the batch backend (numpy's ``hypot`` may
round differently from the C library's).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from components.crosscoupled import CrossCoupledContour, CrossCoupledParams
from components.parameters import SignalError
from components.polar import PolarContour, PolarParams
from components.taskframe import TaskFrameContour, TaskFrameParams
from components.variablegain import VariableGainCrossCoupled
from orchestration.engines.batch import XP

H = 1e-4
K = 60  # steps
R, V = 150e-6, 15e-3


def signals(run: int, k: int) -> dict[str, float]:
    """Run ``run``'s inputs at step k: a circle; run 0 at rest for 5 steps, run 1 below
    v_min from step 20 to 30, errors that differ per run."""
    speed = V
    if run == 0 and k < 5:
        speed = 0.0
    if run == 1 and 20 <= k < 30:
        speed = 0.5e-5
    th = V / R * k * H + 0.3 * run
    c, s = math.cos(th), math.sin(th)
    d = (1.0 + run) * 1e-6 * math.sin(0.2 * k)
    lag = 0.5e-6 * run
    return {"q_ref.x": R * c, "q_ref.y": R * s, "v_ref.x": -speed * s, "v_ref.y": speed * c,
            "a_ref.x": -speed * speed / R * c, "a_ref.y": -speed * speed / R * s,
            "q.x": (R + d) * c + lag * s, "q.y": (R + d) * s - lag * c,
            "v.x": -V * s + 1e-5 * run, "v.y": V * c - 2e-5}


def _u(cls, k, n):
    return [np.array([signals(r, k)[p.name] for r in range(n)]) for p in cls.INPUTS]


CASES = {
    CrossCoupledContour: [CrossCoupledParams(), CrossCoupledParams(Ki=4.9e5),
                          CrossCoupledParams(enabled=False), CrossCoupledParams(Kp=2e4, Kd=30.0)],
    VariableGainCrossCoupled: [CrossCoupledParams(), CrossCoupledParams(Ki=4.9e5),
                               CrossCoupledParams(enabled=False),
                               CrossCoupledParams(Kp=2e4, Kd=30.0)],
    TaskFrameContour: [TaskFrameParams(), TaskFrameParams(Ki_n=4.9e5, Kff=0.07),
                       TaskFrameParams(enabled=False),
                       TaskFrameParams(Kp_n=2e5, Kd_n=100.0, Ki_t=1e4)],
    PolarContour: [PolarParams(), PolarParams(Ki=4.9e5), PolarParams(enabled=False),
                   PolarParams(Kp=2e4, R=149e-6, centre_x=1e-7)],
}


@pytest.mark.parametrize("cls", list(CASES), ids=lambda c: c.__name__)
def test_array_step_equals_the_scalar_blocks(cls):
    params = CASES[cls]
    n = len(params)
    blocks = [cls(p) for p in params]
    state = cls.array_state(XP, [cls(p) for p in params], H)
    np.testing.assert_array_equal(cls.array_outputs(XP, state), np.zeros((len(cls.OUTPUTS), n)))
    for k in range(K):
        outputs, faults = cls.array_step(XP, state, _u(cls, k, n), H)
        assert not any(mask.any() for mask, _ in faults)
        scalar = np.array([b.step_values([signals(r, k)[p.name] for p in cls.INPUTS], H)
                           for r, b in enumerate(blocks)])
        arrays = np.column_stack(outputs)
        scale = np.maximum(np.abs(scalar).max(axis=0), 1e-30)
        np.testing.assert_allclose(arrays / scale, scalar / scale, rtol=0, atol=1e-12)
        if k == 0 and cls is not PolarContour:  # run 0 at rest: no frame yet, no current
            assert np.all(scalar[0, :2] == 0.0) and np.all(scalar[1, :2] != 0.0)
    # at the end every run acts but the disabled one
    assert np.all(scalar[2, :2] == 0.0) and np.all(scalar[[0, 1, 3], 0] != 0.0)


@pytest.mark.parametrize("cls", list(CASES), ids=lambda c: c.__name__)
def test_a_nan_input_is_a_fault_of_its_run_in_the_scalar_blocks_words(cls):
    params = CASES[cls]
    n = len(params)
    state = cls.array_state(XP, [cls(p) for p in params], H)
    cls.array_step(XP, state, _u(cls, 8, n), H)
    for j, port in enumerate(cls.INPUTS):
        u = _u(cls, 9, n)
        u[j][1] = math.nan  # run 1 only
        scalar = cls(params[1])
        scalar.step_values([signals(1, 8)[p.name] for p in cls.INPUTS], H)
        with pytest.raises(SignalError) as refused:  # every input enters every law
            scalar.step_values([u[i][1] for i in range(len(u))], H)
        trial = dict(state)  # array_step rebinds the entries it changes
        _, faults = cls.array_step(XP, trial, u, H)
        hits = [(mask, message) for mask, message in faults if mask.any()]
        said = str(refused.value)
        mask, message = hits[0]
        assert mask.tolist() == [False, True, False, False], port.name
        assert message(1) == said, port.name
