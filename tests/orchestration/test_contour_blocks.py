"""The contour blocks of issue 18 in the paper's loop: the task frame is the paper's
controller at Table 1's gains, every block runs as an FMU exactly as directly, the polar
block refuses a path that is not its circle."""

from __future__ import annotations

import numpy as np
import pytest

from components.roles import CONTOUR
from orchestration.engines.master import simulate
from orchestration.engines.prerun import RunError
from orchestration.experiments.controllers import CONTOURS, run_block
from orchestration.system import build_system
from trajectory.table import ReferenceTable

KINDS = [k for k in CONTOURS if k is not None]
#: paper_circle() is the 150 um circle about (-150 um, 0), from the origin
PARAMETERS = {"PolarContour": {"centre_x": -150e-6}}


@pytest.fixture(scope="module")
def circle_table() -> ReferenceTable:
    from trajectory.circle import paper_circle

    return paper_circle()


def contour_system(kind, table, parameters=None):
    """The paper's loop with block ``kind`` in the contour role, its own parameters set."""
    own = {f"{CONTOUR}.{k}": v for k, v in (parameters or {}).items()}
    return build_system(table, blocks={CONTOUR: kind}, parameters=own)


def _run(system, table, **kwargs):
    fed = table.shifted(1, 2)
    refs = {s: fed[s].to_numpy() for s in ("q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y",
                                           "a_ref.x", "a_ref.y")}
    raw = simulate(system, refs, n_steps=len(table), **kwargs)
    assert raw.complete, raw.error
    return raw


def test_task_frame_with_table1_gains_is_the_paper_controller(circle_table):
    # equal gains, Ki = 0, Kff = 0: J^T diag(Kp e + Kd e_v) J = the per-axis PD
    # -k (C e + e_v) of Eqs. 24-28 with k1 = k2 = 10, C11 = C22 = 700 (Kp = k C, Kd = k);
    # the friction-on loop gives the same path to round-off
    paper = _run(contour_system("SlidingModeContour", circle_table), circle_table)
    task = _run(contour_system("TaskFrameContour", circle_table), circle_table)
    for c in ("q_true.x", "q_true.y"):
        np.testing.assert_allclose(task.values[:, task.columns.index(c)],
                                   paper.values[:, paper.columns.index(c)], rtol=0, atol=1e-12)
    e_n = paper.values[:, paper.columns.index("e_n")]
    assert np.abs(e_n).max() > 0.5e-6  # friction makes a real error to compare


def test_polar_block_refuses_a_path_that_is_not_its_circle(circle_table):
    # accepted about its centre; refused about the default one (the origin, where the
    # trajectory pipeline centres a shape), naming the parameter to set
    m = run_block("PolarContour", circle_table, PARAMETERS["PolarContour"])
    assert 0 < m["mean_abs_e_contour_um"] < 5
    with pytest.raises(RunError, match=r"Contour\.centre_x"):
        run_block("PolarContour", circle_table)


@pytest.mark.integration
@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_every_block_as_an_fmu_is_the_direct_block_bit_for_bit(request, circle_table, kind,
                                                               fmi_version):
    from orchestration.run import fmu_backend

    fmus = request.getfixturevalue("fmu_dir" if fmi_version == 2 else "fmu3_dir")
    table = circle_table.__class__(circle_table.data.iloc[:1500].reset_index(drop=True),
                                   circle_table.metadata)
    system = contour_system(kind, table, PARAMETERS.get(kind))
    direct = _run(system, table)
    factory = fmu_backend(fmi_version)(fmus)
    fmu = _run(system, table, slave_factory=factory)
    factory.cleanup()
    assert fmu.columns == direct.columns
    assert "Contour" in fmu.guids
    np.testing.assert_array_equal(fmu.values, direct.values)
    i_c = direct.values[:, direct.columns.index("i_c.x")]
    assert np.abs(i_c).max() > 1e-4  # the block acts
