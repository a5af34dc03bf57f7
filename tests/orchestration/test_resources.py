"""Resources and places (issue 21, case 7): the FMU cache lives in the user's cache folder,
messages name the user's path, `fmus build` writes all or nothing, a costly parameter or
more workers than CPUs are noted, warnings are one line each."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest

import fmus
from fmus import FMU_NAMES
from fmus import build as build_module

SWEEP = '''[sweep]
name = "s"
backend = "direct"
controllers = ["acceleration"]
[[base]]
reference = "{ref}"
[parameters]
"Plant.M.x" = 1e30
'''


@pytest.fixture
def ref_csv(circle_reference_csv):
    return circle_reference_csv(0.01)


def test_the_fmu_cache_follows_the_xdg_rule(monkeypatch, tmp_path):
    monkeypatch.delenv(fmus.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert fmus.cache_dir(2) == tmp_path / "xdg" / "contouring-fmus" / "fmus"
    assert fmus.cache_dir(3) == tmp_path / "xdg" / "contouring-fmus" / "fmus3"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert fmus.cache_dir(2) == tmp_path / "home" / ".cache" / "contouring-fmus" / "fmus"
    monkeypatch.setenv(fmus.CACHE_ENV, str(tmp_path / "mine"))
    assert fmus.cache_dir(2) == tmp_path / "mine" / "fmus"


@pytest.mark.integration
def test_a_run_creates_nothing_in_the_current_folder(refused, ref_csv, tmp_path, monkeypatch):
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    refused(["run", "--reference", ref_csv, "--quiet"], code=0)  # the FMU backend, default FMUs
    assert list(here.iterdir()) == []  # no ./build/fmus
    from orchestration.run import DEFAULT_FMU_DIR

    assert fmus.cache_dir(2) == DEFAULT_FMU_DIR and (DEFAULT_FMU_DIR / "XYStage.fmu").is_file()


@pytest.mark.integration
@pytest.mark.parametrize("command", ["export-ssp", "container", "paper", "sweep"])
def test_a_read_only_folder_is_named_never_a_temporary_file(refused, ref_csv, tmp_path, monkeypatch,
                                                            command):
    import tempfile

    ro = tmp_path / "ro"
    ro.mkdir()
    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):  # that folder only is read-only (tests may run as root)
        if dir is not None and Path(dir) == ro:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES),
                                  str(Path(dir) / ".L.fmu.u9gc16da.tmp"))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    spec = tmp_path / "s.toml"
    spec.write_text(SWEEP.format(ref=ref_csv).replace('"Plant.M.x" = 1e30', ""))
    args = {"export-ssp": ["export-ssp", "--reference", ref_csv, "--out", ro / "L.ssp"],
            "container": ["fmus", "container", "--reference", ref_csv, "--out", ro / "L.fmu"],
            "paper": ["paper", "--backend", "direct", "--quiet", "--out", ro],
            "sweep": ["sweep", spec, "--out", ro, "--workers", "1", "--quiet"]}[command]
    result = refused(args, code=1, names=[str(ro), "Permission denied"])
    assert ".tmp" not in result.stderr and "Errno" not in result.stderr, result.stderr
    assert list(ro.iterdir()) == []


@pytest.mark.integration
def test_fmus_build_on_a_full_disk_writes_all_or_nothing(refused, tmp_path, monkeypatch):
    out = tmp_path / "fmus"
    out.mkdir()
    (out / "XYStage.fmu").write_bytes(b"an older FMU of the user")
    real, calls = shutil.copyfile, []

    def copy_then_fill_the_disk(src, dst, *args, **kwargs):
        if Path(dst).parent == out:
            calls.append(dst)
        if len(calls) == len(FMU_NAMES):  # the last FMU into the folder does not fit
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(build_module.shutil, "copyfile", copy_then_fill_the_disk)
    result = refused(["fmus", "build", "--out", out, "--overwrite"], code=1,
                     names=[f"cannot write the FMUs into {out}", "No space left on device"])
    assert ".tmp" not in result.stderr
    # nothing replaced, nothing added, no temporary left
    assert [p.name for p in out.iterdir()] == ["XYStage.fmu"]
    assert (out / "XYStage.fmu").read_bytes() == b"an older FMU of the user"
    assert len(calls) == len(FMU_NAMES)  # all but the last were whole before it failed


def test_a_parameter_that_makes_the_run_costly_is_noted(refused, ref_csv, tmp_path):
    # n_substeps 100 against its default 4: each step costs 25 times as much
    result = refused(["run", "--reference", ref_csv, "--backend", "direct", "--quiet",
                      "--set", "Plant.n_substeps=100"], code=0)
    notes = [line for line in result.stderr.splitlines() if line.startswith("note:")]
    assert notes == ["note: Plant.n_substeps = 100 is 25 times its default 4: each step costs "
                     "about 25 times as much, the run takes that much longer"]
    quiet = refused(["run", "--reference", ref_csv, "--backend", "direct", "--quiet",
                     "--set", "Plant.n_substeps=40"], code=0)  # ten times: no note
    assert "note:" not in quiet.stderr


@pytest.mark.integration
def test_sweep_notes_more_workers_than_cpus_and_warns_in_one_line(tmp_path, ref_csv, monkeypatch):
    from click.testing import CliRunner

    from orchestration.cli import main

    path = tmp_path / "s.toml"
    path.write_text(SWEEP.format(ref=ref_csv))
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(tmp_path / "out"),
                                       "--workers", "2", "--quiet"])
    err = result.stderr.splitlines()
    assert "note: --workers 2 is more than the 1 CPUs here: the workers share them, each run " \
           "takes longer and the sweep gains nothing" in err, result.stderr
    # the far-fetched mass, once, as one line: no Python warning with its source line
    far = [line for line in err if "Plant.M.x = 1e+30" in line]
    assert far == ["note: Plant.M.x = 1e+30 is 3.33e+30 times its default 0.3: check the value "
                   "and its unit (SI)"], result.stderr
    assert "warnings.warn" not in result.stderr and "Warning:" not in result.stderr
