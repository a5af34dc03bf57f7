"""Fixtures of the native FMU tests: the native FMUs (FMI 2.0 and 3.0) built once per session,
the C host program (benchmarks/native_host.c) compiled once, and how to run it on an FMU."""

from __future__ import annotations

import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest

from benchmarks.native_host import compile_host, host_inputs, run_host


@pytest.fixture(scope="session")
def native2_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The native FMI 2.0 FMUs of every block the core has, the player carrying the paper circle."""
    from orchestration.run import build_paper_fmus

    out = tmp_path_factory.mktemp("native2")
    build_paper_fmus(out, native=True)
    return out


@pytest.fixture(scope="session")
def native3_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The native FMI 3.0 FMUs."""
    from orchestration.run import build_paper_fmus

    out = tmp_path_factory.mktemp("native3")
    build_paper_fmus(out, fmi_version=3, native=True)
    return out


@pytest.fixture(scope="session")
def native_dirs(native2_dir: Path, native3_dir: Path) -> dict[int, Path]:
    return {2: native2_dir, 3: native3_dir}


@pytest.fixture(scope="session")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C host program (benchmarks/native_host.c), compiled once."""
    return compile_host(tmp_path_factory.mktemp("host") / "host")


def python_files(fmu: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as zf:
        return [n for n in zf.namelist() if n.endswith((".py", ".pyc"))]


@pytest.fixture(scope="session")
def native() -> SimpleNamespace:
    """The helpers above, for the test modules."""
    return SimpleNamespace(run_host=run_host, host_inputs=host_inputs, python_files=python_files)
