"""A C host with no Python for native FMUs (``native_host.c``): compiled once, run on an FMU.

Used by ``bench_native`` (the cost of set + doStep + get per step) and by the tests of the
native FMUs (``tests/native``: every FMU runs in it, no libpython in the process).
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path
from types import SimpleNamespace

from fmpy import extract, read_model_description

#: The host's C source.
SOURCE = Path(__file__).with_name("native_host.c")
#: The law-alone timer's C source (it reads the FMU's own ``MODEL``: fmus/native/fmi/model.h).
LAW_SOURCE = Path(__file__).with_name("native_law.c")


def compile_host(exe: Path, source: Path = SOURCE) -> Path:
    """Compile the host (or ``source``: :data:`LAW_SOURCE`) into ``exe`` with the core's flags
    against fmpy's FMI headers and the native layer's."""
    from fmus.native.build import CFLAGS, CORE_DIR, FMI_DIR, c_compiler, fmi_headers

    subprocess.run([c_compiler(), *CFLAGS, "-D_POSIX_C_SOURCE=200809L", f"-I{fmi_headers()}",
                    f"-I{FMI_DIR}", f"-I{CORE_DIR}", str(source), "-o", str(exe), "-ldl", "-lm"],
                   check=True)
    return exe


def law_ns(law: Path, library: Path, steps: int) -> tuple[float, float]:
    """ns per step of the block's law alone in the FMU binary ``library`` (0: a table block):
    wall time and the process's CPU time (the steadier figure on a shared machine)."""
    done = subprocess.run([str(law), str(library), str(steps)], capture_output=True, text=True,
                          check=True)
    match = re.search(r" ns_per_step=([\d.]+) cpu_ns_per_step=([\d.]+)", done.stdout)
    return float(match.group(1)), float(match.group(2))


def run_host(host: Path, fmu: Path, where: Path, steps: int, cycles: int = 0,
             token: str | None = None, env: dict | None = None) -> SimpleNamespace:
    """Run the C host on ``fmu`` (extracted under ``where``): its outputs after ``steps``
    steps of 1e-4 s, ns per step and whether libpython was mapped; ``returncode`` and
    ``stderr`` for a refused run; ``ns`` wall, ``cpu_ns`` the process's CPU time per step."""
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
         str(cycles)], capture_output=True, text=True, check=False, env=env)
    result = SimpleNamespace(returncode=done.returncode, stderr=done.stderr, library=library,
                             md=md, y=None, ns=None, cpu_ns=None, libpython=None)
    match = re.search(r"ok steps=\d+ ns_per_step=([\d.]+) libpython=(\d) y=(\S*) "
                      r"cpu_ns_per_step=([\d.]+)", done.stdout)
    if match:
        result.cpu_ns = float(match.group(4))
        result.ns = float(match.group(1))
        result.libpython = int(match.group(2))
        result.y = [float(v) for v in match.group(3).split(",")]
    return result


def host_inputs(n_in: int, n: int, h: float = 1e-4) -> list[float]:
    """The inputs host.c feeds at step n: 1e-3 sin(2 pi (k + 1) 5 n h) (the same libm sin)."""
    t = n * h
    return [1e-3 * math.sin(2.0 * 3.141592653589793 * (k + 1) * 5.0 * t) for k in range(n_in)]
