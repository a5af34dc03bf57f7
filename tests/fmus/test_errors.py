"""NaN inputs, a wrong step size, an exception inside a block, bad parameters: an error
status through fmpy with the FMU's log message, never a crash -- the same for the FMI 2.0
and the FMI 3.0 FMUs (each test runs on both, through the master's backend of each)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Discard
from fmpy.fmi3 import fmi3Discard

from orchestration.engines.fmu3_slave import fmu3_factory
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.engines.slaves import SlaveError

pytestmark = pytest.mark.integration


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmus(request, fmu_dir: Path, fmu3_dir: Path) -> SimpleNamespace:
    """The FMUs of one FMI version: their factory and the prefix of the FMI functions."""
    if request.param == 2:
        return SimpleNamespace(factory=fmu_factory(fmu_dir), prefix="fmi2")
    return SimpleNamespace(factory=fmu3_factory(fmu3_dir), prefix="fmi3")


def run(fmus: SimpleNamespace, kind: str, u: list[float], h: float = 1e-4, n: int = 10,
        parameters: dict | None = None) -> None:
    slave = fmus.factory("X", kind)
    try:
        slave.setup(parameters or {}, 0.0, h)
        slave.initialize()
        for k in range(n):
            slave.set_inputs(u)
            slave.do_step(k * h, h)
            slave.get_outputs()
    finally:
        slave.terminate()


@pytest.mark.parametrize(("kind", "n_in", "port"), [("AccelerationDOB", 12, "q_ref.x"),
                                                    ("SlidingModeContour", 8, "q_ref.x"),
                                                    ("XYStage", 2, "i.x")])
def test_nan_input(fmus, kind: str, n_in: int, port: str) -> None:
    with pytest.raises(SlaveError, match=rf"X \({kind}\) at t = 0.000000 s .*{fmus.prefix}DoStep returned "
                                         rf"discard: .*input '{port}' is nan .*expected a finite number"):
        run(fmus, kind, [math.nan] + [0.0] * (n_in - 1))


@pytest.mark.parametrize(("kind", "n_in"), [("AccelerationDOB", 12), ("SlidingModeContour", 8)])
def test_wrong_step_size_is_refused(fmus, kind: str, n_in: int) -> None:
    with pytest.raises(SlaveError, match=r"step size h = 0.0002 s refused .*sample period 0.0001 s"):
        run(fmus, kind, [0.0] * n_in, h=2e-4)
    run(fmus, kind, [0.0] * n_in, h=2e-4, parameters={"sample_period": 2e-4})  # set it: accepted


def test_plant_and_reference_accept_any_step(fmus) -> None:
    run(fmus, "XYStage", [0.1, -0.1], h=3.7e-4)
    run(fmus, "TrajectoryReference", [], h=5e-3)


def test_exception_inside_the_block_stops_the_instance(fmus) -> None:
    # 3 A drives the x axis out of its 12.5 mm travel in about 25 ms
    with pytest.raises(SlaveError, match=r"at t = 0.02\d+ s .*TravelLimitError: .*outside the travel range"):
        run(fmus, "XYStage", [3.0, 0.0], n=1000)


def test_bad_parameter_fails_initialization_with_the_message(fmus) -> None:
    with pytest.raises(SlaveError, match=rf"{fmus.prefix}ExitInitializationMode returned fatal: "
                                         r".*invalid parameters: parameter .*must be > 0, got -1.0"):
        run(fmus, "XYStage", [0.0, 0.0], parameters={"M.x": -1.0})
    with pytest.raises(SlaveError, match=r"invalid parameters: parameter 'velocity_mode' must be one of"):
        run(fmus, "XYStage", [0.0, 0.0], parameters={"velocity_mode": "psychic"})
    with pytest.raises(SlaveError, match=r"unknown parameter\(s\) \['nope'\]; known: "):
        run(fmus, "XYStage", [0.0, 0.0], parameters={"nope": 1.0})


def test_status_codes_through_plain_fmpy(fmi, unzipped: dict[str, Path]) -> None:
    fmu = fmi.Driver(unzipped["AccelerationDOB"])
    try:
        with pytest.raises(FMICallException) as info:
            fmu.step(0.0, 1e-4, [math.inf] + [0.0] * 11)
        assert info.value.status == fmi2Discard
        # the refused step left the state untouched: a finite input is accepted again
        fmu.step(0.0, 1e-4, [0.0] * 12)
    finally:
        fmu.close()
    assert fmi3Discard == fmi2Discard  # the FMI 3.0 backend reads the same status numbers
