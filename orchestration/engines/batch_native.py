"""The batch's runs on the compiled core: each run's state a row of one array, stepped in C.

:func:`orchestration.engines.batch_loop.lockstep` steps its runs either through the
blocks' array protocol on numpy (:func:`~orchestration.engines.batch_loop.prepare`) or,
when the core is chosen (``CONTOURING_CORE=native``, :func:`fmus.native.core.for_backend`)
and every block of every run has a C implementation, through :class:`NativeBatch`: the runs
are partitioned by their stepping plan (the same blocks wired alike), each partition one
:class:`~orchestration.engines.native_loop.Kernel` whose blocks' parameters and states are
``(runs, np)`` and ``(runs, nx)`` arrays in the layout of :mod:`fmus.native.layout`
(``STATES``), and a call steps every run of a partition for a chunk of steps, the loop
over the runs in C (``core_loop``).  What the metrics read (the rows of the signal matrix
the loop asks for) is copied out per step into a preallocated buffer, the kept runs' whole
records into their arrays.

A run on the core has the direct backend's bits (the C blocks are the scalar Python
blocks' to the bit, ``tests/native``); the numpy batch rounds ``exp``, ``sin`` and
``hypot`` as numpy does, so the two batches differ in the last bits
(``docs/performance.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD_PARAMETER, spec
from components.parameters import flatten
from orchestration.engines.native_loop import Kernel
from orchestration.engines.plan import step_plan
from orchestration.system import System

#: Bytes of the per-step buffer the kernel fills between two calls (the rows the metrics
#: read, for every run): a chunk of steps is as many as fit, at most 1,000.
CHUNK_BYTES = 8 << 20


def natively(core: Any, systems: Sequence[System]) -> bool:
    """Every component of every run has a block in the core."""
    return all(c.kind in core.blocks for s in {id(s): s for s in systems}.values()
               for c in s.components)


def core_for(backend: str, systems: Sequence[System]) -> Any:
    """The loaded core if ``backend`` (``"batch"``, ``"linearize"``) runs on it
    (``CONTOURING_CORE``: :func:`fmus.native.core.for_backend`) and every block of
    ``systems`` has a C implementation; else None (numpy)."""
    from fmus.native.core import for_backend, say_python_blocks

    core = for_backend(backend)
    if core is None:
        return None
    if natively(core, systems):
        return core
    say_python_blocks(backend, sorted({c.kind for s in systems for c in s.components
                                       if c.kind not in core.blocks}))
    return None


class _Rows:
    """The ``p`` rows of one block for parameter values over its defaults, made fast: the
    defaults' row once, then the values given put into their slots (the values were checked
    by the block's dataclass before: :func:`~orchestration.engines.batch_loop._made`)."""

    def __init__(self, block: Any, kind: str, h: float) -> None:
        entry = spec(kind)
        values = flatten(entry.defaults())
        if entry.fixed_step:
            values[SAMPLE_PERIOD_PARAMETER] = h
        self.base = np.frombuffer(block.parameters(values)).copy()
        self.slot = {p.name: i for i, p in enumerate(block.layout.parameters)}
        self.choices = {p.name: p.choices for p in block.layout.parameters if p.choices}
        self.cache: dict[Any, np.ndarray] = {}

    def row(self, parameters: Mapping[str, Any]) -> np.ndarray:
        key = tuple(sorted(parameters.items()))
        got = self.cache.get(key)
        if got is None:
            got = self.base.copy()
            for name, value in parameters.items():
                if name in self.choices and isinstance(value, str):
                    value = self.choices[name].index(value)
                got[self.slot[name]] = float(value)
            self.cache[key] = got
        return got


class NativeBatch:
    """N runs' loop on the core: the fields :func:`~orchestration.engines.batch_loop.lockstep`
    reads of a :class:`~orchestration.engines.batch_loop.Loop` (``S`` with the start outputs,
    ``row``, ``zero``, ``sampled_key``, ``groups`` by component name with each group's
    ``kind`` and run ``index``, ``plans``), and :meth:`step`."""

    def __init__(self, core: Any, systems: Sequence[System], order: str, h: float) -> None:
        self.h = h
        N = len(systems)
        by_id: dict[int, Any] = {}
        for system in systems:
            if id(system) not in by_id:
                by_id[id(system)] = step_plan(system, order)
        self.plans = plans = [by_id[id(system)] for system in systems]
        self.row: dict[str, int] = {}
        self.sampled_key: dict[str, bool] = {}
        parts: dict[Any, list[int]] = {}
        for r, plan in enumerate(plans):
            for key, sampled in zip(plan.signals, plan.sampled, strict=True):
                self.row.setdefault(key, len(self.row))
                self.sampled_key[key] = sampled
            signature = (plan.signals, tuple((st.name, st.kind, st.inputs) for st in plan.steps))
            parts.setdefault(signature, []).append(r)
        self.zero = zero = len(self.row)
        self.S = np.zeros((zero + 1, N))
        members: dict[tuple[str, str], list[int]] = {}
        rows = {}
        self.parts = []
        for runs in parts.values():
            plan = plans[runs[0]]
            blocks = []
            for st in plan.steps:
                members.setdefault((st.name, st.kind), []).extend(runs)
                block = core.blocks[st.kind]
                maker = rows.setdefault(st.kind, _Rows(block, st.kind, h))
                p = np.stack([maker.row(systems[r].component(st.name).parameters) for r in runs])
                x = np.empty((len(runs), block.nx))
                y = np.empty((len(runs), block.ny))
                starts: dict[int, tuple[Any, Any]] = {}
                for i, r in enumerate(runs):  # the same parameters start alike: init once
                    key = id(maker.row(systems[r].component(st.name).parameters))
                    if key not in starts:
                        x0, y0 = block.init(np.ascontiguousarray(p[i]))
                        starts[key] = (np.frombuffer(x0), np.frombuffer(y0))
                    x[i], y[i] = starts[key]
                blocks.append((block, p, x))
                a, b = st.outputs
                self.S[[self.row[k] for k in plan.signals[a:b]], np.asarray(runs)[:, None]] = y
            kernel = Kernel(core, plan, blocks, len(runs))
            slot = {k: i for i, k in enumerate(plan.signals)}
            kernel.sig[:, :len(plan.signals)] = self.S[[self.row[k] for k in plan.signals]][
                :, runs].T
            self.parts.append(SimpleNamespace(runs=np.asarray(runs, dtype=np.int64),
                                              kernel=kernel, slot=slot, plan=plan))
        self.groups = {name: [SimpleNamespace(name=name, kind=kind, index=np.asarray(runs))
                              for (n, kind), runs in members.items() if n == name]
                       for name in {n for n, _ in members}}

    def start(self, ref_own: np.ndarray, which: np.ndarray, n: int, need: Sequence[int],
              kept: np.ndarray, rec_all: np.ndarray, ends: np.ndarray | None = None) -> None:
        """Ready to step ``n`` steps: ``ref_own`` (step, signal, reference) and each run's
        reference ``which``; ``need`` the rows of ``S`` the metrics and series read for every
        run; the kept runs (``kept``, ascending) recorded into ``rec_all`` (run, row,
        signal) from row 1 on.  With ``ends``, run ``r`` is stepped only while ``k <
        ends[r]`` (its own reference's length: the steps of the padding are not taken, and
        its rows after them are left as they were)."""
        self.ref = np.ascontiguousarray(ref_own.transpose(2, 0, 1))
        self.which = np.asarray(which, dtype=np.int64)
        self.n = n
        self.need = np.asarray(need, dtype=np.int64)
        N = self.S.shape[1]
        self.chunk = int(max(1, min(1000, CHUNK_BYTES // max(1, 8 * len(need) * N))))
        # row 0: the rows before the chunk's first step; row 1 + b: after its step b
        self.out = np.empty((self.chunk + 1, len(need), N))
        self.out[0] = self.S[self.need]
        self.rec_all, self._k0, self.steps = rec_all, 0, 0
        keys = sorted(self.row, key=self.row.get)
        position = {int(r): i for i, r in enumerate(kept)}
        for part in self.parts:
            zero = part.plan.size - 1
            part.which = np.ascontiguousarray(self.which[part.runs])
            part.rec_slots = np.array([part.slot.get(keys[i], zero) for i in need], dtype=np.int64)
            local = [j for j, r in enumerate(part.runs) if int(r) in position]
            part.keep_runs = np.array(local, dtype=np.int64)
            part.keep_at = np.array([position[int(part.runs[j])] for j in local], dtype=np.int64)
            part.keep_slots = np.array([part.slot.get(k, zero) for k in keys], dtype=np.int64)
            part.end = None if ends is None else np.ascontiguousarray(ends[part.runs],
                                                                      dtype=np.int64)

    def advance(self, k: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Steps ``k .. k + c - 1`` of every run (``c`` = :attr:`chunk`, or the steps left):
        one kernel call per partition.  Returns ``(before, after, c)``: the rows ``need``
        before and after each step, ``(c, len(need), runs)`` views of one buffer."""
        if k:  # the last step's rows are the next chunk's first "before"
            self.out[0] = self.out[self.steps]
        self.steps = steps = min(self.chunk, self.n - k)
        zero = self.zero
        for part in self.parts:
            offsets = (part.keep_at * (self.n + 1) + k + 1) * zero
            part.kernel.run(self.ref, part.which, k, steps, 0.0, self.h, self.out[1:],
                            part.rec_slots, part.runs, self.S.shape[1], part.keep_runs,
                            self.rec_all if len(part.keep_runs) else None,
                            np.ascontiguousarray(offsets, dtype=np.int64), zero,
                            part.keep_slots, part.end)
        return self.out[:steps], self.out[1:steps + 1], steps

    def step(self, k: int) -> list[tuple[int, str]]:
        """Step ``k`` alone, for a loop that goes one step at a time: the rows ``need`` of
        ``S`` filled with the values after it (every :attr:`chunk` steps one
        :meth:`advance`); returns the runs stopped at this step, each with its error in the
        master's words."""
        if k == 0 or k >= self._k0 + self.steps:
            self.advance(k)
            self._k0 = k
        self.S[self.need] = self.out[1 + k - self._k0]
        return [(int(part.runs[j]), part.kernel.error(int(j), self.h)) for part in self.parts
                for j in np.flatnonzero(part.kernel.fail_step == k)]

    def failed(self) -> np.ndarray:
        """Each run's failed step (-1: none)."""
        fail = np.full(self.S.shape[1], -1, dtype=np.int64)
        for part in self.parts:
            fail[part.runs] = part.kernel.fail_step
        return fail

    def failures(self) -> list[tuple[int, int, str]]:
        """Per stopped run, ``(run, step, error in the master's words)``."""
        return [(int(part.runs[j]), int(part.kernel.fail_step[j]),
                 part.kernel.error(int(j), self.h))
                for part in self.parts for j in np.flatnonzero(part.kernel.fail_step >= 0)]


def lockstep_native(loop: NativeBatch, metrics: Any, lengths: np.ndarray, at: Mapping[int, int],
                    rows: Mapping[str, Any], estimates: Callable[..., tuple[Any, Any]],
                    kept_series: np.ndarray, progress: Callable[[int], None] | None
                    ) -> tuple[np.ndarray, list[str | None]]:
    """The steps of :func:`~orchestration.engines.batch_loop.lockstep` on the core, a chunk of
    steps at a time: the kernel steps every run (:meth:`NativeBatch.advance`) and the
    metrics observe the chunk (``metrics.add_steps``), with no Python per step.

    ``at`` gives the column of the kernel's copied-out rows (``need`` of
    :meth:`NativeBatch.start`) that holds each row of ``S``; ``rows`` names the rows of ``S``
    the metrics read (``q``, ``q_true``, ``applied``: one
    per axis, None for a plant with no applied current; ``series``); ``estimates(k, c,
    before, after)`` gives the chunk's ``(e_n, e_t)``, ``(c, runs)`` each (after the step:
    the controllers' at ``t_k``; before it: the plant's measured position).  Returns each
    run's steps counted and error, as the loop's per-step version does."""
    n, N = loop.n, loop.S.shape[1]
    zero = np.zeros((loop.chunk, N))  # the current of a plant without one
    contour = np.empty((loop.chunk, N))
    ties = np.empty(loop.chunk * N, dtype=np.int64)
    alive = np.empty((loop.chunk, N), bool)
    k = 0
    with np.errstate(all="ignore"):
        while k < n:
            before, after, c = loop.advance(k)
            fail = loop.failed()
            kb = np.arange(k, k + c)[:, None]
            a = alive[:c]
            np.less(kb, lengths, out=a)  # a run counts while its reference lasts, until it fails
            a &= (fail < 0) | (fail > kb)
            q_true = [before[:, at[i], :] for i in rows["q_true"]]
            applied = [before[:, at[i], :] if i is not None else zero[:c] for i in rows["applied"]]
            e_n, e_t = estimates(k, c, before, after)
            metrics.add_steps(k, a, e_n, e_t, q_true[0], q_true[1], applied, contour[:c], ties)
            for j, i in enumerate(rows["series"]):
                kept_series[j, k:k + c, :] = after[:, at[i], :]
            if progress is not None:
                for done in range((k // 1000 + 1) * 1000, k + c + 1, 1000):
                    progress(done)
            k += c
    fail = loop.failed()
    steps = np.where((fail >= 0) & (fail < lengths), fail, lengths)
    errors: list[str | None] = [None] * N
    for r, kf, message in loop.failures():
        if kf < lengths[r]:
            errors[r] = message
    return steps, errors
