"""The loop on the compiled core: a stepping plan run by :c:func:`core_loop` in C.

One ctypes call costs about 2.5 us, more than a block's step, so stepping the blocks of
the core one call at a time from the master's Python loop would cost more than the blocks
themselves.  :class:`Kernel` hands the whole plan of
:func:`orchestration.engines.plan.step_plan` (the order, the signal slots, the input
slots; Gauss-Seidel or Jacobi) to ``fmus/native/core/loop.c``, which steps every block of
N runs for K steps in one call and copies the signals asked for into preallocated arrays
(the recording stays an observer: the arrays are the master's :class:`Recorder`'s, or the
batch's rows).  The master's Python loop stays the readable reference and the loop of FMU
slaves; a run on the kernel has the bits of the master on the same blocks (no arithmetic
happens in the kernel), which are the Python blocks' (``tests/native``).

:func:`simulate_native` is the direct backend's loop (:func:`orchestration.engines.master.
simulate` calls it when every slave is a :class:`~orchestration.engines.slaves.NativeSlave`);
:class:`Kernel` also steps the batch backend's runs on the core
(:mod:`orchestration.engines.batch_native`).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from fmus.native.core import MESSAGE_LENGTH, Loop, LoopBlock, LoopCall
from orchestration.engines.plan import StepPlan

#: Steps per kernel call: the master's progress and interruption checks come every 1000
#: steps (a Ctrl-C waits at most this many steps, about 5 ms of wall time at 20x real time).
CHUNK = 1000


def _ptr(a: np.ndarray | None) -> Any:
    return None if a is None else ctypes.c_void_p(a.ctypes.data)


def _longs(values: Sequence[int]) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.int64)


class Kernel:
    """One loop for :c:func:`core_loop`: its blocks (in the plan's order) over ``n_runs``
    runs, each run's signal vector a row of :attr:`sig` (``n_runs``, ``plan.size``).

    Parameters
    ----------
    core : fmus.native.core.Core
    plan : StepPlan
    kinds_p_x : sequence of (NativeBlock, p, x)
        Per step of the plan: the block, its parameters (``(n_runs, np)``, or one row
        ``(np,)`` shared by all runs) and its state (``(n_runs, nx)``), float64 arrays the
        kernel reads and steps in place.
    n_runs : int
    """

    def __init__(self, core: Any, plan: StepPlan, kinds_p_x: Sequence[tuple[Any, np.ndarray,
                                                                              np.ndarray]],
                 n_runs: int) -> None:
        self.core, self.plan, self.n_runs = core, plan, n_runs
        self.sig = np.zeros((n_runs, plan.size))
        self._keep_alive: list[Any] = []
        blocks = (LoopBlock * len(plan.steps))()
        for b, (step, (block, p, x)) in enumerate(zip(plan.steps, kinds_p_x, strict=True)):
            inputs = _longs(step.inputs)
            shared = p.ndim == 1
            if p.shape[-1] != block.np or x.shape != (n_runs, block.nx) or not (
                    p.flags.c_contiguous and x.flags.c_contiguous):
                raise ValueError(f"{step.name}: p {p.shape} and x {x.shape} are not "
                                 f"({n_runs}, {block.np}) and ({n_runs}, {block.nx})")
            self._keep_alive += [inputs, p, x]
            blocks[b] = LoopBlock(block.address, p.ctypes.data, 0 if shared else block.np,
                                  x.ctypes.data, inputs.ctypes.data, step.outputs[0])
        self.blocks = blocks
        self.fail_step = np.full(n_runs, -1, dtype=np.int64)
        self.fail_block = np.zeros(n_runs, dtype=np.int32)
        self.fail_nan = np.zeros(n_runs, dtype=np.int32)
        self.msgs = ctypes.create_string_buffer(n_runs * MESSAGE_LENGTH)
        self.loop = Loop(blocks=ctypes.addressof(blocks), n_blocks=len(plan.steps),
                         jacobi=int(plan.jacobi), n_runs=n_runs, sig=_ptr(self.sig),
                         n_sig=plan.size, fail_step=_ptr(self.fail_step),
                         fail_block=_ptr(self.fail_block), fail_nan=_ptr(self.fail_nan),
                         msgs=ctypes.addressof(self.msgs), msglen=MESSAGE_LENGTH)

    def run(self, ref: np.ndarray, which: np.ndarray, k0: int, n_steps: int, t0: float, h: float,
            rec: np.ndarray, rec_slots: np.ndarray, cols: np.ndarray, rec_width: int,
            keep_runs: np.ndarray | None = None, keep_out: np.ndarray | None = None,
            keep_offsets: np.ndarray | None = None, keep_step: int = 0,
            keep_slots: np.ndarray | None = None, end: np.ndarray | None = None) -> int:
        """Steps ``k0 .. k0 + n_steps - 1`` (``core.h`` says where each array's values go),
        run ``r`` only while ``k < end[r]`` (int64; None: every step); returns the number of
        runs stopped so far (:attr:`fail_step` says where)."""
        assert ref.flags.c_contiguous and rec.flags.c_contiguous and ref.dtype == np.float64
        n_keep = 0 if keep_runs is None else len(keep_runs)
        call = LoopCall(
            ref=_ptr(ref), n_feed=ref.shape[-1], ref_steps=ref.shape[-2], which=_ptr(which),
            end=_ptr(end), k0=k0, n_steps=n_steps, t0=t0, h=h, rec=_ptr(rec),
            n_rec=len(rec_slots), rec_slots=_ptr(rec_slots), cols=_ptr(cols), rec_width=rec_width,
            n_keep=n_keep, keep_runs=_ptr(keep_runs), keep_out=_ptr(keep_out),
            keep_offsets=_ptr(keep_offsets), keep_step=keep_step,
            n_keep_slots=0 if keep_slots is None else len(keep_slots), keep_slots=_ptr(keep_slots))
        done = self.core.lib.core_loop(ctypes.byref(self.loop), ctypes.byref(call))
        if done == -2:
            raise ValueError("the loop has more blocks or ports than core_loop takes "
                             "(CORE_LOOP_MAX_BLOCKS, CORE_LOOP_MAX_PORTS in core.h)")
        return int(done)

    def error(self, r: int, h: float, t0: float = 0.0) -> str:
        """The error of stopped run ``r`` in the master's words: the block's refusal, or
        its outputs that are NaN."""
        step = self.plan.steps[int(self.fail_block[r])]
        t = t0 + int(self.fail_step[r]) * h
        where = f"{step.name} ({step.kind}) at t = {t:.6f} s"
        if self.fail_nan[r]:
            a, b = step.outputs
            names = self.plan.signals[a:b]
            bad = [n for n, v in zip(names, self.sig[r, a:b], strict=True) if v != v]
            return f"{where}: output {', '.join(bad)} is NaN"
        raw = self.msgs.raw[r * MESSAGE_LENGTH:(r + 1) * MESSAGE_LENGTH]
        message = raw.split(b"\0", 1)[0].decode()
        return f"{where}: {message}"


def simulate_native(core: Any, plan: StepPlan, slaves: Sequence[Any], ref_rows: np.ndarray,
                    n: int, start_time: float, h: float, recorder: Any,
                    progress: Callable[[int], None] | None,
                    stop: Callable[[], Any],
                    observers: Sequence[Any] = ()) -> tuple[int, str | None, bool]:
    """The master's steps 3 (``do_step``, recorded) for one run on the core: the slaves
    (:class:`~orchestration.engines.slaves.NativeSlave`, set up and initialized, their
    outputs recorded) in the plan's order, ``ref_rows`` ``(n, n_feed)``.

    The recorder's rows are filled by the kernel (1,000 steps a call); the other
    ``observers`` (:class:`orchestration.engines.plan.Observer`) are shown each of those
    rows after the call, as :func:`~orchestration.engines.plan.step_loop` shows them the
    signal vector after each step; the master's progress calls and interruption checks
    come at the same multiples of 1,000 steps.  Returns ``(steps done, error or None,
    interrupted)``.
    """
    kinds_p_x = [(s.block, np.frombuffer(s.p), np.frombuffer(s.x).reshape(1, -1))
                 for s in slaves]
    kernel = Kernel(core, plan, kinds_p_x, 1)
    for step, s in zip(plan.steps, slaves, strict=True):
        a, b = step.outputs
        kernel.sig[0, a:b] = s.y[:]
    ref = np.ascontiguousarray(ref_rows, dtype=np.float64).reshape(1, n, -1)
    which = np.zeros(1, dtype=np.int64)
    slots = _longs(range(plan.size))
    cols = np.zeros(1, dtype=np.int64)
    k = 0
    while k < n:
        end = min(n, (k // CHUNK + 1) * CHUNK)
        out = recorder.rec[recorder.rows:recorder.rows + end - k]
        kernel.run(ref, which, k, end - k, start_time, h, out, slots, cols, 1)
        failed = int(kernel.fail_step[0])
        done = failed if failed >= 0 else end
        recorder.rows += done - k
        for observer in observers:  # the rows the kernel recorded, one step at a time
            for j in range(done - k):
                observer.observe(k + j + 1, out[j])
        if failed >= 0:
            return failed, kernel.error(0, h, start_time), False
        k = end
        if progress is not None and k % 1000 == 0:
            progress(k)
        if stop():
            return k, None, True
    return k, None, False
