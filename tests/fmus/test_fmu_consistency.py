"""An FMU that disagrees with itself is named (issue 21, case 5): a start value changed in the
model description, a parameter deleted from it, a GUID replaced. ``fmus validate`` says so
and exits 1; ``run --fmu-dir`` refuses before it starts."""

from __future__ import annotations

import re
import shutil
import zipfile

import pytest

from fmus import FMU_NAMES
from orchestration.engines.fmu_check import fmu_problems

pytestmark = pytest.mark.integration


def edit_description(fmu, edit) -> None:
    """Rewrite ``modelDescription.xml`` inside ``fmu`` with ``edit(text) -> text``."""
    with zipfile.ZipFile(fmu) as zf:
        entries = {i.filename: zf.read(i) for i in zf.infolist()}
    text = entries["modelDescription.xml"].decode()
    changed = edit(text)
    assert changed != text, "the edit changed nothing"
    entries["modelDescription.xml"] = changed.encode()
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)


def start_of_mass(text: str) -> str:  # M.x from 0.3 kg to 0.9 kg
    return re.sub(r'(name="M.x"[^>]*>\s*<Real start=")0.3(")', r"\g<1>0.9\2", text)


def without_mass(text: str) -> str:  # the parameter M.x deleted
    return re.sub(r'\s*<ScalarVariable name="M.x".*?</ScalarVariable>', "", text, flags=re.S)


def other_guid(text: str) -> str:
    return re.sub(r'guid="\{[0-9a-f-]+\}"', 'guid="{12345678-1234-5678-1234-567812345678}"', text)


@pytest.fixture
def edited(fmu_dir, tmp_path):
    """``edit -> folder``: a copy of the FMUs with XYStage's description edited."""
    def make(edit):
        out = tmp_path / "fmus"
        shutil.copytree(fmu_dir, out)
        edit_description(out / "XYStage.fmu", edit)
        return out
    return make


def test_the_project_fmus_agree_with_themselves(fmu_dir):
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        assert fmu_problems(fmu) == [], fmu.name


@pytest.mark.parametrize(("edit", "said"), [
    (start_of_mass, ["declares start 0.9 for 'M.x'", "the slave holds 0.3"]),
    (without_mass, ["parameter 'M.x', which the XYStage slave needs, is not declared"]),
    (other_guid, ["guid {12345678-1234-5678-1234-567812345678} is not the one of its content"]),
])
def test_fmus_validate_names_the_mismatch(refused, edited, edit, said):
    folder = edited(edit)
    n = len(FMU_NAMES)  # one of the set disagrees with itself
    result = refused(["fmus", "validate", folder], code=1, names=[f"{n - 1} of {n} FMUs valid"])
    assert "FAIL XYStage.fmu" in result.stdout
    for text in said:
        assert text in result.stdout, result.stdout


@pytest.mark.parametrize(("edit", "said"), [
    (start_of_mass, "declares start 0.9 for 'M.x'"),
    (without_mass, "parameter 'M.x', which the XYStage slave needs"),
    (other_guid, "is not the one of its content"),
])
def test_a_run_on_fmus_that_disagree_with_themselves_is_refused(refused, edited, circle_reference_csv,
                                                                tmp_path, edit, said):
    folder = edited(edit)
    out = tmp_path / "r.csv"
    refused(["run", "--reference", circle_reference_csv(0.01), "--fmu-dir", folder, "--quiet",
             "--out", out], code=1, names=["XYStage.fmu", "disagrees with itself", said],
            absent=[out, tmp_path / "r.partial.csv"])


def test_an_ssp_whose_fmu_disagrees_with_itself_is_refused(refused, circle_reference_csv, tmp_path):
    ref = circle_reference_csv(0.01)
    ssp = tmp_path / "loop.ssp"
    refused(["export-ssp", "--reference", ref, "--out", ssp], code=0)
    with zipfile.ZipFile(ssp) as zf:
        entries = {i.filename: zf.read(i) for i in zf.infolist()}
    fmu = tmp_path / "XYStage.fmu"
    fmu.write_bytes(entries["resources/XYStage.fmu"])
    edit_description(fmu, start_of_mass)
    entries["resources/XYStage.fmu"] = fmu.read_bytes()
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    out = tmp_path / "r.csv"
    refused(["run", "--ssp", ssp, "--quiet", "--out", out], code=1,
            names=["ssd:Component 'Plant' (XYStage.fmu)", "declares start 0.9 for 'M.x'"],
            absent=[out])
