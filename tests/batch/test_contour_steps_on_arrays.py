"""The contour blocks' step functions on arrays of N runs equal the scalar blocks, run by run.

Each block of issue 18 is one function of the array namespace ``xp``
(``components/arrays.py``); here it steps four runs at once with the batch backend's numpy
namespace, runs that take different branches (one starts at rest with no frame, one slows
below ``v_min`` and holds its frame, one is disabled, gains differ), against each run's
scalar block.  Tolerance 1e-12 of each signal's scale, as for the batch backend (numpy's
``hypot`` may round differently from the C library's).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from components.crosscoupled import CrossCoupledContour, CrossCoupledParams, cross_coupled_step
from components.polar import PolarContour, PolarParams, polar_step
from components.taskframe import TaskFrameContour, TaskFrameParams, task_frame_step
from components.variablegain import VariableGainCrossCoupled, variable_gain_step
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


def _p(params: list) -> SimpleNamespace:
    """The params of N runs as arrays, field by field."""
    names = type(params[0]).__dataclass_fields__
    return SimpleNamespace(**{f: np.array([getattr(p, f) for p in params]) for f in names})


def _u(names, k, n):
    return {name: np.array([signals(r, k)[name] for r in range(n)]) for name in names}


CASES = {
    "CrossCoupledContour": (
        CrossCoupledContour,
        [CrossCoupledParams(), CrossCoupledParams(Ki=4.9e5), CrossCoupledParams(enabled=False),
         CrossCoupledParams(Kp=2e4, Kd=30.0)],
        ("frame", "nx", "ny", "integral", "i_cx", "i_cy", "eps"),
        lambda p, s, u: cross_coupled_step(
            XP, p, H, s["frame"], s["nx"], s["ny"], 0.0 * s["nx"], s["integral"],
            u["q_ref.x"], u["q_ref.y"], u["v_ref.x"], u["v_ref.y"], u["q.x"], u["q.y"],
            u["v.x"], u["v.y"], s["i_cx"], s["i_cy"], s["eps"])[:7],
    ),
    "VariableGainCrossCoupled": (
        VariableGainCrossCoupled,
        [CrossCoupledParams(), CrossCoupledParams(Ki=4.9e5), CrossCoupledParams(enabled=False),
         CrossCoupledParams(Kp=2e4, Kd=30.0)],
        ("frame", "nx", "ny", "integral", "i_cx", "i_cy", "eps", "kappa"),
        lambda p, s, u: (lambda out: (*out[:7], out[-1]))(variable_gain_step(
            XP, p, H, s["frame"], s["nx"], s["ny"], s["kappa"], s["integral"],
            u["q_ref.x"], u["q_ref.y"], u["v_ref.x"], u["v_ref.y"], u["a_ref.x"], u["a_ref.y"],
            u["q.x"], u["q.y"], u["v.x"], u["v.y"], s["i_cx"], s["i_cy"], s["eps"])),
    ),
    "TaskFrameContour": (
        TaskFrameContour,
        [TaskFrameParams(), TaskFrameParams(Ki_n=4.9e5, Kff=0.07),
         TaskFrameParams(enabled=False), TaskFrameParams(Kp_n=2e5, Kd_n=100.0, Ki_t=1e4)],
        ("frame", "nx", "ny", "int_n", "int_t", "i_cx", "i_cy", "e_n", "e_t"),
        lambda p, s, u: task_frame_step(
            XP, p, H, s["frame"], s["nx"], s["ny"], s["int_n"], s["int_t"],
            u["q_ref.x"], u["q_ref.y"], u["v_ref.x"], u["v_ref.y"], u["a_ref.x"], u["a_ref.y"],
            u["q.x"], u["q.y"], u["v.x"], u["v.y"], s["i_cx"], s["i_cy"], s["e_n"],
            s["e_t"])[:9],
    ),
    "PolarContour": (
        PolarContour,
        [PolarParams(), PolarParams(Ki=4.9e5), PolarParams(enabled=False),
         PolarParams(Kp=2e4, R=149e-6, centre_x=1e-7)],
        ("frame", "ux", "uy", "integral", "i_cx", "i_cy", "e_r"),
        lambda p, s, u: polar_step(
            XP, p, H, s["frame"], s["ux"], s["uy"], s["integral"], u["q.x"], u["q.y"],
            u["v.x"], u["v.y"], s["i_cx"], s["i_cy"], s["e_r"])[:7],
    ),
}


@pytest.mark.parametrize("kind", list(CASES))
def test_array_step_equals_the_scalar_blocks(kind):
    cls, params, state_names, step = CASES[kind]
    n = len(params)
    blocks = [cls(p) for p in params]
    p = _p(params)
    state = {name: np.zeros(n) for name in state_names}
    state["frame"] = np.zeros(n, bool)
    names = [port.name for port in cls.INPUTS]
    for k in range(K):
        u = _u(names, k, n)
        state = dict(zip(state_names, step(p, state, u), strict=True))
        scalar = np.array([b.step_values([signals(r, k)[x] for x in names], H)
                           for r, b in enumerate(blocks)])
        # the outputs in OUTPUTS order: i_c.x, i_c.y, then the block's estimates
        arrays = np.column_stack([state[x] for x in state_names if x.startswith("i_c")]
                                 + [state[x] for x in state_names[state_names.index("i_cy") + 1:]])
        scale = np.maximum(np.abs(scalar).max(axis=0), 1e-30)
        np.testing.assert_allclose(arrays / scale, scalar / scale, rtol=0, atol=1e-12)
        if k == 0 and kind != "PolarContour":  # run 0 at rest: no frame yet, no current
            assert np.all(scalar[0, :2] == 0.0) and np.all(scalar[1, :2] != 0.0)
    # at the end every run acts but the disabled one
    assert np.all(scalar[2, :2] == 0.0) and np.all(scalar[[0, 1, 3], 0] != 0.0)
