"""Fixtures of the FMU tests: the FMUs (fmu_dir, fmu3_dir) come from tests/conftest.py; FMI drivers."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


@pytest.fixture(scope="session")
def unzipped(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Each FMU extracted once."""
    root = tmp_path_factory.mktemp("unzipped")
    return {p.stem: Path(extract(str(p), unzipdir=str(root / p.stem))) for p in sorted(fmu_dir.glob("*.fmu"))}


class Driver:
    """An FMU instance driven through ``fmpy.fmi2.FMU2Slave`` by variable names."""

    def __init__(self, unzip_dir: Path, instance: str = "test", parameters: dict | None = None) -> None:
        md = self.md = read_model_description(str(unzip_dir))
        self.vars = {v.name: v for v in md.modelVariables}
        self.inputs = [v for v in md.modelVariables if v.causality == "input"]
        self.outputs = [v for v in md.modelVariables if v.causality == "output"]
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip_dir),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        self.fmu.instantiate(loggingOn=False)
        for name, value in (parameters or {}).items():
            var = self.vars[name]
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                      "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}[var.type]
            setter([var.valueReference], [value])
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def outputs_now(self) -> list[float]:
        return self.fmu.getReal([v.valueReference for v in self.outputs])

    def step(self, t: float, h: float, u: list[float]) -> list[float]:
        if u:
            self.fmu.setReal([v.valueReference for v in self.inputs], u)
        self.fmu.doStep(t, h)
        return self.outputs_now()

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def controller_inputs(k: int, h: float = 1e-4) -> dict[str, float]:
    """A realistic operating point at step ``k``: a 2 mm circle at 2 Hz with um errors."""
    t = k * h
    w, R = 2 * math.pi * 2.0, 2e-3
    q_ref = (R * math.cos(w * t), R * math.sin(w * t))
    v_ref = (-R * w * math.sin(w * t), R * w * math.cos(w * t))
    a_ref = (-R * w * w * math.cos(w * t), -R * w * w * math.sin(w * t))
    e = (3e-6 * math.sin(2 * math.pi * 37 * t), -2e-6 * math.cos(2 * math.pi * 23 * t))
    de = (3e-6 * 2 * math.pi * 37 * math.cos(2 * math.pi * 37 * t),
          2e-6 * 2 * math.pi * 23 * math.sin(2 * math.pi * 23 * t))
    values = {}
    for i, axis in enumerate("xy"):
        values[f"q_ref.{axis}"] = q_ref[i]
        values[f"v_ref.{axis}"] = v_ref[i]
        values[f"a_ref.{axis}"] = a_ref[i]
        values[f"q.{axis}"] = q_ref[i] + e[i]
        values[f"v.{axis}"] = v_ref[i] + de[i]
        values[f"i_c.{axis}"] = 0.01 * math.sin(2 * math.pi * 11 * t + i)
    return values


def plant_inputs(k: int, h: float = 1e-4) -> dict[str, float]:
    """Currents [A] that move both axes by about half a millimetre, through friction."""
    t = k * h
    return {"i.x": 0.5 * math.sin(2 * math.pi * 20 * t), "i.y": 0.8 * math.cos(2 * math.pi * 13 * t)}


def assert_round_off(fmu: np.ndarray, direct: np.ndarray) -> None:
    """Equal to round-off (in practice the two paths are bit-identical)."""
    np.testing.assert_allclose(fmu, direct, rtol=1e-12, atol=1e-18)


@pytest.fixture(scope="session")
def fmi() -> SimpleNamespace:
    """The helpers above, for the test modules (which do not import conftest)."""
    return SimpleNamespace(Driver=Driver, controller_inputs=controller_inputs, plant_inputs=plant_inputs,
                           assert_round_off=assert_round_off)
