"""The native core in the closed loop: the paper's experiments, bit for bit.

The master (:func:`orchestration.engines.master.simulate`) steps the loop once on the
Python blocks (:class:`DirectSlave`) and once on the C blocks (:class:`NativeSlave`: the
whole loop in C, ``core_loop``), in the same Gauss-Seidel order from the same feed of the
reference; every recorded signal of every step -- the reference, the contour block's,
the controller's and the stage's outputs -- must have the same bits.  The paper's two
experiments with both controllers of ``contouring paper`` (the default reading), and the
circle with every other contour block and with the other readings of the paper.
"""

from __future__ import annotations

import numpy as np
import pytest

from components.catalogue import SAMPLE_PERIOD, spec
from fmus.native.core import compiler, load
from orchestration.engines.master import simulate
from orchestration.engines.slaves import DirectSlave, NativeSlave
from orchestration.experiments import CONTROLLERS, DEFAULT_READING, EXPERIMENTS, Controller, reading
from orchestration.system import REFERENCE_SIGNALS, build_system

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(compiler() is None,
                                 reason="no C compiler found: the native core cannot be built")]


def native_factory(name: str, kind: str) -> NativeSlave:
    """The direct backend on the core (what ``direct_factory`` gives when it is built): the
    master then steps every block in C (``core_loop``)."""
    return NativeSlave(name, kind, load()[kind])


@pytest.fixture(scope="module")
def tables():
    return {exp.name: exp.reference() for exp in EXPERIMENTS}


def both(table, reading_name: str, controller: str, contour: str | None = None):
    """The raw results of the direct backend and of the native core for one run of
    ``contouring paper`` (the reading's parameters and look-ahead, ``run_paper``'s loop)."""
    r = reading(reading_name)
    loop = Controller(controller).loop(contour)
    system = build_system(table, loop["contour"], r.run_parameters(), blocks=loop["blocks"])
    fed = table.shifted(r.v_ahead, r.a_ahead)
    signals = {s: fed[s].to_numpy() for s in REFERENCE_SIGNALS}
    python = simulate(system, signals, step_size=SAMPLE_PERIOD, slave_factory=DirectSlave)
    native = simulate(system, signals, step_size=SAMPLE_PERIOD, slave_factory=native_factory)
    return python, native


def assert_same_bits(python, native) -> None:
    assert python.complete and native.complete, (python.error, native.error)
    assert python.columns == native.columns
    assert python.values.shape == native.values.shape
    a, b = python.values.view(np.uint64), native.values.view(np.uint64)
    if not np.array_equal(a, b):
        row, col = np.argwhere(a != b)[0]
        pytest.fail(f"first difference at step {row}, {python.columns[col]}: "
                    f"{python.values[row, col]!r} (Python) != {native.values[row, col]!r} (C)")


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("experiment", [e.name for e in EXPERIMENTS])
def test_the_paper_experiments_on_the_core_equal_the_direct_backend(tables, experiment, controller):
    python, native = both(tables[experiment], DEFAULT_READING, controller)
    assert len(python.values) == len(tables[experiment])
    # the run recorded the three blocks' outputs: the contour current moved the stage
    assert {"Contour.i_c.x", "Controller.i.y", "Plant.q_true.y"} <= set(python.sources.values())
    assert np.abs(python.values[:, python.columns.index("v_true.x")]).max() > 0.01
    assert_same_bits(python, native)


@pytest.mark.parametrize("contour", ["CrossCoupledContour", "VariableGainCrossCoupled",
                                     "TaskFrameContour", "PolarContour"])
def test_every_contour_block_on_the_circle_equals_the_direct_backend(tables, contour):
    python, native = both(tables["circle"], DEFAULT_READING, "acceleration+contour", contour)
    assert f"Contour.{spec(contour).outputs[2].name}" in python.sources.values()
    assert_same_bits(python, native)


@pytest.mark.parametrize("reading_name", ["cascaded", "power-rate-mm", "zero-delay"])
def test_the_other_readings_on_the_circle_equal_the_direct_backend(tables, reading_name):
    assert_same_bits(*both(tables["circle"], reading_name, "acceleration+contour"))
