"""The loop linearized on the compiled core: the declared state layout perturbed.

:func:`orchestration.tuning.linearize.linearize` on the core (``CONTOURING_CORE=native``):
the same method (the analysis plant, the line, ``warmup`` steps, central differences of
one step), but the state is the declared layout of :mod:`fmus.native.layout` instead of
the numpy arrays found inside each block's array state:

- every real element of every block's memory ``x`` (the catalogue's declared state,
  :attr:`components.catalogue.BlockSpec.state`, as ``fmus/native/layout.py`` lays it out:
  ``Plant.q.x``, ``Contour.integral``, ...; not the 0/1 flags), a row of one ``(runs, nx)``
  array per block, stepped by ``core_step_many``;
- the signals a block reads before their block writes them in the step (Gauss-Seidel: the
  outputs of a block later in the order, the plant's measured position for the contour
  block; Jacobi: every output read): the loop's memory between two steps that the blocks do
  not hold themselves (``Plant.q.x (signal)``).

An element the step carries untouched and nothing reads (a LuGre bristle state with the
friction off: its row and column of :math:`A` the identity's, its rows of :math:`B` and
columns of :math:`C` zero) is not state and is left out
(:func:`orchestration.tuning.linearize.differences`, the numpy analysis's rule too).
A signal and the block memory it duplicates (the
plant's ``q.x`` and its ``q_meas.x``) are both kept: the realization has one more pole,
at 0, and the same transfer, so the spectral radius and the input sensitivity are those
of the numpy analysis (``tests/native/test_core_backends.py``).  The bounds of the
blocks' faults (the stage's travel) are infinite here (:func:`guard_slots`): the numpy
analysis tests no faults either.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from components.catalogue import spec
from components.roles import AXES, PLANT
from orchestration.engines.batch_native import _Rows
from orchestration.engines.plan import Turn, step_loop, step_plan
from orchestration.tuning.linearize import LinearLoop, differences, perturbations


def _held_signals(plan: Any) -> list[int]:
    """The signal slots read in a step before their block writes them (the loop's memory
    outside the blocks), ascending."""
    written: set[int] = set()
    held: set[int] = set()
    for st in plan.steps:
        for slot in st.inputs:
            if slot >= plan.n_feed and slot != plan.zero and (plan.jacobi or slot not in written):
                held.add(slot)
        written.update(range(*st.outputs))
    return sorted(held)


class _CoreRows:
    """One block of the core over the runs' rows (``p``, ``x``: ``(runs, np)``, ``(runs, nx)``;
    ``sig``: ``(runs, plan.size)``) as a :class:`~orchestration.engines.plan.Turn`; the
    plant's inputs as read appended to ``read``, then moved by ``d`` (``(runs, axes)``)."""

    def __init__(self, st: Any, block: Any, p: np.ndarray, x: np.ndarray, sig: np.ndarray,
                 read: list[np.ndarray], d: np.ndarray | None, repeat: int = 1) -> None:
        self.st, self.block, self.p, self.x, self.sig = st, block, p, x, sig
        self.read, self.d, self.repeat = read, d, repeat
        self.u = self.y = np.empty(0)

    def turn(self) -> Turn:
        return Turn(self.inputs, self.set_inputs, self.do_step, self.collect)

    def inputs(self, sig: np.ndarray) -> np.ndarray:
        u = np.ascontiguousarray(sig[:, list(self.st.inputs)])
        if self.st.name == PLANT:
            self.read.append(u[:, :len(AXES)].copy())
            if self.d is not None:
                u[:, :len(AXES)] += self.d.T
        return u

    def set_inputs(self, u: np.ndarray) -> None:
        self.u = u

    def do_step(self, t: float, h: float) -> None:
        self.y = np.empty((len(self.sig), self.block.ny))
        self.block.step_many(len(self.sig), self.p, self.x, self.u, self.y, t, h,
                             repeat=self.repeat)

    def collect(self, t: float) -> None:
        self.sig[:, slice(*self.st.outputs)] = self.y


def guard_slots(kind: str, slots: Any) -> list[int]:
    """The slots of ``p`` of block ``kind`` that bound a fault (:attr:`components.block.Fault.within`:
    the stage's ``travel.x``, ``travel.y``).  The linearization measures the law near the
    line; a candidate's unlimited analysis loop may leave the stage's travel within the
    warm-up steps, and the C step refuses such a step where the numpy analysis, which tests
    no faults, goes on: with these bounds infinite both step the same law."""
    state = getattr(spec(kind), "state", None)
    within = {f.within for f in (state.faults if state is not None else ()) if f.within}
    return [i for name, i in slots.items() if name.partition(".")[0] in within]


def _made_of(system: Any) -> tuple[Any, ...]:
    """What :func:`~orchestration.engines.plan.step_plan` makes a system's steps of (its
    order, each component's kind, the connections): systems alike in it have the same plan."""
    return (tuple(system.order), tuple(system.component(n).kind for n in system.order),
            frozenset((c.src, c.dst) for c in system.connections))


def linearize_native(core: Any, systems: Sequence[Any], refs: np.ndarray, order: str, h: float,
                     warmup: int, delta: float) -> list[LinearLoop]:
    """The :class:`~orchestration.tuning.linearize.LinearLoop` of each system on its line
    (``refs``: ``(M, warmup + 1, signal)``), the loop on the core."""
    plan = step_plan(systems[0], order)
    wiring = [(s.kind, s.inputs) for s in plan.steps]
    first = _made_of(systems[0])
    for system in {id(s): s for s in systems[1:]}.values():  # a system shared by directions once
        if _made_of(system) != first and [(s.kind, s.inputs)
                                          for s in step_plan(system, order).steps] != wiring:
            raise ValueError("linearize: every configuration must have the same blocks")
    M = len(systems)
    blocks, P, X = [], [], []
    sig = np.zeros((M, plan.size))
    distinct = {id(s): s for s in systems}  # the directions of a parameter set share a system
    position = {key: n for n, key in enumerate(distinct)}
    which = [position[id(s)] for s in systems]
    for st in plan.steps:
        block = core.blocks[st.kind]
        rows = _Rows(block, st.kind, h)
        p = np.stack([rows.row(s.component(st.name).parameters)
                      for s in distinct.values()])[which]
        x, y = np.empty((M, block.nx)), np.empty((M, block.ny))
        started: dict[bytes, tuple[Any, Any]] = {}  # a parameter row's start, made once
        for m in range(M):
            key = p[m].tobytes()
            if key not in started:
                started[key] = block.init(np.ascontiguousarray(p[m]))
            x0, y0 = started[key]
            x[m], y[m] = np.frombuffer(x0), np.frombuffer(y0)
        p[:, guard_slots(st.kind, rows.slot)] = np.inf  # started, then the law without guards
        sig[:, slice(*st.outputs)] = y
        blocks.append(block)
        P.append(p)
        X.append(x)

    def step(k: int, ref: np.ndarray, d: np.ndarray | None = None, repeat: int = 1
             ) -> np.ndarray:
        """Step ``k`` of every run by the plan's loop (:func:`~orchestration.engines.plan.
        step_loop`), each block a turn over its rows (``repeat`` runs to a parameter row);
        returns the plant's inputs as read."""
        read: list[np.ndarray] = []

        def feed(_: int) -> None:
            sig[:, :plan.n_feed] = ref

        stepping = [_CoreRows(st, block, P[j], X[j], sig, read, d, repeat).turn()
                    for j, (st, block) in enumerate(zip(plan.steps, blocks, strict=True))]
        step_loop(stepping, plan.jacobi, k + 1, h, feed=feed, signals=sig, k0=k)
        return read[-1]

    for k in range(warmup):
        step(k, refs[:, k, :])
    held = _held_signals(plan)
    elements = [(j, i) for j, st in enumerate(plan.steps)
                for i, (_, e) in enumerate(spec(st.kind).state.memory) if not e.flag]
    n_x = len(elements) + len(held)
    R = 2 * (n_x + len(AXES)) + 1
    idx = np.repeat(np.arange(M), R)  # each configuration's R runs (its parameter row R times)
    X = [np.ascontiguousarray(x[idx]) for x in X]
    sig = np.ascontiguousarray(sig[idx])
    sign = perturbations(n_x + len(AXES), R, M)
    for e, (j, i) in enumerate(elements):
        X[j][:, i] += delta * sign[e]
    for e, slot in enumerate(held, start=len(elements)):
        sig[:, slot] += delta * sign[e]
    read = step(warmup, np.repeat(refs[:, warmup, :], R, axis=0), delta * sign[n_x:], R)
    x1 = np.concatenate([np.stack([X[j][:, i] for j, i in elements]),
                         sig[:, held].T if held else np.empty((0, M * R))])
    labels = tuple([f"{plan.steps[j].name}.{spec(plan.steps[j].kind).state.memory[i][0]}"
                    for j, i in elements]
                   + [f"{plan.signals[slot]} (signal)" for slot in held])
    return differences(x1, read.T, M, delta, h, labels)
