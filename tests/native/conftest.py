"""Fixtures of the native FMU tests: the native FMUs (FMI 2.0 and 3.0) built once per session,
the C host program (tests/native/host.c) compiled once, and how to run it on an FMU."""

from __future__ import annotations

import math
import re
import subprocess
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest
from fmpy import extract, read_model_description

HOST_SOURCE = Path(__file__).with_name("host.c")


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
    """The C host program, compiled with the core's flags against fmpy's FMI headers."""
    from fmus.native.build import CFLAGS, c_compiler, fmi_headers

    exe = tmp_path_factory.mktemp("host") / "host"
    subprocess.run([c_compiler(), *CFLAGS, "-D_POSIX_C_SOURCE=200809L", f"-I{fmi_headers()}",
                    str(HOST_SOURCE), "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


def run_host(host: Path, fmu: Path, where: Path, steps: int, cycles: int = 0,
             token: str | None = None) -> SimpleNamespace:
    """Run the C host on ``fmu`` (extracted under ``where``): its outputs after ``steps``
    steps of 1e-4 s, ns per step and whether libpython was mapped; ``returncode`` and
    ``stderr`` for a refused run."""
    unzip = Path(extract(str(fmu), unzipdir=str(where / fmu.stem)))
    md = read_model_description(str(unzip))
    version = 2 if md.fmiVersion == "2.0" else 3
    platform = "linux64" if version == 2 else "x86_64-linux"
    library = unzip / "binaries" / platform / f"{md.coSimulation.modelIdentifier}.so"
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    done = subprocess.run(
        [str(host), str(version), str(library),
         token or (md.guid if version == 2 else md.instantiationToken), f"{unzip / 'resources'}/",
         str(steps), "0.0001", ",".join(map(str, ins)) or "-", ",".join(map(str, outs)),
         str(cycles)], capture_output=True, text=True, check=False)
    result = SimpleNamespace(returncode=done.returncode, stderr=done.stderr, library=library,
                             md=md, y=None, ns=None, libpython=None)
    match = re.search(r"ok steps=\d+ ns_per_step=([\d.]+) libpython=(\d) y=(\S*)", done.stdout)
    if match:
        result.ns = float(match.group(1))
        result.libpython = int(match.group(2))
        result.y = [float(v) for v in match.group(3).split(",")]
    return result


def host_inputs(n_in: int, n: int, h: float = 1e-4) -> list[float]:
    """The inputs host.c feeds at step n: 1e-3 sin(2 pi (k + 1) 5 n h) (the same libm sin)."""
    t = n * h
    return [1e-3 * math.sin(2.0 * 3.141592653589793 * (k + 1) * 5.0 * t) for k in range(n_in)]


def python_files(fmu: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as zf:
        return [n for n in zf.namelist() if n.endswith((".py", ".pyc"))]


@pytest.fixture(scope="session")
def native() -> SimpleNamespace:
    """The helpers above, for the test modules."""
    return SimpleNamespace(run_host=run_host, host_inputs=host_inputs, python_files=python_files)
