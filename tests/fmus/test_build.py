"""The build: four valid, complete, reproducible FMUs; the CLI; docs/fmus.md is current."""

from __future__ import annotations

import ast
import hashlib
import sys
import zipfile
from pathlib import Path

import pytest
from click.testing import CliRunner
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from components.catalogue import CATALOGUE, UnknownBlockError, spec, variables
from fmus import FMU_NAMES
from fmus.build import BuildError, build_fmus, stale_fmus
from fmus.description import unit_exponents
from fmus.portdoc import generated_section, port_tables
from fmus.vendor import slave_script
from orchestration.cli import main

pytestmark = pytest.mark.integration
DOCS = Path(__file__).resolve().parents[2] / "docs" / "fmus.md"


def test_every_fmu_of_the_catalogue_validates_clean(fmu_dir: Path) -> None:
    assert sorted(p.stem for p in fmu_dir.glob("*.fmu")) == sorted(FMU_NAMES)
    for name in FMU_NAMES:
        assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == [], name


def test_model_descriptions_are_complete(fmu_dir: Path) -> None:
    for name in FMU_NAMES:
        md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        defined = {u.name for u in md.unitDefinitions}
        for v in md.modelVariables:
            assert v.description, f"{name}.{v.name} has no description"
            if v.type == "Real":
                assert v.unit in defined, f"{name}.{v.name} has no defined unit"
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert [u.variable for u in md.outputs] == outputs
        assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
        assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}
        assert md.generationDateAndTime is None
        fixed = CATALOGUE[name].fixed_step
        assert md.coSimulation.canHandleVariableCommunicationStepSize is (not fixed)
        if fixed:
            assert "sample_period" in {v.name for v in md.modelVariables}
            assert "Sampled controller" in md.description and "holds" in md.description


def test_table_1_start_values(fmu_dir: Path) -> None:
    md = read_model_description(str(fmu_dir / "AccelerationDOB.fmu"))
    dob = {v.name: v.start for v in md.modelVariables}
    assert dob["Mn.x"] == "0.3" and dob["Mn.y"] == "0.9" and dob["Ktn.x"] == "4.3"
    assert dob["Kp.x"] == "600" and dob["Kv.y"] == "500" and dob["g"] == "1000"
    assert dob["sample_period"] == "0.0001"
    md = read_model_description(str(fmu_dir / "SlidingModeContour.fmu"))
    smc = {v.name: v.start for v in md.modelVariables}
    assert [smc[n] for n in ("C11", "C22", "k1", "k2", "enabled")] == ["700", "700", "10", "10", "true"]


def test_unit_exponents() -> None:
    assert unit_exponents("N.s/m") == {"kg": 1, "s": -1}
    assert unit_exponents("m/s2") == unit_exponents("m/s^2") == {"m": 1, "s": -2}
    assert unit_exponents("1") == {}
    assert unit_exponents("1/s") == {"s": -1}


def _rest_table(folder: Path) -> Path:
    """A table at rest (800 samples of 0.1 ms, every signal 0), hand-written."""
    rows = ["t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y"]
    rows += [f"{k * 1e-4!r},0,0,0,0,0,0,0" for k in range(800)]
    path = folder / "rest.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("name", FMU_NAMES)
def test_simulate_fmu_alone_with_defaults(fmu_dir: Path, name: str, tmp_path: Path) -> None:
    # the repetitive controller has no default table nor lap period (it refuses to guess a
    # period): it is given both, a table at rest with a lap of 100.5 samples
    start = ({"table": str(_rest_table(tmp_path)), "lap_period": 100.5e-4}
             if name == "RepetitiveControl" else {})
    result = simulate_fmu(str(fmu_dir / f"{name}.fmu"), start_values=start)
    assert len(result) > 100
    assert all(abs(float(result[n][-1])) < 1.0 for n in result.dtype.names[1:])


def test_build_is_reproducible_through_the_cli(fmu_dir: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["fmus", "build", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert f"built {len(FMU_NAMES)} FMUs" in result.output
    for name in FMU_NAMES:
        digest = [hashlib.sha256((d / f"{name}.fmu").read_bytes()).hexdigest() for d in (fmu_dir, tmp_path)]
        assert digest[0] == digest[1], f"{name}.fmu differs between two builds"


def test_reference_table_goes_into_resources(tmp_path: Path) -> None:
    table = tmp_path / "ref.csv"
    rows = ["# written by hand", "t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y"]
    rows += [f"{k * 2e-4!r},0,{k * 1e-6!r},0,0.005,0,0,0" for k in range(50)]
    table.write_text("\n".join(rows) + "\n")
    built = build_fmus(tmp_path / "out", reference=table)
    with zipfile.ZipFile(built["TrajectoryReference"]) as zf:
        assert zf.read("resources/reference.csv") == table.read_bytes()
    md = read_model_description(str(built["TrajectoryReference"]))
    # 50 samples of 2e-4 s are 50 steps: the run lasts 0.01 s, the last sample held one step
    assert md.defaultExperiment.stopTime == repr(0.01)
    assert md.defaultExperiment.stepSize == repr(2e-4)


def test_a_table_in_memory_goes_into_resources_as_its_csv(tmp_path: Path) -> None:
    import numpy as np
    import pandas as pd

    from trajectory.table import COLUMNS, ReferenceTable

    k = np.arange(40)
    data = pd.DataFrame({"t": k * 1e-4, "s": k * 1e-6, "q_ref.x": k * 1e-6, "q_ref.y": 0.0,
                         "v_ref.x": 0.01, "v_ref.y": 0.0, "a_ref.x": 0.0, "a_ref.y": 0.0})
    table = ReferenceTable(data[list(COLUMNS)])
    built = build_fmus(tmp_path / "out", reference=table, names=["TrajectoryReference"])
    # the bytes ReferenceTable.to_csv writes, with no file of the caller's between
    with zipfile.ZipFile(built["TrajectoryReference"]) as zf:
        carried = zf.read("resources/reference.csv")
    assert carried == table.to_csv(tmp_path / "written.csv").read_bytes()
    md = read_model_description(str(built["TrajectoryReference"]))
    # 40 samples of 1e-4 s: 40 steps, 0.004 s
    assert md.defaultExperiment.stopTime == repr(0.004)
    assert md.defaultExperiment.stepSize == repr(1e-4)


def test_only_what_changed_is_rebuilt(fmu_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    # every FMU but the contour controller (damaged) and the player (missing) is current
    current = [n for n in FMU_NAMES if n not in ("SlidingModeContour", "TrajectoryReference")]
    for name in current:
        (out / f"{name}.fmu").write_bytes((fmu_dir / f"{name}.fmu").read_bytes())
    (out / "SlidingModeContour.fmu").write_bytes(b"not a zip")
    assert stale_fmus(out) == ("SlidingModeContour", "TrajectoryReference")
    table = tmp_path / "ref.csv"
    table.write_text("t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y\n0,0,0,0,0,0,0,0\n"
                     "0.0001,0,0,0,0,0,0,0\n")
    built = build_fmus(out, table, names=stale_fmus(out))
    assert sorted(built) == ["SlidingModeContour", "TrajectoryReference"]
    assert stale_fmus(out) == stale_fmus(out, table) == ()
    other = tmp_path / "other.csv"
    other.write_text(table.read_text().replace("0.0001,0,0", "0.0001,0,1e-06"))
    assert stale_fmus(out, other) == ("TrajectoryReference",)
    with pytest.raises(BuildError, match="TrajectoryReference carries a reference table"):
        build_fmus(out, names=["TrajectoryReference"])
    with pytest.raises(BuildError, match="no FMU called"):
        build_fmus(out, table, names=["Stage"])


def test_cli_validate_passes_and_fails(fmu_dir: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    ok = runner.invoke(main, ["fmus", "validate", str(fmu_dir)])
    assert ok.exit_code == 0, ok.output
    assert f"{len(FMU_NAMES)} of {len(FMU_NAMES)} FMUs valid" in ok.output
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(fmu_dir / "XYStage.fmu") as src, zipfile.ZipFile(broken, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'<Unknown index="3" dependencies="" />', b"")
            dst.writestr(info, data)
    bad = runner.invoke(main, ["fmus", "validate", str(tmp_path)])
    assert bad.exit_code == 1
    assert "FAIL Broken.fmu" in bad.output
    empty = runner.invoke(main, ["fmus", "validate", str(tmp_path / "none")])
    assert empty.exit_code == 1


def test_docs_port_tables_are_current() -> None:
    assert generated_section(DOCS.read_text(encoding="utf-8")) == port_tables(), (
        "docs/fmus.md is out of date: run `contouring fmus ports --write docs/fmus.md`"
    )
    printed = CliRunner().invoke(main, ["fmus", "ports"])
    assert printed.exit_code == 0
    assert printed.output == port_tables()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_the_model_descriptions_are_the_catalogue(fmu_dir: Path, name: str) -> None:
    """What the docs print from the catalogue is what the built FMU declares."""
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    block = spec(name)
    assert md.modelName == name and md.description == block.description
    built = [(v.name, v.causality, v.type, v.unit or "", v.start or "", v.description)
             for v in md.modelVariables]
    assert built == [(v.name, v.causality, v.type, v.unit, v.start_text, v.description)
                     for v in variables(block)]
    inputs = {v.variability for v in md.modelVariables if v.causality == "input"}
    outputs = {v.variability for v in md.modelVariables if v.causality == "output"}
    assert inputs <= {"continuous"}
    assert outputs == {"discrete" if block.sampled else "continuous"}
    if block.resource is None:
        assert (md.defaultExperiment.stepSize, md.defaultExperiment.stopTime) == ("0.0001", "0.1")


def test_each_slave_script_is_one_class_named_after_its_entry() -> None:
    for name in FMU_NAMES:
        tree = ast.parse(slave_script(name))
        classes = [n for n in tree.body if isinstance(n, ast.ClassDef)]
        assert [(c.name, [b.id for b in c.bases]) for c in classes] == [(name, ["CatalogueSlave"])]
    with pytest.raises(UnknownBlockError, match="XYStage"):
        slave_script("Stage")


def test_pythonfmu_floor_takes_the_deepest_subclass(tmp_path: Path) -> None:
    """pythonfmu >= 0.7 picks the Fmi2Slave subclass with the longest MRO, not the first.

    The slave scripts import CatalogueSlave beside the named class; the builder must
    take the named one (the FMU runtime applies the same rule, see the FMU tests).
    """
    from pythonfmu.builder import get_model_class

    script = tmp_path / "deepest_probe.py"
    script.write_text("from pythonfmu import Fmi2Slave\n\n\nclass Base(Fmi2Slave):\n"
                      "    def do_step(self, t, h):\n        return True\n\n\n"
                      "class Deepest(Base):\n    pass\n")
    sys.path.insert(0, str(tmp_path))
    try:
        assert get_model_class(script).__name__ == "Deepest"
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("deepest_probe", None)
