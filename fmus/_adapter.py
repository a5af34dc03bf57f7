"""What every FMU runs, for either FMI version: a catalogue block declared and stepped.

An FMU's slave script (written by :func:`fmus.build.slave_script`) is one class named
after its catalogue entry (:mod:`components.catalogue`), derived from the
:class:`CatalogueBlock` base of its FMI version, with nothing in it but a docstring::

    class XYStage(CatalogueSlave):             # FMI 2.0: fmus._slave (pythonfmu)
        ...
    class XYStage(CatalogueSlave, Fmi3Slave):  # FMI 3.0: fmus._slave3 (pythonfmu3)
        ...

:class:`CatalogueBlock` does the rest: the model description's ``description`` and
default experiment come from the entry, and a :class:`BlockAdapter` declares every FMI
variable from :func:`components.catalogue.variables` (ports of the block's
``INPUTS``/``OUTPUTS``, parameters of its default parameter dataclass) and delegates
every computation to the block.  The two versions differ only in the pythonfmu API the
adapter is handed (:class:`FmiApi`: enumerations, variable classes, status), so both
FMUs of a block have the same ports, parameters, step rules and errors.

Semantics of ``doStep(t, h)``: see the timings of :mod:`components.catalogue`.

Errors: a refused step (wrong ``h``, an input that is NaN or infinite) or a Python
exception inside the block is logged with status *error* and ``doStep`` returns
``False``, which pythonfmu (and pythonfmu3) report to the importer as *Discard*; the
instance stays alive so the importer can read the log and terminate it.  A non-finite
input is refused before the block is touched (the state is unchanged); after an
exception inside the block its state may be part-way through the step, so every later
step is refused too.  Invalid parameters are logged and raise in
``exitInitializationMode`` (*Fatal*).

Start values: a parameter starts at its catalogue default, unless the FMU's ``resources/``
holds :data:`START_FILE` (``contouring fmus build --gains``: :mod:`fmus.build` writes it),
whose values it then starts at -- the slave holds them, so the model description the build
writes from the slave declares them, and an importer that sets nothing runs with them.

This module is bundled into every FMU (under a content-tagged package name, see
``fmus/build.py``) and needs nothing beyond the standard library and ``components``: it
imports neither pythonfmu nor pythonfmu3.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass
from functools import partial
from typing import Any

from components.catalogue import (
    DEFAULT_STOP_TIME,
    SAMPLE_PERIOD,
    SAMPLE_PERIOD_PARAMETER,
    BlockSpec,
    spec,
    variables,
)
from components.parameters import ParameterError, with_values
from components.values import to_value

#: Relative tolerance on ``h == sample_period``.
STEP_TOLERANCE = 1.0e-9
#: The file in an FMU's ``resources/`` with start values other than the catalogue's
#: defaults: JSON ``{"start": {parameter: text}, "origin": {...}}``, each value in the text
#: of :mod:`components.values`, ``origin`` saying where they come from (a gains file: its
#: name, SHA-256, ``[tune]`` and ``[provenance]``).  Absent from an FMU of default values.
START_FILE = "start_values.json"


def read_start_values(resources: str | None) -> dict[str, str]:
    """Parameter name -> start value text of :data:`START_FILE` in the folder ``resources``
    (empty when there is none: the catalogue's defaults)."""
    path = os.path.join(resources, START_FILE) if resources else None
    if path is None or not os.path.isfile(path):
        return {}
    with open(path, encoding="utf-8") as file:
        return dict(json.load(file)["start"])


@dataclass(frozen=True)
class FmiApi:
    """The pythonfmu API of one FMI version, as the adapter uses it.

    Parameters
    ----------
    prefix : str
        ``"fmi2"`` or ``"fmi3"``: names the FMI functions in log messages.
    causality, variability : enum
        pythonfmu's ``Fmi2Causality``/``Fmi2Variability`` (or the ``Fmi3`` ones).
    types : dict
        Catalogue type (``"Real"``, ``"Integer"``, ``"Boolean"``, ``"String"``) -> variable
        class; the ``"Real"`` one takes a ``unit`` keyword.
    error : object
        The status *error* for :meth:`log`.
    default_experiment : type
        pythonfmu's ``DefaultExperiment``.
    time_variable : bool
        Declare the independent variable ``time`` [s] (FMI 3.0 requires exactly one), after
        every catalogue variable, so the ports have the same value references in both
        versions.
    """

    prefix: str
    causality: Any
    variability: Any
    types: dict[str, Any]
    error: Any
    default_experiment: type
    time_variable: bool = False


class BlockAdapter:
    """Declares a catalogue block's FMI variables on ``slave`` and steps the block.

    Parameters
    ----------
    slave : pythonfmu.Fmi2Slave or pythonfmu3.Fmi3Slave
        The FMU instance being constructed.
    block : components.catalogue.BlockSpec
        The catalogue entry: the block class, its default parameters, its timing.
    api : FmiApi
        The pythonfmu API of the FMU's FMI version.
    """

    def __init__(self, slave, block: BlockSpec, api: FmiApi) -> None:
        self.slave = slave
        self.api = api
        self.spec = block
        self.block_cls = block.block
        self.defaults = block.defaults()
        self.fixed_step = block.fixed_step
        self.timed = block.timed
        self.inputs = block.inputs
        self.outputs = block.outputs
        self.u = [0.0] * len(self.inputs)
        self.y = [0.0] * len(self.outputs)
        self.values: dict[str, object] = {}
        self.block = None
        self.initialized = False
        self.failure: str | None = None
        self.sample_period = SAMPLE_PERIOD
        self.time = 0.0
        #: start values other than the defaults, as text (see :data:`START_FILE`)
        self.start = read_start_values(getattr(slave, "resources", None))
        self._declare()

    # -- declaration ---------------------------------------------------------------------

    def _declare(self) -> None:
        causality, variability = self.api.causality, self.api.variability
        output_variability = variability.discrete if self.spec.sampled else variability.continuous
        n_in = len(self.inputs)
        for index, var in enumerate(variables(self.spec)):
            kwargs: dict[str, object] = {"causality": getattr(causality, var.causality),
                                         "description": var.description}
            # the ports' accessors are called once per port and step: C-level partials
            # of the input list (which lives as long as the instance) and of _output
            if var.causality == "input":
                kwargs.update(variability=variability.continuous, start=var.start,
                              getter=partial(self.u.__getitem__, index),
                              setter=partial(self.u.__setitem__, index))
            elif var.causality == "output":
                kwargs.update(variability=output_variability,
                              getter=partial(self._output, index - n_in))
            elif var.name == SAMPLE_PERIOD_PARAMETER and self.fixed_step:
                kwargs.update(variability=variability.fixed, getter=lambda: self.sample_period,
                              setter=self._set_sample_period)
            else:
                start = self.start.get(var.name)
                self.values[var.name] = var.start if start is None else to_value(start, var.type)
                kwargs.update(variability=variability.fixed,
                              getter=lambda n=var.name: self.values[n],
                              setter=lambda v, n=var.name: self._set_parameter(n, v))
            if var.type == "Real":
                kwargs["unit"] = var.unit
            self.slave.register_variable(self.api.types[var.type](var.name, **kwargs))
        if self.api.time_variable:
            self.slave.register_variable(self.api.types["Real"](
                "time", causality=causality.independent, variability=variability.continuous,
                unit="s", getter=lambda: self.time,
                description="simulation time: the end of the last step taken (0 before the first)"))

    # -- variable access -----------------------------------------------------------------

    def _output(self, i: int) -> float:
        if self.block is None and not self.initialized:
            self._build()  # initial outputs in initialization mode (InitialUnknowns)
        return self.y[i]

    def _set_parameter(self, name: str, value: object) -> None:
        self._check_settable(name)
        self.values[name] = value
        self.block = None

    def _set_sample_period(self, value: float) -> None:
        self._check_settable(SAMPLE_PERIOD_PARAMETER)
        self.sample_period = value

    def _check_settable(self, name: str) -> None:
        if self.initialized:
            message = (f"parameter {name!r} has variability 'fixed': set it before "
                       f"{self.api.prefix}ExitInitializationMode")
            self.slave.log(message, self.api.error)
            _pin_before_raising(self.slave)
            raise ParameterError(message)

    # -- life cycle ----------------------------------------------------------------------

    def _build(self) -> None:
        values = dict(self.values)
        if self.spec.resource is not None:
            name, file = self.spec.resource
            if not values[name]:  # the file the build put into the FMU's resources/
                values[name] = os.path.join(self.slave.resources, file)
        try:
            if self.fixed_step and not (
                isinstance(self.sample_period, float) and math.isfinite(self.sample_period)
                and self.sample_period > 0.0
            ):
                raise ParameterError(f"parameter {SAMPLE_PERIOD_PARAMETER!r} must be a positive "
                                     f"number of seconds, got {self.sample_period!r}")
            self.block = self.block_cls(with_values(self.defaults, values))
        except (ValueError, TypeError, OSError) as exc:
            self.slave.log(f"{self.slave.modelName}: invalid parameters: {exc}", self.api.error)
            _pin_before_raising(self.slave)
            raise
        self.y = list(self.block.output_values())

    def initialize(self) -> None:
        """``exitInitializationMode``: build the block from the parameter values."""
        self._build()
        self.initialized = True

    def terminate(self) -> None:
        """``terminate``: drop the block."""
        self.block = None

    def _refuse(self, message: str) -> bool:
        self.slave.log(message, self.api.error)
        return False

    def do_step(self, t: float, h: float) -> bool:
        """``doStep``: one step of the block; ``False`` (*Discard*) when refused."""
        name = self.slave.modelName
        if self.failure is not None:
            return self._refuse(f"{name}: step at t = {t!r} s refused: the instance stopped "
                                f"after an earlier error ({self.failure}); instantiate it again")
        if self.block is None:
            return self._refuse(f"{name}: doStep called before {self.api.prefix}ExitInitializationMode")
        if self.fixed_step and abs(h - self.sample_period) > STEP_TOLERANCE * self.sample_period:
            return self._refuse(
                f"{name}: communication step size h = {h!r} s refused at t = {t!r} s: this sampled "
                f"controller runs only at its sample period {self.sample_period!r} s (parameter "
                f"{SAMPLE_PERIOD_PARAMETER!r}); step with h = {SAMPLE_PERIOD_PARAMETER}"
            )
        u = self.u
        # one sum tells that every input is finite (a NaN or an infinity makes it NaN or
        # infinite); only when it is not (or finite inputs overflow it) is each input looked at
        if not math.isfinite(sum(u)):
            for i, value in enumerate(u):
                if not math.isfinite(value):
                    port = self.inputs[i]
                    return self._refuse(
                        f"{name}: input {port.name!r} is {value!r} at t = {t!r} s: expected a "
                        f"finite number in {port.unit} ({port.description}); the step was not taken"
                    )
        try:
            y = self.block.step_at(t) if self.timed else self.block.step_values(u, h)
        except Exception as exc:  # the FMI boundary: every Python error becomes a status + log
            self.failure = f"{type(exc).__name__}: {exc}"
            self.block = None
            return self._refuse(f"{name}: step at t = {t!r} s failed: {self.failure}")
        self.y = y  # a list the block made for this step (its output_values())
        self.time = t + h
        return True


# -- references pythonfmu releases once too often -------------------------------------------
#
# Two reference-counting bugs of pythonfmu 0.7's C++ wrapper (``PySlaveInstance.cpp``):
#
# - ``findClass`` runs for every instance: it executes the slave script again in the module's
#   dictionary and then releases that dictionary, which it only borrowed (``Py_DECREF`` of
#   ``PyModule_GetDict``): one reference lost per instance;
# - after a Python exception, ``handle_py_exception`` releases the class, the instance and its
#   log queue, and they are released again later (the destructor, ...): references lost per
#   instance that raised (an invalid parameter: ``fmi2Fatal`` by design), measured in
#   :func:`_pin_before_raising`.
#
# pythonfmu3 0.3 imports the slave module once (``PyImport_ImportModule``, no re-execution),
# so it has only the second bug: its ``handle_py_exception`` calls ``cleanPyObject``, which
# releases the class, the instance and the log queue, and the destructor calls it again.
#
# A script whose functions hold the dictionary and class survives a few instances by luck;
# the declarative script (one class, no functions) would lose its module on the first
# instance and its class on the second invalid one.  So each loss is paid for in advance:
# every execution of the class statement (the import and each re-execution) pins the
# module dictionary, and the adapter pins the class, instance and log queue before it
# raises to pythonfmu.  The price is a list entry per instance (a pointer), and an
# instance that raised is never freed.

#: References handed to pythonfmu's over-releases (see the comment above).
_PINNED: list[object] = []


def _pin_globals(cls: type) -> None:
    """Pin the module dictionary the class statement of ``cls`` runs in.

    The class statement's frame is the first caller whose globals are the class's module
    (``abc``'s ``ABCMeta.__new__`` runs in between).
    """
    frame = sys._getframe(1)
    while frame is not None and frame.f_globals.get("__name__") != cls.__module__:
        frame = frame.f_back
    if frame is not None:
        _PINNED.append(frame.f_globals)


def _pin_before_raising(slave: Any) -> None:
    """Pin what pythonfmu releases too often after an exception: class, instance, log queue.

    Measured on pythonfmu 0.7.0 (reference count against the referrers the garbage
    collector sees, after the instance is freed): for the one reference pythonfmu holds
    of each, the instance is released up to three times and its log queue up to four
    (more when the importer calls fmi2Terminate after the fatal status), so they are
    pinned two and three times; the class is pinned twice.  Pinning more than needed
    only keeps a failed instance alive.  pythonfmu3 0.3 releases each once more than it
    holds (see the comment above), which the same pins cover.
    """
    _PINNED.extend((type(slave), slave, slave.log_queue) * 2)
    _PINNED.append(slave.log_queue)


class CatalogueBlock:
    """An FMU of the block catalogue, for either FMI version.

    Each FMI version has its base ``CatalogueSlave(CatalogueBlock, <pythonfmu slave>)``
    with the class attribute :attr:`api` (:mod:`fmus._slave`, :mod:`fmus._slave3`); the
    FMU's class, named after the catalogue entry, derives from it.  That class gets the
    entry as :attr:`block`; each instance the entry's ``description`` and the default
    experiment (step :data:`components.catalogue.SAMPLE_PERIOD`, stop
    :data:`components.catalogue.DEFAULT_STOP_TIME`), which is where pythonfmu reads them,
    and declares its variables through a :class:`BlockAdapter`.
    """

    api: FmiApi
    block: BlockSpec

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if "api" in cls.__dict__:  # the base of an FMI version, not an FMU
            return
        _pin_globals(cls)
        cls.block = spec(cls.__name__)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.adapter = BlockAdapter(self, self.block, self.api)
        # instance attributes: pythonfmu3's constructor sets both to None on the instance
        self.description = self.block.description.replace("fmi2", self.api.prefix)
        if self.adapter.start:
            self.description += (f" Start values of {', '.join(self.adapter.start)} set by the "
                                 f"build, not the defaults: see resources/{START_FILE} (the "
                                 f"values and their origin).")
        self.default_experiment = self.api.default_experiment(
            start_time=0.0, stop_time=DEFAULT_STOP_TIME, step_size=SAMPLE_PERIOD)

    def exit_initialization_mode(self):
        self.adapter.initialize()

    def do_step(self, current_time, step_size):
        return self.adapter.do_step(current_time, step_size)

    def terminate(self):
        self.adapter.terminate()
