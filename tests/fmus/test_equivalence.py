"""Each FMU through fmpy.fmi2.FMU2Slave gives the outputs of its component, to round-off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from components import AccelerationDOB, ReferenceParams, ReferencePlayer, SlidingModeContour, XYStage
from components.contour import ContourParams
from components.dob import DOBParams
from components.parameters import with_values
from components.stage import StageParams

pytestmark = pytest.mark.integration
H = 1e-4
N = 3000


def drive(fmi, unzip_dir: Path, block, inputs, parameters: dict | None = None, n: int = N):
    """Outputs of the FMU and of the block, initial row first, for ``n`` steps."""
    fmu = fmi.Driver(unzip_dir, parameters=parameters)
    try:
        names = [v.name for v in fmu.inputs]
        assert names == [p.name for p in block.INPUTS]
        assert [v.name for v in fmu.outputs] == [p.name for p in block.OUTPUTS]
        got, want = [fmu.outputs_now()], [list(block.output_values())]
        for k in range(n):
            values = inputs(k)
            u = [values[name] for name in names]
            got.append(fmu.step(k * H, H, u))
            want.append(list(block.step_values(u, H)))
    finally:
        fmu.close()
    return np.array(got), np.array(want)


@pytest.mark.parametrize("parameters", [{}, {"velocity_mode": "ideal", "n_substeps": 8, "q0.x": 1e-3,
                                             "ripple_amplitude.y": 0.05}])
def test_xystage(fmi, unzipped: dict[str, Path], parameters: dict) -> None:
    block = XYStage(with_values(StageParams(), parameters))
    got, want = drive(fmi, unzipped["XYStage"], block, fmi.plant_inputs, parameters)
    assert np.ptp(want[:, 0]) > 1e-4  # the stage really moved (> 0.1 mm)
    fmi.assert_round_off(got, want)


@pytest.mark.parametrize("parameters", [{}, {"feedback": "parallel", "Kp.x": 2e5, "dob": False}])
def test_acceleration_dob(fmi, unzipped: dict[str, Path], parameters: dict) -> None:
    block = AccelerationDOB(with_values(DOBParams(), parameters))
    got, want = drive(fmi, unzipped["AccelerationDOB"], block, fmi.controller_inputs, parameters)
    assert np.abs(want[:, 0]).max() > 0.01
    fmi.assert_round_off(got, want)


@pytest.mark.parametrize("parameters", [{}, {"enabled": False, "C11": 300.0}])
def test_sliding_mode_contour(fmi, unzipped: dict[str, Path], parameters: dict) -> None:
    block = SlidingModeContour(with_values(ContourParams(), parameters))
    got, want = drive(fmi, unzipped["SlidingModeContour"], block, fmi.controller_inputs, parameters)
    assert np.abs(want[:, 2]).max() > 1e-6  # e_n
    fmi.assert_round_off(got, want)


def test_trajectory_reference(fmi, unzipped: dict[str, Path]) -> None:
    table = unzipped["TrajectoryReference"] / "resources" / "reference.csv"
    block = ReferencePlayer(ReferenceParams(table=str(table)))
    n = len(block.times) + 200  # past the end: the last row is held
    got, want = drive(fmi, unzipped["TrajectoryReference"], block, lambda k: {}, n=n)
    fmi.assert_round_off(got, want)
    assert np.abs(want[:, 0]).max() == pytest.approx(300e-6, rel=1e-3)  # the 150 um circle's diameter


def test_trajectory_reference_look_ahead_parameters(fmi, unzipped: dict[str, Path]) -> None:
    table = unzipped["TrajectoryReference"] / "resources" / "reference.csv"
    block = ReferencePlayer(ReferenceParams(table=str(table), v_ahead=0, a_ahead=5))
    parameters = {"v_ahead": 0, "a_ahead": 5}
    got, want = drive(fmi, unzipped["TrajectoryReference"], block, lambda k: {}, parameters, n=500)
    fmi.assert_round_off(got, want)
