"""The stepping plan and the one loop that steps it.

libcosim's idea: an *algorithm* (the order of the calls and where each input comes from)
apart from the *execution* (the slaves doing the steps) and the *observers* (the
recording, the metrics).  :func:`step_plan` turns a :class:`~orchestration.system.System`
into a :class:`StepPlan`: one flat signal vector (the reference signals the master feeds
first, then each component's outputs contiguously, in the order, then a constant zero for
the inputs declared open), and per component the slots its inputs read and the range its
outputs write; the index arrays are precomputed here, so the plan adds no work per step.

:func:`step_loop` is the loop every engine of the project runs (fmpy's ``simulation.py``
shape, read top to bottom): per step the feed, then each unit's turn in the plan's order,
Gauss-Seidel (each unit reads the vector as it is when its turn comes) or Jacobi (all read
and step, then all write), then the observers.  A unit's turn is the slave
protocol's calls, bound once (:class:`Turn`): the master's slaves
(:func:`orchestration.engines.master.simulate`), the batch's groups of runs as arrays
(:func:`orchestration.engines.batch_loop.lockstep`, one turn for the whole plan on the
compiled core) and the linearization's perturbed runs
(:func:`orchestration.tuning.linearize._step`) are all stepped here.  An observer
(:class:`Observer`: the master's :class:`~orchestration.engines.master.Recorder`, the
batch's metrics and records) sees the signals after initialization and after each step and
never steps anything.  The compiled core's ``core_loop`` (``fmus/native/core/loop.c``) is
this loop in C for the blocks of the core.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from components.catalogue import spec
from orchestration.system import (
    EXECUTION_MODES,
    FEED,
    REFERENCE_SIGNALS,
    System,
    SystemDescriptionError,
)


@dataclass(frozen=True)
class PlanStep:
    """One component's turn: where its inputs come from, where its outputs go.

    ``sources`` names the signal each input reads (``"Plant.q.x"``, ``"feed.q_ref.x"``;
    ``""`` for an open input), ``inputs`` the slots of those signals in the vector (the
    zero slot for an open input), ``outputs`` the slice ``(a, b)`` its outputs fill.
    """

    name: str
    kind: str
    sampled: bool
    sources: tuple[str, ...]
    inputs: tuple[int, ...]
    outputs: tuple[int, int]


@dataclass(frozen=True)
class StepPlan:
    """The order and the connections of a system, as slots of one signal vector.

    ``signals`` names each slot (the feed's signals first, then the outputs in the order;
    the zero slot, last, is unnamed); ``sampled`` says per slot whether a recorded row
    takes its value after the step (a sampled block's output, the feed) or before it.
    """

    mode: str
    signals: tuple[str, ...]
    sampled: tuple[bool, ...]
    steps: tuple[PlanStep, ...]
    n_feed: int

    @property
    def zero(self) -> int:
        """The slot of the constant zero that open inputs read."""
        return len(self.signals)

    @property
    def size(self) -> int:
        """Length of the signal vector (the signals and the zero slot)."""
        return len(self.signals) + 1

    @property
    def jacobi(self) -> bool:
        return self.mode == EXECUTION_MODES[1]

    def slot(self) -> dict[str, int]:
        """Signal name -> slot."""
        return {name: i for i, name in enumerate(self.signals)}


def step_plan(system: System, mode: str, feed: Sequence[str] = REFERENCE_SIGNALS) -> StepPlan:
    """The :class:`StepPlan` of ``system`` in execution mode ``mode``.

    ``feed`` are the reference signals the master feeds (none when a component of the
    system plays the reference).

    Raises
    ------
    SystemDescriptionError
        For an unknown mode or a connection from a signal the vector does not hold.
    """
    if mode not in EXECUTION_MODES:
        raise SystemDescriptionError(f"mode must be one of {list(EXECUTION_MODES)}, got {mode!r}")
    signals = [f"{FEED}.{s}" for s in feed]
    sampled = [True] * len(signals)
    ranges: dict[str, tuple[int, int]] = {}
    for name in system.order:
        entry = spec(system.component(name).kind)
        a = len(signals)
        signals += [f"{name}.{p.name}" for p in entry.outputs]
        sampled += [entry.sampled] * len(entry.outputs)
        ranges[name] = (a, len(signals))
    slot = {s: i for i, s in enumerate(signals)}
    zero = len(signals)
    feeds = {c.dst: c.src for c in system.connections}
    steps = []
    for name in system.order:
        comp = system.component(name)
        entry = spec(comp.kind)
        sources = tuple(feeds.get(f"{name}.{p.name}", "") for p in entry.inputs)
        for src in sources:
            if src and src not in slot:
                raise SystemDescriptionError(
                    f"connection {src} -> {name}: the signal is not fed (a reference signal "
                    f"with no feed and no player?)")
        steps.append(PlanStep(name, comp.kind, entry.sampled, sources,
                              tuple(slot[s] if s else zero for s in sources), ranges[name]))
    return StepPlan(mode, tuple(signals), tuple(sampled), tuple(steps), len(feed))


class Observer(Protocol):
    """What the loop tells its observers (libcosim's observers, fmpy's ``Recorder``).

    ``observe(steps, signals)`` is called with ``steps = 0`` after initialization (by the
    engine, before its loop) and ``steps = k + 1`` after step ``k``; ``signals`` is the
    engine's signal vector in the plan's slots: the master's one run (a sequence of
    ``plan.size`` floats), the batch's runs (a ``(signals + 1, runs)`` array, a column per
    run).  It is the loop's own vector, valid during the call only: an observer copies
    what it keeps.
    """

    def observe(self, steps: int, signals: Any) -> None:
        """The signals after ``steps`` steps."""


class Turn(NamedTuple):
    """One unit's turn in a step, its calls bound once (the slave protocol's order).

    ``read(signals)`` gives the unit's inputs from the signal vector, ``set_inputs(u)`` and
    ``do_step(t, h)`` step it, ``collect(t)`` writes its outputs into the vector (checked,
    ``t`` naming the time of a failure).  Only ``collect`` writes the vector, so in Jacobi
    order every unit's read before the first ``collect`` sees the last step's outputs.  A
    unit that fails raises, or (the batch) marks its failed runs and goes on.
    """

    read: Callable[[Any], Any]
    set_inputs: Callable[[Any], None]
    do_step: Callable[[float, float], None]
    collect: Callable[[float], None]


def step_loop(turns: Sequence[Turn], jacobi: bool, n: int, h: float, *,
              feed: Callable[[int], None], signals: Any,
              observers: Sequence[Observer] = (), t0: float = 0.0, k0: int = 0,
              progress: Callable[[int], None] | None = None,
              stop: Callable[[], int] | None = None) -> tuple[int, int]:
    """Steps ``k0 .. n - 1`` of the units ``turns`` (in the plan's order) at
    ``t = t0 + k h`` (an integer step counter, never ``t += h``).

    ``signals`` is the signal vector (the master's list, the batch's matrix) each turn's
    ``read`` is given and the observers are shown.  Per step ``k``: ``feed(k)`` writes the
    reference row ``k`` into it; each unit takes its turn, Gauss-Seidel or (``jacobi``)
    Jacobi; each observer sees ``signals`` after the step; ``progress(k + 1)`` every 1000
    steps; then ``stop()`` (a signal number, 0 for none:
    :func:`orchestration.engines.interrupts.deferred`) ends the loop between two steps.
    Returns ``(steps done, the signal that stopped it or 0)``; a unit's exception
    propagates, what was observed before it kept by the observers.
    """
    observes = [observer.observe for observer in observers]
    for k in range(k0, n):
        t = t0 + k * h
        feed(k)
        if jacobi:  # all read and step before any writes: each reads the last step's outputs
            for read, set_inputs, do_step, _ in turns:
                set_inputs(read(signals))
                do_step(t, h)
            for _, _, _, collect in turns:
                collect(t)
        else:  # each reads the vector as it is when its turn comes (the zero-delay loop)
            for read, set_inputs, do_step, collect in turns:
                set_inputs(read(signals))
                do_step(t, h)
                collect(t)
        done = k + 1
        for observe in observes:
            observe(done, signals)
        if progress is not None and done % 1000 == 0:
            progress(done)
        if stop is not None:
            signum = stop()
            if signum:
                return done, signum
    return max(n, k0), 0
