"""The FMU backend of the master: the slave protocol over ``fmpy.fmi2.FMU2Slave``.

:func:`fmu_factory` gives the ``slave_factory`` of :func:`orchestration.engines.master.simulate`
that runs each component as an instance of the FMU of its kind
(``<fmu_dir>/<kind>.fmu``, as ``contouring fmus build`` leaves them):

>>> result = simulate(paper_system(), reference, slave_factory=fmu_factory("build/fmus"))

Each FMU file is extracted and its model description read once per factory.  One step
costs three FMI calls: ONE ``fmi2SetReal`` of all inputs, ``fmi2DoStep``, ONE
``fmi2GetReal`` of all outputs, on value-reference and value arrays (ctypes) allocated
once per slave (fmpy's ``getReal``/``setReal`` allocate on every call).
Every instance logs through its own callback (instantiated with logging on); an FMI
call returning a status worse
than warning raises :class:`orchestration.engines.slaves.SlaveError` naming the instance, the
FMI function, the time and the FMU's log messages.
"""

from __future__ import annotations

import shutil
import tempfile
import weakref
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
    fmi2Fatal,
    fmi2Real,
    fmi2True,
    fmi2ValueReference,
)
from fmpy.model_description import ModelDescription

from components.catalogue import CATALOGUE, default_parameters
from components.parameters import ParameterError, convert
from components.values import ValueTextError, to_value
from fmus.archive import FMUFileError, check_archive
from orchestration.engines.slaves import SlaveError

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


def start_parameters(md: ModelDescription) -> dict[str, Any]:
    """The block parameters an FMU starts at: its model description's start values.

    For each parameter of its block (:func:`components.catalogue.default_parameters` of the
    ``modelName``; ``sample_period`` and anything else the block has not are left out) that
    declares a start, the value typed as the block's parameter dataclass types it
    (:func:`components.parameters.convert`, the codec ``--set`` goes through), so a
    default-built FMU gives exactly the catalogue's defaults and a tuned one
    (``contouring fmus build --gains``) its gains.  Empty for a model that is none of the
    catalogue's blocks.

    Raises
    ------
    components.parameters.ParameterError
        For a start value that is not of its parameter's type, naming it.
    """
    if md.modelName not in CATALOGUE:
        return {}
    defaults = default_parameters(md.modelName)
    return {v.name: convert(v.name, v.start, type(defaults[v.name])) for v in md.modelVariables
            if v.causality == "parameter" and v.name in defaults and v.start is not None}


class FMUSlave:
    """One FMU instance as a slave of the master (protocol in :mod:`orchestration.engines.slaves`).

    FMI 2.0; :class:`orchestration.engines.fmu3_slave.FMU3Slave` derives the FMI 3.0 one, which
    replaces :data:`FMPY_SLAVE`, :data:`PORT_TYPE`, :data:`PARAMETER_SETTERS`,
    :meth:`_instantiate_arguments`, :meth:`_bind` (the FMI calls of a step and their
    arguments) and :meth:`_enter_initialization`.

    Parameters
    ----------
    name : str
        Instance name in the system (``"Plant"``); also the FMI instance name.
    kind : str
        Block kind (``"XYStage"``); gives ``sampled`` from the block catalogue
        (:mod:`components.catalogue`).
    unzip_dir : Path
        Directory of the extracted FMU.
    model_description : fmpy.model_description.ModelDescription
        Its model description.
    owner : object, optional
        Kept referenced while the slave lives (the :class:`FMUFactory` owning ``unzip_dir``).
    """

    #: fmpy's class of an instance.
    FMPY_SLAVE: ClassVar[type] = FMU2Slave
    #: The model-description type of the ports (fmpy's name).
    PORT_TYPE = "Real"
    #: Model-description type of a parameter -> (fmpy setter, conversion of the value).
    #: FMI variable type -> (fmpy setter, the value kind of :mod:`components.values`)
    PARAMETER_SETTERS: ClassVar[dict[str, tuple[str, str]]] = {
        "Real": ("setReal", "Real"), "Integer": ("setInteger", "Integer"),
        "Boolean": ("setBoolean", "Boolean"), "String": ("setString", "String")}

    def __init__(self, name: str, kind: str, unzip_dir: Path,
                 model_description: ModelDescription, owner: object = None) -> None:
        self._owner = owner  # keeps the factory (and with it the extracted files) alive
        self.name = name
        self.kind = kind
        self.unzip_dir = Path(unzip_dir)
        self.model_description = md = model_description
        self.guid = md.guid
        self.variables = {v.name: v for v in md.modelVariables}
        inputs = [v for v in md.modelVariables if v.causality == "input"]
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        for v in (*inputs, *outputs):
            if v.type != self.PORT_TYPE:
                raise SlaveError(f"{name} ({kind}): port {v.name!r} is {v.type}; "
                                 f"only {self.PORT_TYPE} ports are supported")
        self.input_names = tuple(v.name for v in inputs)
        self.output_names = tuple(v.name for v in outputs)
        self.sampled = kind in CATALOGUE and CATALOGUE[kind].sampled
        self.messages: list[tuple[int, str, str]] = []
        self._n_in = len(inputs)
        self._n_out = len(outputs)
        self._vr_in = (fmi2ValueReference * self._n_in)(*(v.valueReference for v in inputs))
        self._vr_out = (fmi2ValueReference * self._n_out)(*(v.valueReference for v in outputs))
        self._u = (fmi2Real * self._n_in)()
        self._y = (fmi2Real * self._n_out)()
        self.fmu: FMU2Slave | None = None
        #: FMI state for :meth:`terminate`: "instantiated", "initialized", "error" (only
        #: fmi2FreeInstance allowed) or "fatal" (no further call allowed, FMI 2.0)
        self._state = "none"
        self._t = 0.0

    # -- logging and errors --------------------------------------------------------------

    def _log(self, env: object, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        self.messages.append((
            int(status),
            category.decode("utf-8", "replace") if category else "",
            message.decode("utf-8", "replace") if message else "",
        ))

    def _error(self, exc: FMICallException, when: str) -> SlaveError:
        if exc.status >= fmi2Fatal:
            self._state = "fatal"
        elif exc.status == fmi2Error:
            self._state = "error"
        status = _STATUS[exc.status] if 0 <= exc.status < len(_STATUS) else str(exc.status)
        log = "; ".join(m for s, _, m in self.messages if s >= 1) or "(the FMU logged no message)"
        self.messages.clear()
        return SlaveError(f"{self.name} ({self.kind}) {when}: {exc.function} returned {status}: {log}")

    def start_values(self) -> dict[str, Any]:
        """The block parameters this FMU starts at (:func:`start_parameters`): what it runs
        with where :meth:`setup` sets nothing; the master records them.

        Raises
        ------
        SlaveError
            For a start value that is not of its parameter's type.
        """
        try:
            return start_parameters(self.model_description)
        except ParameterError as exc:
            raise SlaveError(f"{self.name} ({self.kind}): a start value in its modelDescription.xml: "
                             f"{exc}") from exc

    # -- the slave protocol --------------------------------------------------------------

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        """Instantiate (logging on) and set the parameters by their FMI type."""
        self._t = float(start_time)
        self._instantiate()
        unknown = [p for p in parameters if p not in self.variables
                   or self.variables[p].causality != "parameter"]
        if unknown:
            known = sorted(n for n, v in self.variables.items() if v.causality == "parameter")
            raise SlaveError(f"{self.name} ({self.kind}): unknown parameter(s) {unknown}; known: {known}")
        fmu = self.fmu
        try:
            for pname, value in parameters.items():
                var = self.variables[pname]
                setter, kind = self.PARAMETER_SETTERS[var.type]
                getattr(fmu, setter)([var.valueReference], [to_value(value, kind)])
        except FMICallException as exc:
            raise self._error(exc, "while setting parameters") from exc
        except ValueTextError as exc:
            raise SlaveError(f"{self.name} ({self.kind}): parameter {pname!r}: {exc}") from exc
        self._bind()

    def _instantiate(self) -> None:
        """``self.fmu``: an instantiated :data:`FMPY_SLAVE` logging to this slave."""
        md = self.model_description
        fmu = self.FMPY_SLAVE(guid=md.guid, unzipDirectory=str(self.unzip_dir),
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        try:
            fmu.instantiate(loggingOn=True, **self._instantiate_arguments())
        except Exception as exc:  # fmpy raises a bare Exception when instantiation fails
            log = "; ".join(m for _, _, m in self.messages) or str(exc)
            raise SlaveError(f"{self.name} ({self.kind}): cannot instantiate: {log}") from exc
        # only an instance that exists is kept: terminate() must never call into a NULL one
        self.fmu, self._state = fmu, "instantiated"

    def _instantiate_arguments(self) -> dict[str, Any]:
        """fmpy's ``instantiate`` arguments besides ``loggingOn``: the callbacks."""
        self._callbacks = callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # no fmpy.logging.addLoggerProxy: it routes every FMU's messages to the last logger
        # registered in the process, and pythonfmu passes the finished message as the format
        # string without arguments, so the plain callback receives it verbatim
        return {"callbacks": callbacks}

    def _bind(self) -> None:
        """The FMI functions of a step and their arguments, bound once (no look-ups per step)."""
        fmu = self.fmu
        self._set_real = fmu.fmi2SetReal
        self._get_real = fmu.fmi2GetReal
        self._do_step = fmu.fmi2DoStep
        self._c = fmu.component
        self._set_args = (fmu.component, self._vr_in, self._n_in, self._u)
        self._get_args = (fmu.component, self._vr_out, self._n_out, self._y)
        self._step_tail = (fmi2True,)

    def _enter_initialization(self) -> None:
        """setupExperiment (the start time), enterInitializationMode."""
        self.fmu.setupExperiment(startTime=self._t)
        self.fmu.enterInitializationMode()

    def initialize(self) -> None:
        """Enter (:meth:`_enter_initialization`) and exit initialization mode."""
        try:
            self._enter_initialization()
            self.fmu.exitInitializationMode()
        except FMICallException as exc:
            raise self._error(exc, f"at initialization (t = {self._t:.6f} s)") from exc
        self._state = "initialized"

    def set_inputs(self, values: Sequence[float]) -> None:
        """All inputs in ONE fmi2SetReal from the preallocated array."""
        if self._n_in:
            self._u[:] = values
            try:
                self._set_real(*self._set_args)
            except FMICallException as exc:
                raise self._error(exc, "setting inputs") from exc

    def do_step(self, t: float, h: float) -> None:
        try:
            self._do_step(self._c, t, h, *self._step_tail)
        except FMICallException as exc:
            raise self._error(exc, f"at t = {t:.6f} s (h = {h!r} s)") from exc

    def get_outputs(self) -> Sequence[float]:
        """All outputs in ONE fmi2GetReal into the preallocated array."""
        try:
            self._get_real(*self._get_args)
        except FMICallException as exc:
            raise self._error(exc, "getting outputs") from exc
        return self._y[:]

    def terminate(self) -> None:
        """End the instance with the calls FMI 2.0 allows in its state (also after an error).

        Initialized: fmi2Terminate and fmi2FreeInstance; instantiated only, or after an
        ``error`` status: fmi2FreeInstance; after ``fatal``: nothing (the standard allows no
        further call, and pythonfmu crashes the process on one).
        """
        fmu, self.fmu = self.fmu, None
        state, self._state = self._state, "none"
        if fmu is None or state == "fatal":
            return
        try:
            if state == "initialized":
                fmu.terminate()
        except FMICallException as exc:
            raise self._error(exc, "at termination") from exc
        finally:
            if self._state != "fatal":
                fmu.freeInstance()


class FMUFactory:
    """``(name, kind) -> FMUSlave`` over the FMUs ``<fmu_dir>/<kind>.fmu``.

    Each FMU is extracted (into one temporary directory, removed when the factory is
    garbage-collected or :meth:`cleanup` is called) and its model description read once;
    an FMU of another FMI version than :data:`FMI_VERSION` is refused.
    """

    #: The FMI version of the FMUs (``fmiVersion`` of the model description).
    FMI_VERSION = "2.0"
    #: How to make the FMUs (for the error messages).
    BUILD_HINT = "build the FMUs with `contouring fmus build`"

    def __init__(self, fmu_dir: str | Path) -> None:
        self.fmu_dir = Path(fmu_dir)
        if not self.fmu_dir.is_dir():
            raise SlaveError(f"FMU directory {str(self.fmu_dir)!r} does not exist; "
                             f"{self.BUILD_HINT}")
        self._tmp = Path(tempfile.mkdtemp(prefix="contouring-fmus-"))
        self._finalizer = weakref.finalize(self, shutil.rmtree, self._tmp, True)
        self._loaded: dict[str, tuple[Path, ModelDescription]] = {}

    def load(self, kind: str) -> tuple[Path, ModelDescription]:
        """Extract ``<kind>.fmu`` once; its directory and model description."""
        if kind not in self._loaded:
            path = self.fmu_dir / f"{kind}.fmu"
            if not path.is_file():
                raise SlaveError(f"no FMU for kind {kind!r}: {str(path)!r} does not exist; "
                                 f"{self.BUILD_HINT}")
            try:
                check_archive(path)
                unzip_dir = Path(extract(str(path), unzipdir=str(self._tmp / kind)))
                md = read_model_description(str(unzip_dir))
            except FMUFileError as exc:
                raise SlaveError(str(exc)) from exc
            except Exception as exc:  # fmpy raises bare Exceptions for an invalid description
                raise SlaveError(f"{path}: not a usable FMU: {exc}") from exc
            if md.fmiVersion != self.FMI_VERSION:
                raise SlaveError(f"{str(path)!r} is an FMI {md.fmiVersion} FMU; this backend runs "
                                 f"FMI {self.FMI_VERSION} FMUs: {self.BUILD_HINT}")
            self._loaded[kind] = (unzip_dir, md)
        return self._loaded[kind]

    #: The slave class of the factory's FMI version.
    slave_class = FMUSlave

    def __call__(self, name: str, kind: str) -> FMUSlave:
        unzip_dir, md = self.load(kind)
        return self.slave_class(name, kind, unzip_dir, md, owner=self)

    def cleanup(self) -> None:
        """Remove the extracted FMUs (instances still running keep their loaded code)."""
        self._finalizer()


def fmu_factory(fmu_dir: str | Path) -> FMUFactory:
    """The FMU backend for :func:`orchestration.engines.master.simulate` (``slave_factory=``).

    Parameters
    ----------
    fmu_dir : str or Path
        Directory holding ``XYStage.fmu``, ``AccelerationDOB.fmu`` ... (``build/fmus``).
    """
    return FMUFactory(fmu_dir)
