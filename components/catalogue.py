"""The block catalogue: one entry per block of the paper's loop, everything else derived.

An entry (:class:`BlockSpec`) names a block and gives its class, its parameter dataclass,
its timing and its description; the ports come from the class (``INPUTS``/``OUTPUTS``,
:class:`components.ports.Port`, with units) and the parameters from the dataclass
(:func:`components.parameters.describe`).  From the catalogue come the FMUs (one per
entry, named after it: :mod:`fmus._adapter`), their model descriptions and
``docs/fmus.md`` (:func:`variables`), the master's direct slaves and the recorder's
timing (``orchestration.engines.slaves``), and the kinds a system description may name.

Timing (the semantics of ``doStep(t, h)``, written into each model description):

- ``continuous`` (the plant): any ``h > 0``; the inputs set before the step are held
  over it and the outputs after the step are the state at ``t + h``;
- ``sampled`` (controllers, reference): the outputs are computed from the inputs at
  ``t`` and held over ``[t, t + h)`` (zero-order hold).  A *fixed-step* sampled block
  (the discrete controllers) accepts only ``h`` equal to its parameter
  :data:`SAMPLE_PERIOD_PARAMETER` (default :data:`SAMPLE_PERIOD`).

Standard library only (vendored into every FMU with the rest of ``components``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from components.block import State, StateError
from components.common.errors import ContouringError
from components.contour import ContourParams, SlidingModeContour
from components.crosscoupled import CrossCoupledContour, CrossCoupledParams
from components.dob import AccelerationDOB, DOBParams
from components.learning import RepetitiveControl, RepetitiveParams
from components.parameters import describe
from components.polar import PolarContour, PolarParams
from components.polar import check_reference as check_polar_reference
from components.ports import Port
from components.reference import ReferenceParams, ReferencePlayer
from components.roles import CONTOUR, CONTROLLER, PLANT, REFERENCE, RoleError, misfit, role
from components.stage import StageParams, XYStage, check_travel
from components.table import FILE_NAME, SAMPLE_PERIOD
from components.taskframe import TaskFrameContour, TaskFrameParams
from components.values import KINDS
from components.variablegain import VariableGainCrossCoupled

__all__ = ["CATALOGUE", "DEFAULT_STOP_TIME", "NAMES", "SAMPLE_PERIOD", "BlockSpec",
           "UnknownBlockError", "Variable", "default_parameters", "fill", "for_role", "spec",
           "variables"]

#: Name of the sample-period parameter of the fixed-step blocks.
SAMPLE_PERIOD_PARAMETER = "sample_period"
#: Stop time of the FMUs' default experiment [s] (the player's: its table's end).
DEFAULT_STOP_TIME = 0.1
CONTINUOUS = "continuous"
SAMPLED = "sampled"
#: What doStep does in a contour controller (each a sampled, fixed-step block).
_CONTOUR_BEHAVIOUR = (
    "Sampled controller: doStep(t, h) computes the contour current and error estimates from "
    "the inputs at t and holds them over [t, t+h) (zero-order hold, no direct feedthrough).")
_ERRORS = "a NaN input or an error inside the model makes doStep return fmi2Discard with the " \
          "reason logged at status error."


class UnknownBlockError(ContouringError, ValueError):
    """A block name that is not in the catalogue; the message lists the known ones."""


@dataclass(frozen=True)
class Variable:
    """One FMI variable of a block's FMU, as the model description and the docs list it."""

    name: str
    causality: str
    type: str
    unit: str
    start: Any
    description: str

    @property
    def start_text(self) -> str:
        """``start`` as the model description writes it (pythonfmu's formatting)."""
        if self.start is None:
            return ""
        if self.type == "Real":
            return f"{self.start:.16g}"
        if self.type == "Boolean":
            return str(self.start).lower()
        return str(self.start)


#: Each parameter dataclass's defaults, made once (:meth:`BlockSpec.defaults`).
_DEFAULTS: dict[type, Any] = {}


@dataclass(frozen=True)
class BlockSpec:
    """One block of the catalogue.

    Parameters
    ----------
    name : str
        Block (and FMU, and system ``kind``) name, ``"XYStage"``.
    block : type
        The ``components`` class: ``INPUTS``, ``OUTPUTS``, ``output_values()``,
        ``step_values(u, h)`` (and ``step_at(t)`` if ``timed``).
    params : type
        Its frozen parameter dataclass (defaults: Table 1).
    timing : {"continuous", "sampled"}
        See the module docstring.
    summary : str
        What the block is, with the paper's equations.
    behaviour : str
        What ``doStep(t, h)`` does, for the description.
    fixed_step : bool
        Accepts only ``h`` = the parameter :data:`SAMPLE_PERIOD_PARAMETER`.
    timed : bool
        Samples a function of time: stepped with ``step_at(t)``.
    resource : tuple of str, optional
        ``(parameter, file)``: the parameter, left empty in an FMU, names that file in the
        FMU's ``resources/`` (the table the build puts there).  A block with one plays a
        table (:attr:`plays_table`): its class also takes the table's columns in memory
        (``block(params, columns)``, :func:`components.reference.played_columns`).
    roles : tuple of str
        The roles of the loop (:mod:`components.roles`) the block can fill; its ports must
        fit each (:func:`fill` checks).
    linear : callable, optional
        ``linear(params)``: whether the law is linear with these parameters
        (:meth:`is_linear`); none: always.
    check_reference : callable, optional
        ``check_reference(columns, params)``: the block's check of a reference path before
        any run, on every backend (``columns``: the table's columns by name, SI; ``params``
        an instance of :attr:`params`); raises :class:`~components.parameters.ParameterError`
        naming the problem (the stage: a path beyond its travel).
    fmu : bool
        The block is built as an FMU (:data:`fmus.FMU_NAMES`); ``False`` for a block that
        runs on the direct backend only (none today).
    native : bool
        The compiled core steps it too (``fmus/native/core/<block>.c``, over the layout
        :attr:`state` gives it: ``fmus/native/layout.py``).
    state : components.block.State, optional
        The block's declared state (names, units, which elements are memory, which the
        outputs are, the faults a step stops with): the one declaration the scalar and
        the array adapters (:class:`components.block.Block`), the native layout and the
        linearization read.  Default: the class's law's (``block.STATE``); none for a
        block that is not a :class:`~components.block.Block` (the players, whose memory
        is their table).
    """

    name: str
    block: type
    params: type
    timing: str
    summary: str
    behaviour: str
    fixed_step: bool = False
    timed: bool = False
    resource: tuple[str, str] | None = None
    roles: tuple[str, ...] = ()
    check_reference: Callable[[Mapping[str, Sequence[float]], Any], None] | None = None
    linear: Callable[[Any], bool] | None = None
    fmu: bool = True
    native: bool = False
    state: State | None = None

    def __post_init__(self) -> None:
        if self.state is None and isinstance(getattr(self.block, "STATE", None), State):
            object.__setattr__(self, "state", self.block.STATE)
        if self.state is not None and self.state is not getattr(self.block, "STATE", None):
            raise StateError(f"{self.name}: the entry's state must be the law's (block.STATE)")

    def is_linear(self, params: Any) -> bool:
        """The block's law is linear on a straight line at constant feed (friction and
        quantization aside) with these parameters, so the loop has a linearization there
        (``linear(params)``; no predicate: linear).  ``docs/tuning.md`` (a)."""
        return True if self.linear is None else bool(self.linear(params))

    @property
    def plays_table(self) -> bool:
        """The block plays a reference table (the player, the repetitive controller): the
        one fact the FMU builds (the table in ``resources/``) and the engines (the table
        handed over in memory) read."""
        return self.resource is not None

    @property
    def sampled(self) -> bool:
        """Outputs after a step belong to its start time (sampled) or end (continuous)."""
        return self.timing == SAMPLED

    @property
    def inputs(self) -> tuple[Port, ...]:
        return tuple(self.block.INPUTS)

    @property
    def outputs(self) -> tuple[Port, ...]:
        return tuple(self.block.OUTPUTS)

    def defaults(self) -> Any:
        """The default parameters (an instance of :attr:`params`; made once: the parameter
        dataclasses are frozen)."""
        made = _DEFAULTS.get(self.params)
        if made is None:
            made = _DEFAULTS[self.params] = self.params()
        return made

    @property
    def description(self) -> str:
        """The FMU's description: summary, timing, refusals."""
        if self.fixed_step:
            rule = (f"Fixed step: h must equal the parameter {SAMPLE_PERIOD_PARAMETER} (default "
                    f"{SAMPLE_PERIOD:g} s); any other step, {_ERRORS}")
        else:
            rule = f"Accepts any step h > 0; {_ERRORS}"
        return f"{self.summary}, SI units. {self.behaviour} {rule}"


def contour_entry(name: str, block: type, params: type, summary: str,
                  native: bool = True, **extra: Any) -> BlockSpec:
    """The catalogue entry of a block of the contour role: sampled, fixed-step, with the
    contour blocks' behaviour text (``native``: the compiled core has its C law; ``extra``:
    ``check_reference``, ``linear``, ...)."""
    return BlockSpec(name, block, params, SAMPLED, summary, _CONTOUR_BEHAVIOUR,
                     fixed_step=True, roles=(CONTOUR,), native=native, **extra)


CATALOGUE: dict[str, BlockSpec] = {spec.name: spec for spec in (
    BlockSpec(
        "XYStage", XYStage, StageParams, CONTINUOUS,
        "XY linear-motor stage, Eq. 18 (plant of Fig. 4)",
        "Continuous: doStep(t, h) integrates the dynamics over [t, t+h] with the input current "
        "held at its value at t (closed-form constant-force update, exact without friction; the "
        "LuGre friction with n_substeps fixed sub-steps per step); the outputs after the step are "
        "the state at t+h.",
        roles=(PLANT,), check_reference=check_travel, native=True,
    ),
    BlockSpec(
        "AccelerationDOB", AccelerationDOB, DOBParams, SAMPLED,
        "Acceleration controller with disturbance observer, Eqs. 19-23 and 29",
        "Sampled controller: doStep(t, h) computes the output current from the inputs at t and "
        "holds it over [t, t+h) (zero-order hold, no direct feedthrough).",
        fixed_step=True, roles=(CONTROLLER,), native=True,
    ),
    contour_entry(
        "SlidingModeContour", SlidingModeContour, ContourParams,
        "Sliding-mode contour controller, Eqs. 15 and 24-28",
        linear=lambda p: p.alpha == 1.0 or not p.enabled,  # Eq. 27's |s|^alpha
    ),
    contour_entry(
        "CrossCoupledContour", CrossCoupledContour, CrossCoupledParams,
        "Cross-coupled contour controller of Koren (1980, the paper's ref. [4]): a PID on "
        "eps = -sin(theta) e_x + cos(theta) e_y, distributed back with the same coefficients",
    ),
    contour_entry(
        "VariableGainCrossCoupled", VariableGainCrossCoupled, CrossCoupledParams,
        "Variable-gain cross-coupled contour controller of Koren and Lo (1991): the "
        "cross-coupled law with the curvature terms, the curvature from v_ref and a_ref",
    ),
    contour_entry(
        "TaskFrameContour", TaskFrameContour, TaskFrameParams,
        "Task-frame contour controller after the paper's refs. [9], [10]: a PID on each of "
        "e_n, e_t (Eq. 24) with a curvature feed-forward",
    ),
    contour_entry(
        "PolarContour", PolarContour, PolarParams,
        "Polar contour controller after the paper's ref. [11]: a PID on the radial error "
        "r - R about a given centre (circles only)",
        check_reference=check_polar_reference,
        linear=lambda p: not p.enabled,  # a radial loop about a centre: no line to linearize on
    ),
    BlockSpec(
        "TrajectoryReference", ReferencePlayer, ReferenceParams, SAMPLED,
        "Reference trajectory player (Section 3.3)",
        f"Plays the table in resources/{FILE_NAME} (CSV, columns t, s, q_ref.*, v_ref.*, a_ref.*; "
        "t from 0 s, uniform) unless the "
        "parameter table names another file. Sampled source: doStep(t, h) outputs row "
        "k = round(t/Ts) of the table (Ts its sample period) with the velocity v_ahead and the "
        "acceleration a_ahead rows ahead (the paper's look-ahead, 1 and 2 by default, 0 switches "
        "it off), held over [t, t+h); the last row is held past the end.",
        timed=True, resource=("table", FILE_NAME), roles=(REFERENCE,),
    ),
    BlockSpec(
        "RepetitiveControl", RepetitiveControl, RepetitiveParams, SAMPLED,
        "Repetitive controller (docs/learning.md): the reference player with a lap memory "
        "that learns a position correction over the laps (gain, lead, zero-phase binomial Q)",
        "Sampled source with memory: doStep(t, h) records the error q - q_ref of sample "
        "k = n (the step counter) and outputs row k of the table plus the correction learned "
        "from the previous lap (its derivatives with the look-ahead v_ahead, a_ahead), held "
        "over [t, t+h).",
        resource=("table", FILE_NAME), roles=(REFERENCE,), linear=lambda p: False,
    ),
)}
#: The block names, in the order the FMUs are built and documented.
NAMES = tuple(CATALOGUE)
def spec(name: str) -> BlockSpec:
    """The catalogue entry of block ``name``.

    Raises
    ------
    UnknownBlockError
        If there is none, listing the known names.
    """
    try:
        return CATALOGUE[name]
    except KeyError:
        raise UnknownBlockError(f"unknown block kind {name!r}; known: {sorted(CATALOGUE)}") from None


def fill(role_name: str, name: str) -> BlockSpec:
    """The entry of block ``name``, checked to fit the role ``role_name``.

    Raises
    ------
    UnknownBlockError
        For a block not in the catalogue.
    RoleError
        For an unknown role, or a block that does not fit it: the message names the
        missing or mismatched ports (name and unit), or the roles the block can fill.
    """
    r = role(role_name)
    block = spec(name)
    problems = misfit(r, block.inputs, block.outputs)
    if problems:
        raise RoleError(f"block {name} cannot fill the role {r.name}: {'; '.join(problems)}")
    if r.name not in block.roles:
        raise RoleError(f"block {name} does not declare the role {r.name} (its roles: "
                        f"{', '.join(block.roles) or 'none'}); blocks for {r.name}: "
                        f"{', '.join(for_role(r.name)) or 'none'}")
    return block


def for_role(role_name: str) -> tuple[str, ...]:
    """The names of the blocks that can fill role ``role_name``, in catalogue order."""
    return tuple(name for name, entry in CATALOGUE.items() if role_name in entry.roles)


_DEFAULT_PARAMETERS: dict[str, dict[str, Any]] = {}


def default_parameters(name: str) -> dict[str, Any]:
    """The flat parameter names and default values of block ``name`` (``{"M.x": 0.3, ...}``).

    Described once per block (a batch of 10,000 runs asks for them 50,000 times); each
    call returns a fresh dict.
    """
    if name not in _DEFAULT_PARAMETERS:
        _DEFAULT_PARAMETERS[name] = {p.name: p.default for p in describe(spec(name).defaults())}
    return dict(_DEFAULT_PARAMETERS[name])


#: Python type -> FMI 2.0 variable type: the value kinds of the codec (:data:`components.values.KINDS`).
_FMI_TYPES = {python_type: kind for kind, python_type in KINDS.items()}


def variables(block: BlockSpec) -> list[Variable]:
    """The FMI variables of a block's FMU in declaration order: inputs, outputs, parameters.

    Inputs start at 0; parameters at their defaults, a choice parameter's description
    lists the choices; a fixed-step block adds :data:`SAMPLE_PERIOD_PARAMETER`.

    Raises
    ------
    TypeError
        For a parameter type FMI 2.0 has no variable for.
    """
    out = [Variable(p.name, "input", "Real", p.unit, 0.0, p.description) for p in block.inputs]
    out += [Variable(p.name, "output", "Real", p.unit, None, p.description) for p in block.outputs]
    for info in describe(block.defaults()):
        if info.type not in _FMI_TYPES:
            raise TypeError(f"parameter {info.name!r} has unsupported type {info.type.__name__}")
        description = info.description
        if info.choices:
            description = f"{description} (one of: {', '.join(map(str, info.choices))})"
        fmi_type = _FMI_TYPES[info.type]
        unit = info.unit if fmi_type == "Real" else ""
        out.append(Variable(info.name, "parameter", fmi_type, unit, info.default, description))
    if block.fixed_step:
        out.append(Variable(
            SAMPLE_PERIOD_PARAMETER, "parameter", "Real", "s", SAMPLE_PERIOD,
            "sample period of the controller: the only communication step size doStep accepts",
        ))
    return out
