"""The block chosen for a role travels in the SSP and the container FMU (issue 17, item 1)."""

from __future__ import annotations

import numpy as np
import pytest

from components.catalogue import for_role
from components.roles import CONTOUR
from orchestration.engines.container import export_container, read_container
from orchestration.interop.ssp_run import run_ssp
from orchestration.interop.ssp_write import export_ssp
from orchestration.run import run
from orchestration.system import NO_BLOCK, PAPER_BLOCKS
from trajectory.circle import paper_circle

pytestmark = pytest.mark.integration

#: A block other than the paper's, and the empty role.
CHOICES = [next(b for b in for_role(CONTOUR) if b != PAPER_BLOCKS[CONTOUR]), NO_BLOCK]


@pytest.fixture(scope="module")
def table():
    return paper_circle()


@pytest.mark.parametrize("block", CHOICES)
def test_the_ssp_holds_the_block_and_runs_as_the_direct_backend(table, tmp_path, block):
    ssp = export_ssp(table, tmp_path / "loop.ssp", blocks={CONTOUR: block})
    res = run_ssp(ssp, engine="master")
    want = run(table, backend="direct", blocks={CONTOUR: block}, reference_source="player")
    assert res.complete and res.attrs["blocks"][CONTOUR] == want.attrs["blocks"][CONTOUR]
    assert want.attrs["blocks"][CONTOUR] == (None if block == NO_BLOCK else block)
    for col in ("q_true.x", "q_true.y", "e_n", "e_t"):
        np.testing.assert_array_equal(res.df[col], want.df[col], err_msg=col)


@pytest.mark.parametrize("block", CHOICES)
def test_the_container_holds_the_block(table, tmp_path, block):
    system, *_ = read_container(export_container(table, tmp_path / "loop.fmu",
                                                 blocks={CONTOUR: block}))
    assert system.blocks[CONTOUR] == (None if block == NO_BLOCK else block)
    assert (system.open != ()) == (block == NO_BLOCK)  # i_c open without a contour block
