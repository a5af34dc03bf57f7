"""The structure of a sweep file, as pydantic models.

:func:`read_structure` checks the keys of every table (no unknown key, ``extra="forbid"``),
the type of every value and the kind of every ``[vary]`` entry (a discriminated union:
a list of values, ``values``, ``factors``, a ``start``/``stop`` range, ``uniform`` or
``loguniform``), and turns pydantic's first error into a :class:`SweepError` that names
the entry and what was expected. What depends on the project (known parameters,
experiments, files, the blocks' own checks) is the semantic pass of
:mod:`orchestration.sweep.spec`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    Tag,
    ValidationError,
    create_model,
)

from components.catalogue import SAMPLE_PERIOD
from components.common.errors import ContouringError
from components.dob import FEEDBACK_FORMS
from orchestration.experiments import CONTROLLERS
from orchestration.run import BACKENDS
from orchestration.system import EXECUTION_MODES, GAUSS_SEIDEL

#: Trajectory fields an axis may vary (see :class:`trajectory.pipeline.ReferenceParameters`).
TRAJECTORY_FIELDS = {"feed": "m/s", "size": "m", "harmonics": "1", "laps": "1",
                     "max_accel": "m/s2", "max_jerk": "m/s3"}
COMBINE_MODES = ("grid", "one-at-a-time")
#: The keys that say which kind a ``[vary]`` table is, in the order they are looked for.
AXIS_KINDS = ("values", "factors", "start", "uniform", "loguniform")


class SweepError(ContouringError, ValueError):
    """A sweep file or sweep run is invalid; the message names the entry (and, in
    ``parameters``, the parameters of :func:`~orchestration.sweep.run_sweep` it names)."""


def _scalar(value: Any) -> Any:
    if isinstance(value, bool | int | float | str):
        return value
    raise ValueError("a number, true/false or a string")


def _number(value: Any) -> int | float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError("not a number")
    if not math.isfinite(value):
        raise ValueError("not finite")
    return value


Scalar = Annotated[Any, AfterValidator(_scalar)]
Number = Annotated[Any, AfterValidator(_number)]
Names = Annotated[list[StrictStr], BeforeValidator(lambda v: [v] if isinstance(v, str) else v)]


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Head(_Table):
    """``[sweep]``."""

    name: StrictStr = "sweep"
    description: StrictStr = ""
    controllers: Names = Field(default_factory=lambda: list(CONTROLLERS))
    contour: Names | None = None  # the contour role's block(s): a list is an axis over blocks
    learn: StrictStr | None = None  # the Reference role's learning block (--learn), every run
    gains: StrictStr | None = None  # a gains file of `contouring tune` or a block's name
    backend: Literal[(*BACKENDS, "batch")] = "fmi"  # batch: orchestration.engines.batch
    order: Literal[EXECUTION_MODES] = GAUSS_SEIDEL
    feedback: Literal[FEEDBACK_FORMS] = FEEDBACK_FORMS[0]
    combine: Literal[COMBINE_MODES] = "grid"
    samples: Annotated[StrictInt, Field(ge=0)] = 0
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    timeseries: StrictBool = False
    step_size: Annotated[Number, AfterValidator(lambda v: _positive(v, "seconds"))] = SAMPLE_PERIOD


def _positive(value: int | float, unit: str) -> int | float:
    if value <= 0:
        raise ValueError(f"a positive number of {unit}")
    return value


#: ``[trajectory]``: fixed trajectory fields, checked by the trajectory pipeline itself.
Trajectory = create_model("Trajectory", __base__=_Table,
                          **dict.fromkeys(TRAJECTORY_FIELDS, (Any, None)))


class BaseCase(Trajectory):
    """One ``[[base]]``: exactly one of experiment, image, reference (semantic pass)."""

    experiment: StrictStr | None = None
    image: StrictStr | None = None
    reference: StrictStr | None = None
    name: StrictStr | None = None


class _Axis(_Table):
    parameters: Names | None = None


class ValuesAxis(_Axis):
    """``[vary] key = [...]`` or ``{ values = [...] }``."""

    values: list[Scalar]


class FactorsAxis(_Axis):
    """``{ factors = [...] }``: multiply each target's nominal value."""

    factors: list[Number]


class RangeAxis(_Axis):
    """``{ start, stop, num | step, spacing }``."""

    start: Number
    stop: Number
    num: StrictInt | None = None
    step: Number | None = None
    spacing: Literal["linear", "log"] = "linear"


class UniformAxis(_Axis):
    """``{ uniform = [low, high] }``."""

    uniform: tuple[Number, Number]


class LogUniformAxis(_Axis):
    """``{ loguniform = [low, high] }``."""

    loguniform: tuple[Number, Number]


AXIS_MODELS: dict[str, type[_Axis]] = {"values": ValuesAxis, "factors": FactorsAxis, "start": RangeAxis,
                                       "uniform": UniformAxis, "loguniform": LogUniformAxis}


def _axis_kind(spec: Any) -> str | None:
    if isinstance(spec, list):
        return "values"
    if isinstance(spec, Mapping):
        kinds = [k for k in AXIS_KINDS if k in spec]
        return kinds[0] if len(kinds) == 1 else None
    return None


AxisSpec = Annotated[
    Annotated[ValuesAxis, Tag("values")] | Annotated[FactorsAxis, Tag("factors")]
    | Annotated[RangeAxis, Tag("start")] | Annotated[UniformAxis, Tag("uniform")]
    | Annotated[LogUniformAxis, Tag("loguniform")],
    Discriminator(_axis_kind),
    BeforeValidator(lambda v: {"values": v} if isinstance(v, list) else v),
]


class SweepFile(_Table):
    """The whole file."""

    sweep: Head = Field(default_factory=Head)
    base: Annotated[list[BaseCase] | None,
                    BeforeValidator(lambda v: [v] if isinstance(v, Mapping) else v)] = None
    trajectory: Trajectory = Field(default_factory=Trajectory)
    parameters: dict[StrictStr, Any] = Field(default_factory=dict)
    vary: dict[StrictStr, AxisSpec] = Field(default_factory=dict)


_SECTIONS: dict[str, type[BaseModel]] = {"sweep": Head, "trajectory": Trajectory, "base": BaseCase}


def read_structure(data: Any) -> SweepFile:
    """``data`` (the parsed TOML) as a :class:`SweepFile`.

    Raises
    ------
    SweepError
        Naming the first entry with an unknown key, a value of the wrong type or a
        ``[vary]`` entry of no kind, and what was expected.
    """
    try:
        return SweepFile.model_validate(data)
    except ValidationError as exc:
        raise SweepError(_message(exc.errors()[0])) from None


def _message(error: Mapping[str, Any]) -> str:
    """One pydantic error as the sweep file's reader says it."""
    loc, kind, value = list(error["loc"]), error["type"], error.get("input")
    text = error["msg"].removeprefix("Value error, ").replace("Input should be ", "expected ", 1)
    if kind == "literal_error":
        text = f"choose one of {error['ctx']['expected']}"
    if not loc:
        return f"the sweep file must be a table of tables, got {value!r}"
    section = loc.pop(0)
    if section == "vary" and loc:
        key = loc.pop(0)
        where = f"[vary] {key!r}"
        tag = loc.pop(0) if loc else None
        if kind.startswith("union_tag"):
            if not isinstance(value, Mapping | list):
                return f"{where} must be a list of values or a table, got {value!r}"
            return (f"{where}: give exactly one of values, factors, start/stop (with num or step), "
                    f"uniform, loguniform; got {[k for k in AXIS_KINDS if k in value] or sorted(value)}")
        known = AXIS_MODELS[tag].model_fields if tag in AXIS_MODELS else {}
    elif section == "base" and loc and isinstance(loc[0], int):
        where, known = f"[[base]] #{loc.pop(0) + 1}", BaseCase.model_fields
    elif section == "parameters" and loc:
        return f'[parameters] "{loc[0]}": bad value {value!r} ({text})'
    else:
        where = "the sweep file" if section not in SweepFile.model_fields else \
            ("[[base]]" if section == "base" else f"[{section}]")
        known = _SECTIONS[section].model_fields if section in _SECTIONS else SweepFile.model_fields
        if kind == "extra_forbidden" and section not in SweepFile.model_fields:
            return f"the sweep file: unknown key {section!r}; known: {sorted(SweepFile.model_fields)}"
    field = "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else str(p)) for i, p in enumerate(loc))
    if kind == "extra_forbidden":
        return f"{where}: unknown key {loc[-1]!r}; known: {sorted(known)}"
    if kind == "too_long" and field in ("uniform", "loguniform"):
        return f"{where}: {field} must be [low, high], got {value!r}"
    if kind == "missing" and loc and isinstance(loc[-1], int):  # a [low, high] pair cut short
        return f"{where}: {field.rsplit('[', 1)[0]} must be [low, high], got {value!r}"
    if kind == "missing":
        return f"{where}: missing key {field!r}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"{where}{' ' + field if field else ''} must be a table, got {value!r}"
    if where.startswith("[vary]"):
        return f"{where}: bad value {field} = {value!r} ({text})"
    return f"{where}{' ' + field if field else ''}: bad value {value!r} ({text})"
