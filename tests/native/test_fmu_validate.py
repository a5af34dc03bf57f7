"""The native FMUs as tools see them: fmpy validate, fmutool -check, the project's own check
(start values held, token of the content), the same model description as the pythonfmu FMU
of the block, and `fmpy compile` rebuilding the binary from sources/ into an FMU that runs
the same, bit for bit."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus.native.build import identity_problem, native_blocks
from orchestration.engines.fmu_check import fmu_problems

pytestmark = pytest.mark.integration

#: What a native FMU's model description may say otherwise than the pythonfmu FMU's.
OWN_ROOT = ("guid", "instantiationToken", "generationTool", "version")
OWN_COSIM = ("needsExecutionTool", "canGetAndSetFMUstate", "canSerializeFMUstate",
             "canGetAndSetFMUState", "canSerializeFMUState")


def _root(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_fmutool_and_the_project_accept_every_native_fmu(version, native_dirs):
    fmutool = Path(sys.executable).with_name("fmutool")
    for name in native_blocks():
        fmu = native_dirs[version] / f"{name}.fmu"
        assert validate_fmu(str(fmu)) == [], name
        assert fmu_problems(fmu) == [], name
        done = subprocess.run([str(fmutool), "-input", str(fmu), "-check"], capture_output=True,
                              text=True, check=False)
        report = done.stdout + done.stderr
        assert f"seems to be compliant with FMI-{version}.0" in report, report
        assert f"No semantic error against the FMI-{version} standard" in report, report


@pytest.mark.parametrize("version", [2, 3])
def test_the_model_description_is_the_pythonfmu_fmus(version, native_dirs, fmu_dir, fmu3_dir):
    python_dir = fmu_dir if version == 2 else fmu3_dir
    for name in native_blocks():
        native, python = _root(native_dirs[version] / f"{name}.fmu"), _root(python_dir / f"{name}.fmu")
        assert {k: v for k, v in native.attrib.items() if k not in OWN_ROOT} == \
               {k: v for k, v in python.attrib.items() if k not in OWN_ROOT}
        for part in ("UnitDefinitions", "LogCategories", "DefaultExperiment", "ModelVariables",
                     "ModelStructure"):
            assert ET.tostring(native.find(part)) == ET.tostring(python.find(part)), (name, part)
        ours, theirs = native.find("CoSimulation"), python.find("CoSimulation")
        assert {k: v for k, v in ours.attrib.items() if k not in OWN_COSIM} == \
               {k: v for k, v in theirs.attrib.items() if k not in OWN_COSIM}
        assert ours.get("needsExecutionTool") == "false"
        assert native.get("guid" if version == 2 else "instantiationToken") != \
               python.get("guid" if version == 2 else "instantiationToken")


def test_an_edited_model_description_no_longer_has_its_token(native2_dir, tmp_path):
    fmu = tmp_path / "XYStage.fmu"
    with zipfile.ZipFile(native2_dir / "XYStage.fmu") as src, zipfile.ZipFile(fmu, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'start="0.3"', b'start="0.31"', 1)
            dst.writestr(info, data)
    assert identity_problem(native2_dir / "XYStage.fmu") is None
    assert "is not the one of its content" in identity_problem(fmu)


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake")
@pytest.mark.parametrize(("version", "name"), [(2, "XYStage"), (3, "TrajectoryReference"),
                                               (2, "RepetitiveControl"), (3, "RepetitiveControl")])
def test_fmpy_compile_rebuilds_the_binary_from_the_sources(version, name, native_dirs, tmp_path):
    original = native_dirs[version] / f"{name}.fmu"
    stripped = tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(original) as src, zipfile.ZipFile(stripped, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/"):
                dst.writestr(info, src.read(info))
    fmpy = Path(sys.executable).with_name("fmpy")
    done = subprocess.run([str(fmpy), "compile", str(stripped)], capture_output=True, text=True,
                          check=False)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    with zipfile.ZipFile(stripped) as zf:
        assert any(n.startswith("binaries/") and n.endswith(".so") for n in zf.namelist())
    md = read_model_description(str(original))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    t = np.arange(201) * 1e-4
    signal = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in inputs])
    signal["time"] = t
    for k, n in enumerate(inputs):  # a motion of a few um, a current of some 0.1 A
        signal[n] = (0.3 if n.startswith("i.") else 1e-5) * np.sin(2 * np.pi * (k + 1) * 20 * t)
    runs = [simulate_fmu(str(f), stop_time=0.02, output_interval=1e-4, step_size=1e-4,
                         input=signal if inputs else None) for f in (original, stripped)]
    assert len(runs[0]) > 100
    for field in runs[0].dtype.names:
        np.testing.assert_array_equal(runs[1][field], runs[0][field])


def _standard_functions(version: int) -> list[str]:
    """Every function the standard's header declares (fmpy's copy)."""
    import re

    from fmus.native.build import fmi_headers

    text = (fmi_headers() / f"fmi{version}Functions.h").read_text(encoding="utf-8")
    return re.findall(rf"FMI{version}_Export fmi{version}\w+TYPE\s+(fmi{version}\w+);", text)


@pytest.mark.parametrize("version", [2, 3])
def test_the_binaries_export_every_function_of_the_standard(version, native_dirs, tmp_path):
    from fmus.native.build import MINGW, PLATFORMS

    wanted = _standard_functions(version)
    assert len(wanted) > 40
    linux, windows = PLATFORMS[version]
    with zipfile.ZipFile(native_dirs[version] / "XYStage.fmu") as zf:
        zf.extractall(tmp_path)
        names = zf.namelist()
    nm = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries" / linux / "XYStage.so")],
                        capture_output=True, text=True, check=True).stdout
    assert [f for f in wanted if f not in nm.split()] == []
    if shutil.which(MINGW) is None:  # no cross compiler at the build: no Windows binary
        assert not any(n.startswith(f"binaries/{windows}/") for n in names)
        return
    dump = subprocess.run([MINGW.replace("gcc", "objdump"), "-p",
                           str(tmp_path / "binaries" / windows / "XYStage.dll")],
                          capture_output=True, text=True, check=True).stdout
    assert [f for f in wanted if f not in dump.split()] == []
    assert "DLL Name: KERNEL32.dll" in dump and "python" not in dump.lower()


@pytest.mark.parametrize("version", [2, 3])
def test_native_fmus_of_these_sources_are_current_for_a_sweep(version, native_dirs, tmp_path):
    from fmus.build import stale_fmus

    assert stale_fmus(native_dirs[version], fmi_version=version) == ()
    assert "XYStage" in stale_fmus(native_dirs[version], fmi_version=5 - version)  # other version
    other = tmp_path / "other"
    shutil.copytree(native_dirs[version], other)
    with zipfile.ZipFile(native_dirs[version] / "XYStage.fmu") as src, \
            zipfile.ZipFile(other / "XYStage.fmu", "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "sources/instance.c":  # a build from other sources
                data += b"\n/* edited */\n"
            dst.writestr(info, data)
    assert stale_fmus(other, fmi_version=version) == ("XYStage",)
