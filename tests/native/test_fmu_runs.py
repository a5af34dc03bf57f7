"""Runs of the paper loop on native FMUs by three hosts, bit for bit against the pythonfmu FMUs
and the direct backend: fmpy (the project's master, `run(..., fmu_dir=...)` with the native
player in the loop, FMI 2.0 and 3.0, every contour block; the native repetitive controller in
the Reference role), libcosim (an SSP of native FMUs,
`export_ssp(native=True)`) and ecos (ecospy over the same SSP)."""

from __future__ import annotations

import numpy as np
import pytest

from components.catalogue import for_role
from components.roles import CONTOUR, REFERENCE
from fmus.native.build import native_blocks
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.repetitive import lap_period
from orchestration.run import run
from trajectory.circle import paper_circle

pytestmark = pytest.mark.integration

#: The paper circle's centre (it starts at the origin and turns counter-clockwise about it).
POLAR = {"Contour.centre_x": -150e-6, "Contour.centre_y": 0.0}


@pytest.fixture(scope="module")
def circle():
    return paper_circle()


def _same(a, b) -> None:
    assert list(a.df.columns) == list(b.df.columns)
    np.testing.assert_array_equal(a.df.to_numpy(), b.df.to_numpy())


@pytest.mark.parametrize("block", [b for b in for_role(CONTOUR) if b in native_blocks()])
def test_native_fmus_run_as_the_direct_backend_bit_for_bit(block, circle, native_dirs):
    parameters = POLAR if block == "PolarContour" else None
    direct = run(circle, blocks={CONTOUR: block}, backend="direct", parameters=parameters)
    for version, backend in ((2, "fmi"), (3, "fmi3")):
        native = run(circle, blocks={CONTOUR: block}, backend=backend, fmu_dir=native_dirs[version],
                     reference_source="player", parameters=parameters)
        _same(native, direct)


def test_native_repetitive_control_runs_as_the_direct_backend_bit_for_bit(native_dirs, tmp_path):
    table = EXPERIMENTS[0].reference()  # the paper's circle, 5 laps: RC learns on laps 2 to 5
    parameters = {"Reference.table": str(table.to_csv(tmp_path / "circle.csv")),
                  "Reference.lap_period": lap_period(table)}
    blocks = {REFERENCE: "RepetitiveControl"}
    direct = run(table, blocks=blocks, backend="direct", parameters=parameters)
    for version, backend in ((2, "fmi"), (3, "fmi3")):
        native = run(table, blocks=blocks, backend=backend, fmu_dir=native_dirs[version],
                     parameters=parameters)
        assert native.complete
        _same(native, direct)
        # its table left empty: the engine writes the run's table once for the FMU to read
        own = run(table, blocks=blocks, backend=backend, fmu_dir=native_dirs[version],
                  parameters={"Reference.lap_period": parameters["Reference.lap_period"]})
        _same(own, direct)
    played = direct.df["Reference.q_ref.x"].to_numpy()
    assert np.abs(played - table.data["q_ref.x"].to_numpy()).max() > 1e-7  # it learned


def test_native_fmus_run_as_the_pythonfmu_fmus_bit_for_bit(circle, native_dirs, fmu_dir, fmu3_dir):
    for backend, native_dir, python_dir in (("fmi", native_dirs[2], fmu_dir),
                                            ("fmi3", native_dirs[3], fmu3_dir)):
        runs = [run(circle, backend=backend, fmu_dir=d, reference_source="player")
                for d in (native_dir, python_dir)]
        _same(*runs)
        assert runs[0].df["q_true.x"].abs().max() > 1e-4  # the stage went round the circle


@pytest.fixture(scope="module")
def ssps(circle, tmp_path_factory):
    from orchestration.interop.ssp_write import export_ssp

    out = tmp_path_factory.mktemp("ssp")
    return {"native": export_ssp(circle, out / "native.ssp", native=True),
            "python": export_ssp(circle, out / "python.ssp")}


def test_libcosim_runs_an_ssp_of_native_fmus_as_the_pythonfmu_one(ssps):
    pytest.importorskip("libcosimpy")
    from orchestration.interop.ssp_run import run_ssp

    native, python = (run_ssp(ssps[k], engine="libcosim") for k in ("native", "python"))
    _same(native, python)
    assert native.df["q_true.x"].abs().max() > 1e-4


def test_ecos_runs_an_ssp_of_native_fmus_as_the_pythonfmu_one(circle, tmp_path):
    """ecos applies a parameter set by name: the SSP's one set, ``parameters`` (without it
    every FMU keeps its start values, here a mass of 0.3 kg instead of the archive's
    0.36). Both SSPs then give the project's master's Jacobi run of the archive, to the bit."""
    ecospy = pytest.importorskip("ecospy", reason="pip install ecospy (needs Debian's libtbb12)")
    from orchestration.interop.ssp import PARAMETER_SET
    from orchestration.interop.ssp_run import run_ssp
    from orchestration.interop.ssp_write import export_ssp

    ssps = {kind: export_ssp(circle, tmp_path / f"{kind}.ssp", native=kind == "native",
                             parameters={"Plant.M.x": 0.36}) for kind in ("native", "python")}

    names = ("q_true.x", "q_true.y", "v_true.x", "i_applied.y")
    master = run_ssp(ssps["python"], engine="master", order="jacobi").df
    values = {}
    for kind, path in ssps.items():
        with ecospy.EcosSimulation(ssp_path=str(path), step_size=1e-4) as sim:
            sim.init(parameter_set=PARAMETER_SET)
            sim.step(400)
            values[kind] = [sim.get_real(f"Plant::{n}") for n in names]
    assert values["native"] == values["python"] == [float(master[n].iloc[400]) for n in names]
    assert abs(values["native"][0]) > 1e-6  # the stage moved


def test_a_container_fmu_of_native_fmus_runs_as_the_pythonfmu_one(circle, tmp_path):
    from fmpy import simulate_fmu

    from orchestration.engines.container import export_container

    runs = [simulate_fmu(str(export_container(circle, tmp_path / f"{kind}.fmu", native=kind == "n")),
                         stop_time=0.02, output_interval=1e-4, step_size=1e-4) for kind in "np"]
    assert runs[0].dtype.names == runs[1].dtype.names
    for name in runs[0].dtype.names:
        np.testing.assert_array_equal(runs[0][name], runs[1][name])
    assert abs(runs[0]["Plant.q_true.x"][-1]) > 1e-5  # the stage moved
