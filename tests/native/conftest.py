"""Fixtures of the native FMU tests: the native FMUs (FMI 2.0 and 3.0) built once per session,
the C host program (benchmarks/native_host.c) compiled once, and how to run it on an FMU; an
FMU instance driven through fmpy by variable names (:class:`Instance`, for the test modules)."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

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


#: The FMI statuses the tests expect of a refused call.
DISCARD, ERROR = 2, 3


class Instance:
    """One native FMU instance driven through fmpy by variable names, its log kept."""

    def __init__(self, fmu_dir, name, tmp_path, version, token=None):
        unzip = extract(str(fmu_dir / f"{name}.fmu"), unzipdir=str(tmp_path / f"{name}{version}"))
        self.md = md = read_model_description(unzip)
        self.version = version
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        self.log: list[str] = []
        guid = token or (md.guid if version == 2 else md.instantiationToken)
        cls = FMU2Slave if version == 2 else FMU3Slave
        self.fmu = cls(guid=guid, unzipDirectory=unzip, instanceName="t",
                       modelIdentifier=md.coSimulation.modelIdentifier)
        if version == 2:
            from fmpy import calloc, free

            self._cb = cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg:
                                               self.log.append(msg.decode()))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.fmu.instantiate(callbacks=cb, loggingOn=True)
        else:
            self._cb = fmi3LogMessageCallback(lambda env, status, cat, msg:
                                              self.log.append(msg.decode()))
            self.fmu.instantiate(loggingOn=True, logMessage=self._cb)

    def set(self, **values):
        for name, value in values.items():
            name = name.replace("__", ".")
            if isinstance(value, str):
                self.fmu.setString([self.vr[name]], [value])
            elif isinstance(value, int):  # an Integer (Int32) parameter
                setter = self.fmu.setInteger if self.version == 2 else self.fmu.setInt32
                setter([self.vr[name]], [value])
            elif self.version == 2:
                self.fmu.setReal([self.vr[name]], [value])
            else:
                self.fmu.setFloat64([self.vr[name]], [value])

    def init(self):
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t, h=1e-4):
        self.fmu.doStep(t, h)
        get = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        return list(get(self.outputs))

    def state_calls(self) -> SimpleNamespace:
        """The FMU state functions of its FMI version: get, put, free, save, load."""
        f = self.fmu
        if self.version == 2:
            return SimpleNamespace(get=f.getFMUstate, put=f.setFMUstate, free=f.freeFMUstate,
                                   save=f.serializeFMUstate, load=f.deSerializeFMUstate)
        return SimpleNamespace(get=f.getFMUState, put=f.setFMUState, free=f.freeFMUState,
                               save=f.serializeFMUState, load=f.deserializeFMUState)

    def run(self, n, start=0):
        """n steps with a current that moves the stage; the outputs after each."""
        out = []
        for k in range(start, start + n):
            if "i.x" in self.vr:
                self.set(**{"i__x": 0.5 * math.sin(0.02 * k), "i__y": 0.3})
            out.append(self.step(k * 1e-4))
        return out


def refused(call, status):
    with pytest.raises(FMICallException) as info:
        call()
    assert info.value.status == status
    return info
