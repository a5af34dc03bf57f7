"""Runtime shared by the FMU slave scripts: ports and parameters declared from a block.

Each slave script (``fmus/XYStage.py`` ...) is a :class:`pythonfmu.Fmi2Slave` whose
``__init__`` creates a :class:`BlockAdapter` for its ``components`` block.  The adapter
declares every FMI variable from the block itself -- inputs and outputs from the
block's ``INPUTS``/``OUTPUTS`` (:class:`components.ports.Port`), parameters from
:func:`components.parameters.describe` of the block's default parameters (Table 1) --
so nothing is written twice, and delegates every computation to the block.

Semantics of ``doStep(t, h)`` (also written into each model description):

- *continuous* block (the plant): any ``h > 0``; the inputs set before the step are held
  over it and the outputs after the step are the state at ``t + h``;
- *sampled* block (controllers, reference): the outputs are computed from the inputs at
  ``t`` and held over ``[t, t + h)`` (zero-order hold);
- *fixed-step* block (the discrete controllers): ``h`` must equal the parameter
  ``sample_period`` (default 1e-4 s, 10 kHz as in the paper); another step is refused.

Errors: a refused step (wrong ``h``, an input that is NaN or infinite) or a Python
exception inside the block is logged with status *error* and ``doStep`` returns
``False``, which pythonfmu reports to the importer as ``fmi2Discard``; the instance stays
alive so the importer can read the log and terminate it.  A non-finite input is refused
before the block is touched (the state is unchanged); after an exception inside the
block its state may be part-way through the step, so every later step is refused too.
Invalid parameters are logged and raise in ``exitInitializationMode`` (``fmi2Fatal``).

This module is bundled into every FMU (under a content-tagged package name, see
``fmus/build.py``) and needs nothing beyond the standard library, pythonfmu (bundled by
its builder) and ``components``.
"""

from __future__ import annotations

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from components.parameters import ParameterError, describe, with_values

#: Default sample period of the discrete controllers [s] (10 kHz control loop, Section 5).
SAMPLE_PERIOD = 1.0e-4
#: Name of the sample-period parameter of fixed-step FMUs (the build keys on it).
SAMPLE_PERIOD_PARAMETER = "sample_period"
#: Relative tolerance on ``h == sample_period``.
STEP_TOLERANCE = 1.0e-9


class UnitReal(Real):
    """A pythonfmu :class:`~pythonfmu.Real` that writes its SI ``unit`` into the XML."""

    def __init__(self, name: str, unit: str, **kwargs: object) -> None:
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return node


class BlockAdapter:
    """Declares a block's FMI variables on ``slave`` and steps the block.

    Parameters
    ----------
    slave : pythonfmu.Fmi2Slave
        The FMU instance being constructed.
    block_cls : type
        A ``components`` block (``INPUTS``, ``OUTPUTS``, ``output_values()``,
        ``step_values(u, h)``).
    params : dataclass instance
        The block's default parameters; their flat names become FMI parameters.
    sampled : bool
        Outputs computed at ``t`` and held over the step (variability ``discrete``).
    fixed_step : bool
        Refuse a step other than the ``sample_period`` parameter.
    timed : bool
        The block samples a function of time: step it with ``block.step_at(t)``.
    prepare : callable, optional
        ``values -> values`` applied to the flat parameter values before the block is
        built (e.g. to resolve a file in the FMU's ``resources/``).
    """

    def __init__(
        self,
        slave,
        block_cls: type,
        params: object,
        *,
        sampled: bool,
        fixed_step: bool = False,
        timed: bool = False,
        prepare=None,
    ) -> None:
        self.slave = slave
        self.block_cls = block_cls
        self.defaults = params
        self.sampled = sampled
        self.fixed_step = fixed_step
        self.timed = timed
        self.prepare = prepare
        self.inputs = tuple(block_cls.INPUTS)
        self.outputs = tuple(block_cls.OUTPUTS)
        self.u = [0.0] * len(self.inputs)
        self.y = [0.0] * len(self.outputs)
        self.values: dict[str, object] = {}
        self.block = None
        self.initialized = False
        self.failure: str | None = None
        self.sample_period = SAMPLE_PERIOD
        self._declare()

    # -- declaration ---------------------------------------------------------------------

    def _declare(self) -> None:
        slave = self.slave
        for i, port in enumerate(self.inputs):
            slave.register_variable(UnitReal(
                port.name, port.unit, causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous, description=port.description,
                start=0.0, getter=lambda i=i: self.u[i], setter=lambda v, i=i: self._set_input(i, v),
            ))
        variability = Fmi2Variability.discrete if self.sampled else Fmi2Variability.continuous
        for i, port in enumerate(self.outputs):
            slave.register_variable(UnitReal(
                port.name, port.unit, causality=Fmi2Causality.output, variability=variability,
                description=port.description, getter=lambda i=i: self._output(i),
            ))
        for info in describe(self.defaults):
            self.values[info.name] = info.default
            description = info.description
            if info.choices:
                description = f"{description} (one of: {', '.join(map(str, info.choices))})"
            kwargs = {
                "causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed,
                "description": description,
                "getter": lambda n=info.name: self.values[n],
                "setter": lambda v, n=info.name: self._set_parameter(n, v),
            }
            if info.type is bool:
                var = Boolean(info.name, **kwargs)
            elif info.type is int:
                var = Integer(info.name, **kwargs)
            elif info.type is float:
                var = UnitReal(info.name, info.unit, **kwargs)
            elif info.type is str:
                var = String(info.name, **kwargs)
            else:
                raise TypeError(f"parameter {info.name!r} has unsupported type {info.type.__name__}")
            slave.register_variable(var)
        if self.fixed_step:
            slave.register_variable(UnitReal(
                SAMPLE_PERIOD_PARAMETER, "s", causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                description="sample period of the controller: the only communication step "
                            "size doStep accepts",
                getter=lambda: self.sample_period, setter=self._set_sample_period,
            ))

    # -- variable access -----------------------------------------------------------------

    def _set_input(self, i: int, value: float) -> None:
        self.u[i] = value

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
                       f"fmi2ExitInitializationMode")
            self.slave.log(message, Fmi2Status.error)
            raise ParameterError(message)

    # -- life cycle ----------------------------------------------------------------------

    def _build(self) -> None:
        values = dict(self.values)
        if self.prepare is not None:
            values = self.prepare(values)
        try:
            if self.fixed_step and not (
                isinstance(self.sample_period, float) and math.isfinite(self.sample_period)
                and self.sample_period > 0.0
            ):
                raise ParameterError(f"parameter {SAMPLE_PERIOD_PARAMETER!r} must be a positive "
                                     f"number of seconds, got {self.sample_period!r}")
            self.block = self.block_cls(with_values(self.defaults, values))
        except (ValueError, TypeError, OSError) as exc:
            self.slave.log(f"{self.slave.modelName}: invalid parameters: {exc}", Fmi2Status.error)
            raise
        self.y = list(self.block.output_values())

    def initialize(self) -> None:
        """``fmi2ExitInitializationMode``: build the block from the parameter values."""
        self._build()
        self.initialized = True

    def terminate(self) -> None:
        """``fmi2Terminate``: drop the block."""
        self.block = None

    def _refuse(self, message: str) -> bool:
        self.slave.log(message, Fmi2Status.error)
        return False

    def do_step(self, t: float, h: float) -> bool:
        """``fmi2DoStep``: one step of the block; ``False`` (fmi2Discard) when refused."""
        name = self.slave.modelName
        if self.failure is not None:
            return self._refuse(f"{name}: step at t = {t!r} s refused: the instance stopped "
                                f"after an earlier error ({self.failure}); instantiate it again")
        if self.block is None:
            return self._refuse(f"{name}: doStep called before fmi2ExitInitializationMode")
        if self.fixed_step and abs(h - self.sample_period) > STEP_TOLERANCE * self.sample_period:
            return self._refuse(
                f"{name}: communication step size h = {h!r} s refused at t = {t!r} s: this sampled "
                f"controller runs only at its sample period {self.sample_period!r} s (parameter "
                f"{SAMPLE_PERIOD_PARAMETER!r}); step with h = {SAMPLE_PERIOD_PARAMETER}"
            )
        u = self.u
        for i, value in enumerate(u):
            if not math.isfinite(value):
                port = self.inputs[i]
                return self._refuse(
                    f"{name}: input {port.name!r} is {value!r} at t = {t!r} s: expected a finite "
                    f"number in {port.unit} ({port.description}); the step was not taken"
                )
        try:
            y = self.block.step_at(t) if self.timed else self.block.step_values(u, h)
        except Exception as exc:  # the FMI boundary: every Python error becomes a status + log
            self.failure = f"{type(exc).__name__}: {exc}"
            self.block = None
            return self._refuse(f"{name}: step at t = {t!r} s failed: {self.failure}")
        self.y = list(y)
        return True
