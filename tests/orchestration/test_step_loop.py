"""The one stepping loop (:func:`orchestration.engines.plan.step_loop`): its Gauss-Seidel and
Jacobi orders on a hand case, and that the master, the batch and the linearization all run
it, their observers seeing the same signal rows (issue 26 item 2)."""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager

import numpy as np
import pytest

from fmus.native.core import CORE_ENV, compiler
from orchestration.engines import plan as plan_module
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.engines.batch_loop import lockstep
from orchestration.engines.master import simulate
from orchestration.engines.plan import Turn, step_loop, step_plan
from orchestration.engines.slaves import DirectSlave
from orchestration.system import GAUSS_SEIDEL, JACOBI, REFERENCE_SIGNALS, build_system
from orchestration.tuning.linearize import linearize
from trajectory.circle import paper_circle
from trajectory.table import ReferenceTable


class Accumulator:
    """x += u, output x (a unit for the hand case)."""

    def __init__(self, sig, src, dst):
        self.sig, self.src, self.dst, self.x, self.u, self.times = sig, src, dst, 0.0, 0.0, []

    def turn(self):
        return Turn(lambda sig: sig[self.src], self.set_inputs, self.do_step, self.collect)

    def set_inputs(self, u):
        self.u = u

    def do_step(self, t, h):
        self.times.append(t)
        self.x += self.u

    def collect(self, t):
        self.sig[self.dst] = self.x


class Gain(Accumulator):
    """y = 10 u."""

    def do_step(self, t, h):
        self.times.append(t)
        self.x = 10 * self.u


class Rows:
    """An observer that keeps a copy of what it is shown."""

    def __init__(self, column=None):
        self.steps, self.rows, self.column = [], [], column

    def observe(self, steps, signals):
        self.steps.append(steps)
        a = np.array(signals, dtype=float)
        self.rows.append(a if self.column is None else a[:, self.column])


def hand_loop(jacobi, n=3, stop=None, progress=None):
    sig = [0.0, 0.0, 0.0, 0.0]  # feed, A's output, B's output, the zero slot
    a, b = Accumulator(sig, 0, 1), Gain(sig, 1, 2)
    obs = Rows()

    def feed(k):
        sig[0] = float(k + 1)

    out = step_loop([a.turn(), b.turn()], jacobi, n, 0.25, feed=feed, signals=sig,
                    observers=[obs], t0=1.0, stop=stop, progress=progress)
    return out, obs, a, b


def test_gauss_seidel_reads_this_steps_outputs_and_jacobi_the_last_steps():
    # feed 1, 2, 3; A accumulates it (1, 3, 6); B is 10 times what it reads of A: in
    # Gauss-Seidel A's output of the same step (10, 30, 60), in Jacobi the one before (0, 10, 30)
    (done, signum), obs, a, b = hand_loop(False)
    assert (done, signum) == (3, 0) and obs.steps == [1, 2, 3]
    assert [list(r[:3]) for r in obs.rows] == [[1, 1, 10], [2, 3, 30], [3, 6, 60]]
    assert a.times == b.times == [1.0, 1.25, 1.5]  # t = t0 + k h
    (done, signum), obs, _, _ = hand_loop(True)
    assert (done, signum) == (3, 0)
    assert [list(r[:3]) for r in obs.rows] == [[1, 1, 0], [2, 3, 10], [3, 6, 30]]


def test_the_loop_stops_between_two_steps_and_reports_progress_every_1000():
    calls = []
    asked = []

    def stop():
        asked.append(1)
        return signal.SIGINT if len(asked) == 2 else 0

    (done, signum), obs, a, _ = hand_loop(False, n=5, stop=stop)
    assert (done, signum) == (2, signal.SIGINT) and obs.steps == [1, 2] and a.x == 3.0
    (done, _), _, a, _ = hand_loop(False, n=2500, progress=calls.append)
    assert done == 2500 and calls == [1000, 2000] and a.x == 2500 * 2501 / 2


def test_a_unit_that_raises_ends_the_loop_with_the_rows_before_it_observed():
    sig = [0.0, 0.0]
    obs = Rows()

    def do_step(t, h):
        if t >= 2.0:
            raise RuntimeError(f"failed at {t}")

    turn = Turn(lambda sig: sig[0], lambda u: None, do_step, lambda t: None)
    with pytest.raises(RuntimeError, match=r"failed at 2\.0"):
        step_loop([turn], False, 10, 1.0, feed=lambda k: None, signals=sig, observers=[obs])
    assert obs.steps == [1, 2]


@contextmanager
def calls_of(function):
    """Counts the calls of ``function`` (by its code, whatever name a caller imports)."""
    count = [0]
    code = function.__code__

    def profile(frame, event, arg):
        if event == "call" and frame.f_code is code:
            count[0] += 1

    previous = sys.getprofile()
    sys.setprofile(profile)
    try:
        yield count
    finally:
        sys.setprofile(previous)


def small_case(steps=30):
    table = paper_circle()
    table = ReferenceTable(table.data.iloc[:steps].reset_index(drop=True), table.metadata)
    reference = {s: table.data[s].to_numpy() for s in REFERENCE_SIGNALS}
    return table, build_system(table), reference


@pytest.mark.parametrize("order", [GAUSS_SEIDEL, JACOBI])
def test_master_batch_and_linearization_all_run_the_plans_loop(monkeypatch, order):
    monkeypatch.setenv(CORE_ENV, "python")
    table, system, reference = small_case()
    with calls_of(plan_module.step_loop) as master:
        simulate(system, reference, mode=order, slave_factory=DirectSlave)
    with calls_of(plan_module.step_loop) as batch:
        run_batch(table, [BatchRun(), BatchRun(parameters={"Plant.M.x": 0.4})], order=order)
    with calls_of(plan_module.step_loop) as linear:
        linearize([({}, 0.0), ({}, 1.0)], order=order)
    assert master[0] == 1 and batch[0] == 1
    # the warm-up steps, then the perturbed step (the state is declared: no step to find it)
    assert linear[0] == 3 + 1


def test_an_observer_sees_the_same_signal_rows_from_the_master_and_the_batch(monkeypatch):
    monkeypatch.setenv(CORE_ENV, "python")
    table, system, reference = small_case()
    n = len(table)
    master, batch = Rows(), Rows(column=0)
    simulate(system, reference, slave_factory=DirectSlave, observers=[master])
    lockstep([system], [table], [reference], GAUSS_SEIDEL, 1e-4, [], None, {},
             observers=[batch])
    assert master.steps == batch.steps == list(range(n + 1))
    slots = step_plan(system, GAUSS_SEIDEL).signals
    got, want = np.array(batch.rows), np.array(master.rows)
    assert got.shape == want.shape == (n + 1, len(slots) + 1)
    # the feed's slots after step k hold row k of the reference, exactly, in both
    for i, name in enumerate(REFERENCE_SIGNALS):
        assert slots[i] == f"feed.{name}"
        np.testing.assert_array_equal(want[1:, i], reference[name])
        np.testing.assert_array_equal(got[1:, i], reference[name])
    # the plant starts at rest at the path's start (Plant.q0 = q_ref(0))
    q = slots.index("Plant.q.x")
    assert want[0, q] == got[0, q] == reference["q_ref.x"][0]
    # numpy's exp, sin and hypot against the C library's: 1e-12 of each signal's scale
    scale = np.maximum(np.abs(want).max(axis=0), 1e-300)
    assert np.all(np.abs(got - want) <= 1e-12 * scale)
    assert np.abs(want[1:, slots.index("Contour.e_n")]).max() > 0  # the contour law worked


@pytest.mark.skipif(compiler() is None, reason="no C compiler: the native core cannot be built")
def test_on_the_core_the_masters_and_the_batchs_observers_see_the_same_bits(monkeypatch):
    monkeypatch.setenv(CORE_ENV, "native")
    table, system, reference = small_case(2500)  # three kernel calls of the master's
    master, batch = Rows(), Rows(column=0)
    with calls_of(plan_module.step_loop) as batch_loop:
        lockstep([system], [table], [reference], GAUSS_SEIDEL, 1e-4, [], None, {},
                 observers=[batch])
    simulate(system, reference, observers=[master])  # the C loop, the observers shown its rows
    assert batch_loop[0] == 1  # the batch's kernel is one turn of the plan's loop
    with calls_of(plan_module.step_loop) as linear:
        linearize([({}, 0.0), ({}, 1.0)])  # on the core: the declared layout
    assert linear[0] == 3 + 1  # the warm-up steps, the perturbed step
    assert master.steps == batch.steps == list(range(len(table) + 1))
    # the batch on the core copies out only the rows its metrics and records read
    q = step_plan(system, GAUSS_SEIDEL).signals.index("Plant.q.x")
    got, want = np.array(batch.rows)[:, q], np.array(master.rows)[:, q]
    np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))
