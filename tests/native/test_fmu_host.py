"""Every native FMU in a C host with no Python (benchmarks/native_host.c): dlopen, instantiate,
set + doStep + get per step, free; no libpython mapped into the process; 100
instantiate/free cycles and two instances stepped interleaved (the first equal, bit for bit,
to an instance stepped alone); the outputs equal the Python block's on the same inputs, bit
for bit."""

from __future__ import annotations

import dataclasses
import subprocess

import pytest

from components.catalogue import spec
from components.reference import ReferenceParams
from fmus.native.build import native_blocks

pytestmark = pytest.mark.integration

STEPS = 3000


def python_outputs(name: str, resources, native, n_in: int) -> list[float]:
    """The Python block's outputs after the host's STEPS steps (its default parameters)."""
    block = spec(name)
    if block.timed:  # the player: its table is the FMU's
        player = block.block(ReferenceParams(table=str(resources / "reference.csv")))
        return list(player.step_at((STEPS - 1) * 1e-4))
    params = block.defaults()
    if block.resource is not None:  # RepetitiveControl: the table the FMU carries
        key, file = block.resource
        params = dataclasses.replace(params, **{key: str(resources / file)})
    law = block.block(params)
    y = law.output_values()
    for n in range(STEPS):
        y = law.step_values(native.host_inputs(n_in, n), 1e-4)
    return list(y)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", native_blocks())
def test_c_host_runs_the_fmu_without_python(name, version, native_dirs, host, native, tmp_path):
    fmu = native_dirs[version] / f"{name}.fmu"
    assert native.python_files(fmu) == []
    run = native.run_host(host, fmu, tmp_path, STEPS, cycles=100)
    assert run.returncode == 0, run.stderr
    assert run.libpython == 0
    ldd = subprocess.run(["ldd", str(run.library)], capture_output=True, text=True, check=True)
    assert "python" not in ldd.stdout
    n_in = sum(v.causality == "input" for v in run.md.modelVariables)
    expected = python_outputs(name, run.library.parents[2] / "resources", native, n_in)
    assert run.y == expected  # bit for bit: the C law and the Python block, the same inputs


@pytest.mark.parametrize("version", [2, 3])
def test_c_host_is_refused_a_wrong_token(version, native_dirs, host, native, tmp_path):
    run = native.run_host(host, native_dirs[version] / "XYStage.fmu", tmp_path, 10,
                          token="{00000000-0000-0000-0000-000000000001}")
    assert run.returncode == 1
    assert "wrong" in run.stderr and "{00000000-0000-0000-0000-000000000001}" in run.stderr
