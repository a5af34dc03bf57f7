"""The FMI 3.0 FMUs: valid, the catalogue's variables as the FMI 2.0 FMUs declare them, run by
the master through fmpy.fmi3.FMU3Slave with the same bits as the FMI 2.0 and direct backends."""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from components.catalogue import spec, variables
from fmus import FMU_NAMES
from fmus.build import BuildError, build_fmus, source_tag, stale_fmus
from fmus.portdoc import FMI3_TIME, FMI3_TYPES
from fmus.vendor import slave_script
from orchestration.cli import main
from orchestration.engines.fmu3_slave import fmu3_factory
from orchestration.engines.slaves import SlaveError
from orchestration.run import RunError, run
from trajectory.circle import paper_circle

pytestmark = pytest.mark.integration


def test_every_fmi3_fmu_validates_clean(fmu3_dir: Path) -> None:
    assert sorted(p.stem for p in fmu3_dir.glob("*.fmu")) == sorted(FMU_NAMES)
    for name in FMU_NAMES:
        path = str(fmu3_dir / f"{name}.fmu")
        assert validate_fmu(path) == [], name
        assert read_model_description(path).fmiVersion == "3.0"
    ok = CliRunner().invoke(main, ["fmus", "validate", str(fmu3_dir)])
    assert ok.exit_code == 0, ok.output
    n = len(FMU_NAMES)
    assert "ok   XYStage.fmu (FMI 3.0)" in ok.output and f"{n} of {n} FMUs valid" in ok.output


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmi3_variables_are_the_catalogue_and_the_fmi2_ones(fmu_dir: Path, fmu3_dir: Path, name: str) -> None:
    md2 = read_model_description(str(fmu_dir / f"{name}.fmu"))
    md3 = read_model_description(str(fmu3_dir / f"{name}.fmu"))
    block = spec(name)
    *declared, time = md3.modelVariables
    assert (time.name, time.causality, time.variability, time.unit) == (FMI3_TIME, "independent",
                                                                        "continuous", "s")
    assert [(v.name, v.causality, v.type, v.unit or "", v.start or "", v.description) for v in declared] == [
        (v.name, v.causality, FMI3_TYPES[v.type], v.unit, v.start_text, v.description)
        for v in variables(block)]
    # the same value references, variabilities and units as the FMI 2.0 FMU
    assert [(v.name, v.valueReference, v.variability, v.unit) for v in declared] == [
        (v.name, v.valueReference, v.variability, v.unit) for v in md2.modelVariables]
    units2 = {(u.name, str(u.baseUnit)) for u in md2.unitDefinitions}
    units3 = {(u.name, str(u.baseUnit)) for u in md3.unitDefinitions}
    assert units2 <= units3 and {n for n, _ in units3 - units2} <= {"s"}  # "s": time's unit
    outputs = [v for v in declared if v.causality == "output"]
    assert [u.variable for u in md3.outputs] == outputs
    assert all(u.dependencies == [] for u in md3.outputs)  # no direct feedthrough
    assert {u.variable.name for u in md3.initialUnknowns} == {v.name for v in outputs}
    assert md3.coSimulation.canHandleVariableCommunicationStepSize is (not block.fixed_step)
    assert md3.description == block.description.replace("fmi2Discard", "fmi3Discard")
    assert md3.generationDateAndTime is None
    assert md3.defaultExperiment.stepSize == md2.defaultExperiment.stepSize
    assert md3.defaultExperiment.stopTime == md2.defaultExperiment.stopTime


def test_fmi3_build_through_the_cli_is_reproducible(fmu3_dir: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["fmus", "build", "--fmi-version", "3", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert f"built {len(FMU_NAMES)} FMUs (FMI 3.0)" in result.output
    for name in FMU_NAMES:
        digest = [hashlib.sha256((d / f"{name}.fmu").read_bytes()).hexdigest() for d in (fmu3_dir, tmp_path)]
        assert digest[0] == digest[1], f"{name}.fmu differs between two builds"
    bad = CliRunner().invoke(main, ["fmus", "build", "--fmi-version", "4", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "'4' is not one of '2', '3'" in bad.output
    with pytest.raises(BuildError, match=r"fmi_version must be one of \[2, 3\], got 4"):
        build_fmus(tmp_path, fmi_version=4)


def test_each_fmi3_slave_script_names_fmi3slave(fmu_dir: Path, fmu3_dir: Path) -> None:
    for name in FMU_NAMES:
        tree = ast.parse(slave_script(name, 3))
        classes = [n for n in tree.body if isinstance(n, ast.ClassDef)]
        bases = [(c.name, [b.id for b in c.bases]) for c in classes]
        assert bases == [(name, ["CatalogueSlave", "Fmi3Slave"])]
    assert source_tag(fmi_version=2) != source_tag(fmi_version=3)
    # an FMI 2.0 FMU is stale for an FMI 3.0 build of the same sources, and the reverse
    assert stale_fmus(fmu3_dir, fmi_version=3) == () == stale_fmus(fmu_dir)
    assert stale_fmus(fmu_dir, fmi_version=3) == FMU_NAMES == stale_fmus(fmu3_dir)


@pytest.fixture(scope="module")
def circle():
    return paper_circle()


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_fmi3_backend_is_bit_for_bit_the_fmi2_and_direct_backends(fmu_dir, fmu3_dir, circle, order):
    results = {backend: run(circle, backend=backend, order=order, fmu_dir=directory)
               for backend, directory in (("fmi3", fmu3_dir), ("fmi", fmu_dir), ("direct", None))}
    assert all(r.complete for r in results.values())
    fmi3 = results["fmi3"].df.to_numpy()
    assert len(fmi3) == len(circle)
    # the same Python code on the same doubles in all three: identical bits, not just close
    np.testing.assert_array_equal(fmi3, results["fmi"].df.to_numpy())
    np.testing.assert_array_equal(fmi3, results["direct"].df.to_numpy())
    assert results["fmi3"].attrs["backend"] == "fmi3"
    assert set(results["fmi3"].attrs["fmu_guids"]) == {"Contour", "Controller", "Plant"}


def test_fmi3_player_gives_the_master_feed(fmu3_dir, circle):
    fed = run(circle, backend="fmi3", fmu_dir=fmu3_dir)
    played = run(circle, backend="fmi3", fmu_dir=fmu3_dir, reference_source="player")
    cols = [c for c in fed.df.columns if c in played.df.columns]
    np.testing.assert_array_equal(played.df[cols].to_numpy(), fed.df[cols].to_numpy())


def test_contouring_run_fmi_version_3(fmu_dir, fmu3_dir, circle, tmp_path):
    reference = circle.to_csv(tmp_path / "circle.csv")
    runner = CliRunner()
    out = runner.invoke(main, ["run", "--reference", str(reference), "--fmi-version", "3",
                               "--fmu-dir", str(fmu3_dir), "--order", "jacobi", "--quiet"])
    assert out.exit_code == 0, out.output
    assert f"{len(circle)} steps" in out.output and "backend fmi3, jacobi" in out.output
    refused = runner.invoke(main, ["run", "--reference", str(reference), "--fmi-version", "3",
                                   "--backend", "direct"])
    assert refused.exit_code == 2 and "--fmi-version 3 needs --backend fmi" in refused.output
    with_ssp = runner.invoke(main, ["run", "--ssp", str(reference), "--fmi-version", "3"])
    assert with_ssp.exit_code == 2 and "--fmi-version cannot be combined with --ssp" in with_ssp.output
    wrong = runner.invoke(main, ["run", "--reference", str(reference), "--fmi-version", "3",
                                 "--fmu-dir", str(fmu_dir), "--quiet"])
    assert wrong.exit_code != 0
    assert "is an FMI 2.0 FMU; this backend runs FMI 3.0 FMUs" in wrong.output


def test_fmi3_factory_refuses_a_missing_directory_and_fmi2_fmus(fmu_dir, tmp_path):
    with pytest.raises(SlaveError, match=r"does not exist; build the FMI 3.0 FMUs with "
                                         r"`contouring fmus build --fmi-version 3`"):
        fmu3_factory(tmp_path / "none")
    with pytest.raises(SlaveError, match=r"XYStage.fmu' is an FMI 2.0 FMU"):
        fmu3_factory(fmu_dir)("Plant", "XYStage")
    with pytest.raises(RunError, match="backend must be one of"):
        run(paper_circle(), backend="fmi4")


def test_the_paper_table_is_identical_through_both_versions(fmu_dir, fmu3_dir, tmp_path):
    from orchestration.experiments import run_paper

    tables = [run_paper(tmp_path / backend, backend=backend, fmu_dir=directory,
                        reference_overrides={"laps": 1})
              for backend, directory in (("fmi", fmu_dir), ("fmi3", fmu3_dir))]
    assert tables[0]["complete"].all()
    numbers = [c for c in tables[0].columns if tables[0][c].dtype.kind == "f"]
    assert numbers and tables[0][numbers].equals(tables[1][numbers])  # every bit of every number


def test_fmi3_time_variable_reads_the_end_of_the_last_step(fmu3_dir, tmp_path):
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    unzipdir = extract(str(fmu3_dir / "XYStage.fmu"), unzipdir=str(tmp_path / "x"))
    md = read_model_description(unzipdir)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="XYStage", instanceName="t")
    fmu.instantiate(logMessage=lambda *args: None)
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        assert fmu.getFloat64([vr[FMI3_TIME]]) == [0.0]
        h = 1e-4
        for k in range(3):
            fmu.setFloat64([vr["i.x"], vr["i.y"]], [0.1, -0.1])
            fmu.doStep(k * h, h)
        assert fmu.getFloat64([vr[FMI3_TIME]]) == [2 * h + h]
        fmu.terminate()
    finally:
        fmu.freeInstance()
