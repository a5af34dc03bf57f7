"""The loop built from roles: any fitting block, refusals before the run, the choice recorded."""

from __future__ import annotations

import numpy as np
import pytest

from components.roles import CONTOUR, CONTROLLER, PLANT
from orchestration.run import run
from orchestration.system import (
    NO_BLOCK,
    PAPER_BLOCKS,
    Component,
    Connection,
    System,
    SystemDescriptionError,
    paper_system,
)
from trajectory.circle import paper_circle


@pytest.fixture(scope="module")
def table():
    return paper_circle()


def test_without_a_contour_block_the_controller_current_input_is_open():
    s = paper_system(blocks={CONTOUR: NO_BLOCK})
    assert CONTOUR not in s.order
    assert s.open == ("Controller.i_c.x", "Controller.i_c.y")
    assert s.blocks[CONTOUR] is None and s.blocks[PLANT] == PAPER_BLOCKS[PLANT]


def test_a_block_that_does_not_fit_is_refused_before_the_run(table):
    with pytest.raises(SystemDescriptionError, match=r"AccelerationDOB cannot fill the role "
                       r"Contour.*i_c\.x \[A\]"):
        run(table, backend="direct", blocks={CONTOUR: "AccelerationDOB"})
    with pytest.raises(SystemDescriptionError, match=r"unknown block 'Nope'.*SlidingModeContour"):
        run(table, backend="direct", blocks={CONTOUR: "Nope"})
    with pytest.raises(SystemDescriptionError, match="the role Plant must be filled"):
        paper_system(blocks={PLANT: NO_BLOCK})


def test_no_contour_block_gives_the_estimates_of_the_disabled_one(table):
    # both runs apply no contour current, so the stage moves alike; the Eq. 24 errors the
    # metrics compute from the reference frame are those the disabled block records
    off = run(table, contour=False, backend="direct")
    none = run(table, backend="direct", blocks={CONTOUR: NO_BLOCK})
    np.testing.assert_array_equal(none.df["q.x"], off.df["q.x"])
    scale = np.abs(off.df["e_n"]).max()
    for e in ("e_n", "e_t"):
        np.testing.assert_allclose(none.df[e], off.df[e], rtol=0, atol=1e-12 * scale)
    assert none.attrs["blocks"][CONTOUR] is None
    assert off.attrs["blocks"][CONTOUR] == PAPER_BLOCKS[CONTOUR]


def _system(connections, open_=()):
    comps = (Component(CONTROLLER, PAPER_BLOCKS[CONTROLLER]), Component(PLANT, PAPER_BLOCKS[PLANT]))
    return System(comps, tuple(Connection(a, b) for a, b in connections), (CONTROLLER, PLANT),
                  tuple(open_))


def test_system_checks_its_connections_when_made():
    good = paper_system(blocks={CONTOUR: NO_BLOCK})
    conns = [(c.src, c.dst) for c in good.connections]
    assert _system(conns, good.open).order == (CONTROLLER, PLANT)
    with pytest.raises(SystemDescriptionError, match=r"Plant.q.z -> Controller.q.x: no such output"):
        _system([("Plant.q.z", "Controller.q.x"), *conns[1:]], good.open)
    with pytest.raises(SystemDescriptionError, match=r"Plant.v.x is in m/s, Controller.q.x in m"):
        _system([("Plant.v.x", d) if d == "Controller.q.x" else (s, d) for s, d in conns],
                good.open)
    with pytest.raises(SystemDescriptionError, match=r"Controller.q.x is connected twice"):
        _system([*conns, ("Plant.q.x", "Controller.q.x")], good.open)
    with pytest.raises(SystemDescriptionError, match=r"Controller.i_c.x, Controller.i_c.y are not "
                       r"connected"):
        _system(conns)
