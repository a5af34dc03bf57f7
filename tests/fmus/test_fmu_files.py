"""Damaged, missing and foreign FMU files: one-line refusals, never a traceback, never a
silent overwrite (issue 11).  The refusal contract is ``refused`` in tests/conftest.py."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest

from fmus import FMU_NAMES
from fmus.archive import FMUFileError, check_archive
from orchestration.run import build_paper_fmus

N = len(FMU_NAMES)

pytestmark = pytest.mark.integration


def damage(path: Path, how: str) -> str:
    """Damage ``path`` the way a user's disk or mail program would; what the error says."""
    data = path.read_bytes()
    if how == "empty":
        path.write_bytes(b"")
        return "empty"
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
        return "not a whole FMU"
    if how == "text":
        path.write_text("<html>404 Not Found</html>\n")
        return "not a whole FMU"
    # one byte flipped inside the largest member's compressed data: the zip directory
    # is intact, only the CRC-32 tells
    with zipfile.ZipFile(path) as zf:
        info = max(zf.infolist(), key=lambda i: i.compress_size)
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    flipped = bytearray(data)
    flipped[start + info.compress_size // 2] ^= 0xFF
    path.write_bytes(bytes(flipped))
    return "CRC-32"


HOW = ["empty", "truncated", "text", "byte-flipped"]


@pytest.mark.parametrize("how", HOW)
def test_check_archive_names_the_file_and_the_fault(fmu_dir, tmp_path, how):
    path = tmp_path / "XYStage.fmu"
    shutil.copy(fmu_dir / "XYStage.fmu", path)
    check_archive(path)  # the whole one passes
    said = damage(path, how)
    with pytest.raises(FMUFileError, match=said) as info:
        check_archive(path)
    assert str(path) in str(info.value)


@pytest.fixture
def damaged_set(fmu_dir, tmp_path, request):
    folder = tmp_path / "set"
    shutil.copytree(fmu_dir, folder)
    return folder, damage(folder / "XYStage.fmu", request.param)


@pytest.mark.parametrize("damaged_set", HOW, indirect=True)
@pytest.mark.parametrize("command", ["validate", "run"])
def test_every_reader_refuses_a_damaged_fmu_in_one_line(refused, damaged_set, command, tmp_path,
                                                        circle_reference_csv):
    folder, said = damaged_set
    if command == "validate":
        result = refused(["fmus", "validate", folder], code=1, names=[f"{N - 1} of {N} FMUs valid"])
        assert "FAIL XYStage.fmu" in result.stdout and said in result.stdout
        return

    csv = circle_reference_csv(0.01)
    out = tmp_path / "run.csv"
    refused(["run", "--reference", csv, "--fmu-dir", folder, "--out", out, "--quiet"], code=1,
            names=["XYStage.fmu", said], absent=[out, folder.parent / "run.partial.csv"])


def test_validate_requires_the_whole_set(refused, fmu_dir, tmp_path):
    folder = tmp_path / "three"
    shutil.copytree(fmu_dir, folder)
    (folder / "XYStage.fmu").unlink()
    result = refused(["fmus", "validate", folder], code=1,
                     names=[f"{N - 1} of {N} FMUs valid (1 of the set of {N} missing)"])
    assert "MISSING XYStage.fmu" in result.stdout


@pytest.mark.parametrize("case", ["missing folder", "missing FMU"])
def test_run_names_what_is_missing(refused, fmu_dir, tmp_path, case, circle_reference_csv):
    folder = tmp_path / "fmus"
    if case == "missing FMU":
        shutil.copytree(fmu_dir, folder)
        (folder / "AccelerationDOB.fmu").unlink()
    names = ["AccelerationDOB.fmu"] if case == "missing FMU" else [str(folder), "does not exist"]
    out = tmp_path / "run.csv"
    refused(["run", "--reference", circle_reference_csv(0.01), "--fmu-dir", folder, "--out", out,
             "--quiet"], code=1, names=names, absent=[out, tmp_path / "run.partial.csv"])


def test_build_never_replaces_a_different_fmu_silently(refused, fmu_dir, tmp_path):
    folder = tmp_path / "mine"
    shutil.copytree(fmu_dir, folder)
    # the same build again changes nothing and is allowed (builds are byte-for-byte reproducible)
    before = {n: (folder / f"{n}.fmu").read_bytes() for n in FMU_NAMES}
    build_paper_fmus(folder, overwrite=False)
    assert {n: (folder / f"{n}.fmu").read_bytes() for n in FMU_NAMES} == before
    mine = folder / "XYStage.fmu"
    mine.write_bytes(b"the user's own FMU")
    refused(["fmus", "build", "--out", folder], code=1, names=[str(mine), "--overwrite"])
    assert mine.read_bytes() == b"the user's own FMU"
    result = refused(["fmus", "build", "--out", folder, "--overwrite"], code=0, names=[])
    assert f"built {N} FMUs" in result.stdout and mine.read_bytes() == before["XYStage"]
    assert not [p for p in folder.iterdir() if p.suffix == ".tmp" or p.name.startswith(".")]


def test_build_refuses_a_reference_holding_nan(refused, tmp_path, circle_reference_csv, spoil):
    csv = circle_reference_csv(0.01)
    spoil(csv, 7, 2, "nan")
    out = tmp_path / "fmus"
    refused(["fmus", "build", "--out", out, "--reference", csv], code=1,
            names=[str(csv), "finite"], absent=[out])


def test_build_into_a_read_only_folder_is_one_line(refused, tmp_path, disk_fault):
    out = tmp_path / "fmus"
    disk_fault("read-only folder")
    refused(["fmus", "build", "--out", out], code=1,
            names=[f"cannot write the FMUs into {out}", "Permission denied"])
    assert not out.exists() or not list(out.iterdir())
