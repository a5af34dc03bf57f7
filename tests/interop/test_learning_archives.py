"""RepetitiveControl in an archive (issue 28: ``--learn`` wherever ``--contour`` goes): the
SSP and the container FMU carry the RC FMU with the table, its lap period from the table's
record, and run as the direct backend in the same (Jacobi) order, bit for bit: the SSP by
the project's master over its pythonfmu and native FMUs and by ecos, the container FMU by
fmpy; libcosim to its time representation's round-off (``test_interop_engines``)."""

from __future__ import annotations

import numpy as np
import pytest

from components.roles import REFERENCE
from orchestration.engines.container import export_container, run_container
from orchestration.experiments import EXPERIMENTS
from orchestration.interop.ssp_read import read_ssp
from orchestration.interop.ssp_run import run_ssp
from orchestration.interop.ssp_write import export_ssp
from orchestration.run import run
from orchestration.system import lap_period

pytestmark = pytest.mark.integration

BLOCKS = {REFERENCE: "RepetitiveControl"}


@pytest.fixture(scope="module")
def circle():
    return EXPERIMENTS[0].reference()  # the paper's circle, 5 laps: RC learns on laps 2 to 5


@pytest.fixture(scope="module")
def direct(circle):
    """The direct backend in the archives' order, the lap period given by hand."""
    return run(circle, blocks=BLOCKS, backend="direct", order="jacobi",
               parameters={"Reference.lap_period": lap_period(circle.metadata)})


@pytest.mark.parametrize("native", [False, True])
def test_an_ssp_with_repetitive_control_runs_as_the_direct_backend(circle, direct, native,
                                                                   tmp_path):
    path = export_ssp(circle, tmp_path / "rc.ssp", blocks=BLOCKS, native=native)
    contents = read_ssp(path)
    reference = contents.system.component(REFERENCE)
    assert reference.kind == "RepetitiveControl"
    assert reference.parameters["lap_period"] == lap_period(circle.metadata)
    assert reference.parameters["table"] == ""  # the FMU plays the table it carries
    assert "Plant.q.x" in {c.src for c in contents.system.connections}  # RC reads the encoder
    ran = run_ssp(path, engine="master", order="jacobi")
    assert ran.complete, ran.error
    # the direct run's columns but the feed's (an archive has none): RC's commanded
    # reference under its name, the table's own columns, e_contour against them
    assert list(ran.df.columns) == [c for c in direct.df.columns if not c.startswith("feed.")]
    assert ran.df.attrs["units"]["Reference.q_ref.x"] == "m"
    assert direct.df.attrs["units"]["feed.v_ref.x"] == "m/s"  # the feed's too, not "1"
    assert direct.df.attrs["units"]["Reference.a_ref.y"] == "m/s2"
    np.testing.assert_array_equal(ran.df.to_numpy(), direct.df[ran.df.columns].to_numpy())
    played = ran.df["Reference.q_ref.x"].to_numpy()
    assert np.abs(played - circle.data["q_ref.x"].to_numpy()).max() > 1e-7  # it learned
    if native:  # ecos over the same archive, its one parameter set by name: the same bits
        ecospy = pytest.importorskip("ecospy", reason="pip install ecospy (needs libtbb12)")
        from orchestration.interop.ssp import PARAMETER_SET

        names = ("Plant::q_true.x", "Plant::q_true.y", "Reference::q_ref.x")
        with ecospy.EcosSimulation(ssp_path=str(path), step_size=1e-4) as sim:
            sim.init(parameter_set=PARAMETER_SET)
            sim.step(3000)  # lap 5 of the paper circle, learned on laps 1 to 4
            got = [sim.get_real(n) for n in names]
        # after 3000 steps: the plant's state at t_3000 (row 3000: a continuous block's
        # row k is its value at t_k), the player's output computed at t_2999 and held (row
        # 2999: a sampled block's row k is what it computed at t_k; master.record)
        assert got == [ran.df["q_true.x"].iloc[3000], ran.df["q_true.y"].iloc[3000],
                       ran.df["Reference.q_ref.x"].iloc[2999]]
    else:
        pytest.importorskip("libcosimpy")
        lc = run_ssp(path, engine="libcosim")
        scale = np.maximum(np.abs(ran.df.to_numpy()).max(axis=0), 1e-300)
        assert (np.abs(lc.df.to_numpy() - ran.df.to_numpy()).max(axis=0) / scale).max() < 1e-9


def test_a_container_fmu_with_repetitive_control_runs_as_the_direct_backend(circle, direct,
                                                                            tmp_path):
    box = run_container(export_container(circle, tmp_path / "rc.fmu", blocks=BLOCKS))
    assert box.complete, box.error
    assert list(box.df.columns) == [c for c in direct.df.columns if not c.startswith("feed.")]
    np.testing.assert_array_equal(box.df.to_numpy(), direct.df[box.df.columns].to_numpy())
