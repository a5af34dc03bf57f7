"""The FMI 3.0 backend of the master: the slave protocol over ``fmpy.fmi3.FMU3Slave``.

:func:`fmu3_factory` gives the ``slave_factory`` of :func:`orchestration.engines.master.simulate`
that runs each component as an instance of the FMI 3.0 FMU of its kind
(``<fmu_dir>/<kind>.fmu``, as ``contouring fmus build --fmi-version 3`` leaves them in
``build/fmus3``):

>>> result = simulate(paper_system(), reference, slave_factory=fmu3_factory("build/fmus3"))

Everything but the FMI calls is the FMI 2.0 backend's (:mod:`orchestration.engines.fmu_slave`):
extraction and model description once per factory, the parameter check, the log
callback per instance, the errors (:class:`orchestration.engines.slaves.SlaveError` naming the
instance, the FMI function, the time and the FMU's log) and the terminate rule (no
``fmi3Terminate`` after ``fmi3Error`` or ``fmi3Fatal``: FMI 3.0 allows only
``fmi3FreeInstance`` and ``fmi3Reset`` then, as FMI 2.0 does).  One step costs three
FMI calls: ONE ``fmi3SetFloat64`` of all inputs, ``fmi3DoStep``, ONE ``fmi3GetFloat64`` of
all outputs, on value-reference and value arrays (ctypes) and ``fmi3DoStep``'s four
out-arguments allocated once per slave.
"""

from __future__ import annotations

from ctypes import byref
from pathlib import Path
from typing import Any, ClassVar

from fmpy.fmi3 import FMU3Slave as FmpyFMU3Slave
from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3True

from orchestration.engines.fmu_slave import FMUFactory, FMUSlave
from orchestration.engines.slaves import SlaveError


class FMU3Slave(FMUSlave):
    """One FMI 3.0 FMU instance as a slave of the master.

    Parameters are those of :class:`orchestration.engines.fmu_slave.FMUSlave`.  Instantiated as a
    co-simulation instance without event mode and without early return, so every
    ``fmi3DoStep`` either completes the step or fails.
    """

    PORT_TYPE = "Float64"
    PARAMETER_SETTERS: ClassVar[dict[str, tuple[str, str]]] = {
        "Float64": ("setFloat64", "Real"), "Int32": ("setInt32", "Integer"),
        "Boolean": ("setBoolean", "Boolean"), "String": ("setString", "String")}

    FMPY_SLAVE = FmpyFMU3Slave

    def _log3(self, env: object, status: int, category: bytes, message: bytes) -> None:
        """``fmi3LogMessageCallback`` (no instance name argument, unlike FMI 2.0)."""
        self._log(env, b"", status, category, message)

    def _instantiate_arguments(self) -> dict[str, Any]:
        """No event mode, no early return (fmpy's defaults); the log to :meth:`_log3`."""
        return {"logMessage": self._log3}

    def _bind(self) -> None:
        """``fmi3SetFloat64``/``fmi3GetFloat64`` (with the value count) and ``fmi3DoStep``
        with its four out-arguments, allocated once."""
        fmu = self.fmu
        self._set_real = fmu.fmi3SetFloat64
        self._get_real = fmu.fmi3GetFloat64
        self._do_step = fmu.fmi3DoStep
        self._c = fmu.component
        self._set_args = (fmu.component, self._vr_in, self._n_in, self._u, self._n_in)
        self._get_args = (fmu.component, self._vr_out, self._n_out, self._y, self._n_out)
        self._terminate = fmi3Boolean()
        self._step_tail = (fmi3True, byref(fmi3Boolean()), byref(self._terminate),
                           byref(fmi3Boolean()), byref(fmi3Float64()))

    def _enter_initialization(self) -> None:
        """enterInitializationMode with the start time (FMI 3.0 has no setupExperiment)."""
        self.fmu.enterInitializationMode(startTime=self._t)

    def do_step(self, t: float, h: float) -> None:
        """``fmi3DoStep``; an FMU that asks to terminate the simulation stops the run."""
        super().do_step(t, h)
        if self._terminate.value:
            raise SlaveError(f"{self.name} ({self.kind}) at t = {t:.6f} s: fmi3DoStep asked to "
                             f"terminate the simulation (terminateSimulation = true)")


class FMU3Factory(FMUFactory):
    """``(name, kind) -> FMU3Slave`` over the FMI 3.0 FMUs ``<fmu_dir>/<kind>.fmu``."""

    FMI_VERSION = "3.0"
    BUILD_HINT = "build the FMI 3.0 FMUs with `contouring fmus build --fmi-version 3`"
    slave_class = FMU3Slave


def fmu3_factory(fmu_dir: str | Path) -> FMU3Factory:
    """The FMI 3.0 backend for :func:`orchestration.engines.master.simulate` (``slave_factory=``).

    Parameters
    ----------
    fmu_dir : str or Path
        Directory holding the FMI 3.0 ``XYStage.fmu``, ``AccelerationDOB.fmu`` ...
        (``build/fmus3``).
    """
    return FMU3Factory(fmu_dir)
