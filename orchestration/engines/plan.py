"""The stepping plan: the order of a system's blocks and their connections, computed once.

libcosim's idea: an *algorithm* (the order of the calls and where each input comes from)
apart from the *execution* (the slaves doing the steps) and the *observers* (the
recording).  :func:`step_plan` turns a :class:`~orchestration.system.System` into a
:class:`StepPlan`: one flat signal vector (the reference signals the master feeds first,
then each component's outputs contiguously, in the order, then a constant zero for the
inputs declared open), and per component the slots its inputs read and the range its
outputs write.  The master (:func:`orchestration.engines.master.simulate`) and the batch
backend (:mod:`orchestration.engines.batch`) both step from it, Gauss-Seidel (each block
reads the vector as it is when its turn comes) or Jacobi (all read first); the index
arrays are precomputed here, so the plan adds no work per step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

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
