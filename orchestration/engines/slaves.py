"""Slaves the master steps: the slave protocol of DESIGN.md and its direct backend.

A slave has named, ordered inputs and outputs and the call order

``setup(parameters, start_time, step_size)`` -> ``initialize()`` ->
(``set_inputs(values)`` -> ``do_step(t, h)`` -> ``get_outputs()``)* -> ``terminate()``

(the vocabulary of libcosim: an *execution* steps *slaves*; FMI 2.0 co-simulation
has the same order).  Values are plain sequences of floats in port order, so the
master moves them by index and an FMU slave can pass them to FMI in one call.

This module holds the protocol and the *direct* backend: the ``components`` block
called in-process (:class:`DirectSlave`), or the same block of the compiled core
(:class:`NativeSlave`, :mod:`fmus.native.core`, bit for bit the same), which the master
then steps in one C loop (:mod:`orchestration.engines.native_loop`).

The FMU backend (:mod:`orchestration.engines.fmu_slave`) implements the same
protocol over ``fmpy.fmi2.FMU2Slave``.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol

from components.catalogue import UnknownBlockError, default_parameters, spec
from components.common.errors import ContouringError
from components.parameters import ParameterError, with_values

__all__ = ["DirectSlave", "NativeSlave", "ParameterWarning", "Slave", "SlaveError",
           "TableSlave", "UnknownBlockError", "block_maker", "check_parameters", "default_parameters",
           "memory_columns", "plays_run_table"]


class SlaveError(ContouringError, RuntimeError):
    """A slave failed during a step; the message names the slave, variable and time."""


class Slave(Protocol):
    """What the master needs of a slave (see the module docstring for the call order)."""

    name: str
    kind: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    sampled: bool

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        """Apply parameter values (flat names) before initialization."""

    def initialize(self) -> None:
        """Leave initialization: the initial outputs are available."""

    def set_inputs(self, values: Sequence[float]) -> None:
        """Inputs in ``input_names`` order for the coming step."""

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``."""

    def get_outputs(self) -> Sequence[float]:
        """Outputs in ``output_names`` order."""

    def terminate(self) -> None:
        """Release resources."""


#: A parameter set more than this factor away from its default (either way) is warned of:
#: ``Plant.M.x=1e30`` is a valid float but not a stage.
IMPLAUSIBLE_FACTOR = 1e6


#: Parameters the cost of a step is proportional to, by block kind: a value more than
#: :data:`COST_FACTOR` times the default is noted (``Plant.n_substeps=100000`` would make
#: 0.33 s of motion take hours).
COST_PARAMETERS = {"XYStage": ("n_substeps",)}
COST_FACTOR = 10


class ParameterWarning(UserWarning):
    """A parameter value is valid but far from anything the block was made for."""


def check_parameters(components: Iterable[Any], checked: set[Any] | None = None) -> None:
    """Check every component's parameters with its block's own checks, before any slave exists.

    The same checks run for every backend and engine (the direct blocks, the FMUs, an SSP),
    so a bad value is refused up front with one message instead of failing inside an FMU's
    initialization.  A value more than :data:`IMPLAUSIBLE_FACTOR` away from its default
    gives a :class:`ParameterWarning`, and so does one that makes a step cost more than
    :data:`COST_FACTOR` times the default (:data:`COST_PARAMETERS`).

    Parameters
    ----------
    components : iterable of orchestration.system.Component
        Anything with ``name``, ``kind`` and ``parameters``.
    checked : set, optional
        The components already checked with the same values (a sweep's thousands of
        points, most components alike in all): each is checked once, then kept here.

    Raises
    ------
    ParameterError
        Naming ``<component>.<parameter>`` and what was expected.
    """
    for comp in components:
        key = None if checked is None else (comp.name, comp.kind, tuple(sorted(comp.parameters.items())))
        if key is not None and key in checked:
            continue
        params_cls = spec(comp.kind).params
        defaults = default_parameters(comp.kind)
        # the block's parameters; an FMU's own (``sample_period``) are the FMU's to check
        own = {k: v for k, v in comp.parameters.items() if k in defaults}
        try:
            with_values(params_cls(), own)
        except ParameterError as exc:
            raise ParameterError(f"{comp.name} ({comp.kind}): {exc}") from exc
        for pname, value in own.items():
            default = defaults[pname]
            if (isinstance(value, bool) or not isinstance(value, float | int)
                    or isinstance(default, bool) or not isinstance(default, float | int)
                    or not default or not value or not math.isfinite(value)):
                continue
            ratio = abs(value / default)
            if pname in COST_PARAMETERS.get(comp.kind, ()) and ratio > COST_FACTOR:
                warnings.warn(
                    f"{comp.name}.{pname} = {value!r} is {ratio:.3g} times its default "
                    f"{default!r}: each step costs about {ratio:.3g} times as much, the run "
                    f"takes that much longer", ParameterWarning, stacklevel=2)
            if not 1 / IMPLAUSIBLE_FACTOR <= ratio <= IMPLAUSIBLE_FACTOR:
                warnings.warn(
                    f"{comp.name}.{pname} = {value!r} is {ratio:.3g} times its default "
                    f"{default!r}: check the value and its unit (SI)",
                    ParameterWarning, stacklevel=2)
        if key is not None:
            checked.add(key)


class DirectSlave:
    """A ``components`` block as a slave, called in-process (no FMI).

    Parameters
    ----------
    name : str
        Instance name in the system (``"Plant"``).
    kind : str
        Block kind, a name of the block catalogue (``"XYStage"``,
        :mod:`components.catalogue`).
    """

    def __init__(self, name: str, kind: str, make: Callable[..., Any] | None = None) -> None:
        self.name = name
        self.kind = kind
        self.spec = block = spec(kind)
        #: What builds the block from its parameters (``block(params[, columns])``): the
        #: catalogue's class, or its C on the core (:func:`block_maker`).
        self.make = make if make is not None else block.block
        self.sampled = block.sampled
        self.input_names = tuple(p.name for p in block.inputs)
        self.output_names = tuple(p.name for p in block.outputs)
        self.block = None
        self._u: Sequence[float] = (0.0,) * len(self.input_names)
        self._y: Sequence[float] = ()

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        self.block = self.make(with_values(self.spec.defaults(), parameters))

    def initialize(self) -> None:
        self._y = self.block.output_values()

    def set_inputs(self, values: Sequence[float]) -> None:
        self._u = values

    def do_step(self, t: float, h: float) -> None:
        try:
            self._y = self.block.step_values(self._u, h)
        except (ValueError, RuntimeError) as exc:
            raise SlaveError(f"{self.name} ({self.kind}) at t = {t:.6f} s: {exc}") from exc

    def get_outputs(self) -> Sequence[float]:
        return self._y

    def terminate(self) -> None:
        self.block = None


class TableSlave(DirectSlave):
    """A block that plays a table (:attr:`components.catalogue.BlockSpec.plays_table`)
    in-process, handed the run's table as its columns (no file between).

    Parameters
    ----------
    name, kind : str
        As :class:`DirectSlave`'s.
    columns : mapping
        The table's columns (:func:`memory_columns`), shared by the slaves of a run.
    """

    def __init__(self, name: str, kind: str, columns: Mapping[str, Sequence[float]],
                 make: Callable[..., Any] | None = None) -> None:
        super().__init__(name, kind, make)
        self.columns = columns

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        self.block = self.make(with_values(self.spec.defaults(), parameters), self.columns)


def direct_core() -> Any:
    """The loaded core where the direct backend runs on it (:func:`fmus.native.core.
    for_backend`: by default, not under ``CONTOURING_CORE=python``), else None: the choice
    that C giving the Python's (numpy's) own bits follows on every backend, since with it
    the result is the same either way (RepetitiveControl's C, :func:`block_maker`; the
    tuning's |S| peaks, :func:`orchestration.tuning.constraints.modal_reciprocals`)."""
    from fmus.native.core import for_backend

    return for_backend("direct")


def block_maker(kind: str) -> Callable[..., Any]:
    """What builds block ``kind`` as the catalogue's class does (``make(params[,
    columns])``) for the direct and the batch backend: a table block of the core
    (:data:`fmus.native.core.TABLE_BLOCKS`, RepetitiveControl's C) where the direct backend
    runs on the core (:func:`direct_core`), else the class.  The batch follows the direct
    backend's choice here, not its own: this C is the Python block's bits (its blocks of the
    core's loop are not, by the C library's ``exp``), so it is the same batch either way."""
    from fmus.native.core import TABLE_BLOCKS

    core = direct_core() if kind in TABLE_BLOCKS else None
    if core is None:
        return spec(kind).block
    return functools.partial(core.table_block, kind)


def plays_run_table(comp: Any) -> bool:
    """Component ``comp`` (``kind``, ``parameters``) plays the run's own table: its block
    plays a table and its table parameter is left empty, for the engine to hand the table
    over (in memory in-process, a file written once for an FMU); a table named is read
    from its file."""
    entry = spec(comp.kind)
    return entry.plays_table and not comp.parameters.get(entry.resource[0])


def memory_columns(table: Any, cache: dict[int, Any] | None = None) -> dict[str, list[float]]:
    """The columns of the reference table ``table`` (a :class:`~trajectory.table.ReferenceTable`)
    as a block that plays a table takes them in memory: lists of floats by name, the values
    its CSV round-trips exactly (``components.table`` writes and reads ``repr``), so a block
    built from them is bit for bit the block that reads the file.  With ``cache``, made once
    per table (by ``id``) across the calls that share it (the runs of a batch)."""
    if cache is not None and id(table) in cache:
        return cache[id(table)]
    columns = {name: table.data[name].tolist() for name in table.data.columns}
    if cache is not None:
        cache[id(table)] = columns
    return columns


class NativeSlave(DirectSlave):
    """A catalogue block of the compiled core as a slave (:mod:`fmus.native.core`): the
    direct backend's block in C, bit for bit.  Its parameters are the Python block's
    (checked by the dataclass first), flattened into the core's ``p``; ``p``, ``x`` and ``y``
    are ctypes arrays the master's C loop steps in place.

    Parameters
    ----------
    name, kind : str
        As :class:`DirectSlave`'s.
    block : fmus.native.core.NativeBlock
        The block of the loaded core.
    """

    def __init__(self, name: str, kind: str, block: Any) -> None:
        super().__init__(name, kind)
        self.block = block
        self.p = self.x = self.y = None

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        self.p = native_parameters(self.block, self.spec, parameters, step_size)

    def initialize(self) -> None:
        from fmus.native.core import BlockError

        try:
            self.x, self.y = self.block.init(self.p)
        except BlockError as exc:
            raise SlaveError(f"{self.name} ({self.kind}): {exc}") from exc

    def do_step(self, t: float, h: float) -> None:
        from fmus.native.core import BlockError

        try:
            self.block.step(self.p, self.x, self._u, t, h, self.y)
        except BlockError as exc:
            message = str(exc).removeprefix(f"{self.kind}: ")
            raise SlaveError(f"{self.name} ({self.kind}) at t = {t:.6f} s: {message}") from exc

    def get_outputs(self) -> Sequence[float]:
        return self.y[:]


def native_parameters(block: Any, entry: Any, parameters: Mapping[str, Any],
                      step_size: float) -> Any:
    """The core's ``p`` of a block for flat parameter values over the catalogue defaults
    (checked by the parameter dataclass, as :class:`DirectSlave`'s), the sample period the
    step for a fixed-step block."""
    from components.catalogue import SAMPLE_PERIOD_PARAMETER
    from components.parameters import flatten

    values = flatten(with_values(entry.defaults(), parameters))
    if entry.fixed_step:
        values[SAMPLE_PERIOD_PARAMETER] = step_size
    return block.parameters(values)
