"""The stepping plan: the order and the connections of a system as slots, computed once."""

from __future__ import annotations

import pytest

from components.catalogue import spec
from components.roles import CONTOUR, CONTROLLER
from orchestration.engines.plan import step_plan
from orchestration.system import (
    FEED,
    GAUSS_SEIDEL,
    JACOBI,
    NO_BLOCK,
    REFERENCE_SIGNALS,
    SystemDescriptionError,
    paper_system,
)


@pytest.mark.parametrize("blocks", [None, {CONTOUR: NO_BLOCK}])
def test_each_input_reads_the_slot_of_the_signal_connected_to_it(blocks):
    system = paper_system(blocks=blocks)
    plan = step_plan(system, GAUSS_SEIDEL)
    # the feed first, then each component's outputs in the order, then the zero slot
    assert plan.signals[: len(REFERENCE_SIGNALS)] == tuple(f"{FEED}.{s}" for s in REFERENCE_SIGNALS)
    outputs = [f"{c}.{p.name}" for c in system.order for p in spec(system.component(c).kind).outputs]
    assert list(plan.signals[len(REFERENCE_SIGNALS):]) == outputs
    assert plan.zero == len(plan.signals) and plan.size == plan.zero + 1
    feeds = {c.dst: c.src for c in system.connections}
    for step in plan.steps:
        a, b = step.outputs
        assert all(s.startswith(f"{step.name}.") for s in plan.signals[a:b])
        for port, slot in zip(spec(step.kind).inputs, step.inputs, strict=True):
            dst = f"{step.name}.{port.name}"
            if dst in system.open:
                assert slot == plan.zero
            else:
                assert plan.signals[slot] == feeds[dst]
    assert [s.name for s in plan.steps] == list(system.order)
    if blocks:  # the controller's i_c reads the zero slot
        ctrl = next(s for s in plan.steps if s.name == CONTROLLER)
        assert ctrl.inputs[-2:] == (plan.zero, plan.zero)


def test_the_plan_knows_its_mode_and_refuses_an_unfed_signal():
    assert step_plan(paper_system(), JACOBI).jacobi
    assert not step_plan(paper_system(), GAUSS_SEIDEL).jacobi
    with pytest.raises(SystemDescriptionError, match="mode must be one of"):
        step_plan(paper_system(), "random")
    with pytest.raises(SystemDescriptionError, match=r"feed\.q_ref\.x"):
        step_plan(paper_system(), GAUSS_SEIDEL, feed=())  # no feed and no player
