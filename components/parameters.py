"""Parameter dataclasses shared by every block: units, descriptions, validation, flat names.

A block's parameters are a frozen dataclass whose fields carry their unit and description
in ``metadata``.  Per-axis parameters live in a nested dataclass per axis (fields ``x`` and
``y``); their flat names, as the FMUs and the system description use them, are
``"<field>.<axis>"`` (``"M.x"``, ``"Kp.y"``), the structured names of DESIGN.md.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterator, Mapping
from typing import Any

from components.common.errors import ContouringError
from components.values import ValueTextError, kind_of, to_value


class ParameterError(ContouringError, ValueError):
    """A block parameter has a value outside its domain; the message names it."""


class SignalError(ContouringError, ValueError):
    """An input signal of a block is not a finite number; the message names the port."""


def param(default: Any, unit: str = "1", description: str = "", **checks: Any) -> Any:
    """A dataclass field with its unit, description and domain checks in ``metadata``.

    ``checks`` may hold ``positive=True``, ``nonnegative=True`` or ``choices=(...)``.
    """
    return dataclasses.field(
        default=default, metadata={"unit": unit, "description": description, **checks}
    )


def validate(obj: Any, prefix: str = "") -> None:
    """Check every field of a parameter dataclass against its metadata.

    Raises
    ------
    ParameterError
        Naming the parameter (with its flat name) and what was expected.
    """
    for name, rule in _rules(type(obj)):
        _check(rule, getattr(obj, name), f"{prefix}{name}")


def check_value(f: dataclasses.Field, value: Any, name: str) -> None:
    """Check one value of field ``f`` against its metadata; errors call it ``name``."""
    _check(_rule(f.metadata), value, name)


#: A field's checks: its choices (or None), whether it must be > 0, whether >= 0.
_Rule = tuple[Any, bool, bool]


def _rule(meta: Mapping[str, Any]) -> _Rule:
    return meta.get("choices"), bool(meta.get("positive")), bool(meta.get("nonnegative"))


@functools.cache
def _rules(cls: type) -> tuple[tuple[str, _Rule], ...]:
    """Each field of a parameter dataclass with its checks, read from its metadata once (a
    batch or a sweep validates a dataclass per run)."""
    return tuple((f.name, _rule(f.metadata)) for f in dataclasses.fields(cls))


def _check(rule: _Rule, value: Any, name: str) -> None:
    choices, positive, nonnegative = rule
    if choices is not None:
        if value not in choices:
            raise ParameterError(f"parameter {name!r} must be one of {list(choices)}, got {value!r}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    if not math.isfinite(value):
        raise ParameterError(f"parameter {name!r} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ParameterError(f"parameter {name!r} must be > 0, got {value!r}")
    if nonnegative and not value >= 0:
        raise ParameterError(f"parameter {name!r} must be >= 0, got {value!r}")


def check_step(h: float) -> float:
    """Validate a step size ``h`` [s] (positive and finite) and return it as float."""
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h) or h <= 0:
        raise ParameterError(f"step size 'h' must be a positive finite number of seconds, got {h!r}")
    return float(h)


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """One flat parameter: its structured name, default, unit, description and type."""

    name: str
    default: Any
    unit: str
    description: str
    type: type
    choices: tuple[Any, ...] | None = None


def describe(params: Any) -> list[ParamInfo]:
    """The flat parameter list of a parameter dataclass instance (values as defaults)."""
    return list(_walk(params))


def _walk(params: Any) -> Iterator[ParamInfo]:
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            for sub in dataclasses.fields(value):
                yield _info(f"{sub.name}.{f.name}", getattr(value, sub.name), sub, f.name)
        else:
            yield _info(f.name, value, f, None)


def _types(params: Any) -> dict[str, type]:
    """The type of each flat-named value of ``params`` (:func:`_walk`'s names, without the
    rest of each :class:`ParamInfo`: :func:`with_values` runs once per run of a batch)."""
    out: dict[str, type] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            for sub in dataclasses.fields(value):
                out[f"{sub.name}.{f.name}"] = type(getattr(value, sub.name))
        else:
            out[f.name] = type(value)
    return out


def _info(name: str, value: Any, f: dataclasses.Field, axis: str | None) -> ParamInfo:
    desc = f.metadata.get("description", "")
    if axis is not None:
        desc = f"{desc} ({axis} axis)"
    choices = f.metadata.get("choices")
    return ParamInfo(
        name=name,
        default=value,
        unit=f.metadata.get("unit", "1"),
        description=desc,
        type=type(value),
        choices=tuple(choices) if choices else None,
    )


def flatten(params: Any) -> dict[str, Any]:
    """``{"M.x": 0.3, ...}`` for a parameter dataclass instance."""
    return {p.name: p.default for p in _walk(params)}


def with_values(params: Any, values: Mapping[str, Any]) -> Any:
    """A copy of ``params`` with flat-named values replaced (``{"M.x": 0.35}``).

    Values are converted to the field's type (so FMI reals and integers map back to
    ``int``/``bool`` fields).  Unknown names raise :class:`ParameterError` listing the
    known ones.
    """
    known = _types(params)
    unknown = [k for k in values if k not in known]
    if unknown:
        raise ParameterError(
            f"unknown parameter(s) {unknown} for {type(params).__name__}; "
            f"known: {sorted(known)}"
        )
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for name, value in values.items():
        value = convert(name, value, known[name])
        if "." in name:
            field, axis = name.rsplit(".", 1)
            nested.setdefault(axis, {})[field] = value
        else:
            top[name] = value
    for axis, changes in nested.items():
        axis_params = getattr(params, axis)
        fields = {f.name: f for f in dataclasses.fields(axis_params)}
        for field, value in changes.items():  # checked here, so errors say 'M.x', not 'M'
            check_value(fields[field], value, f"{field}.{axis}")
        top[axis] = dataclasses.replace(axis_params, **changes)
    return dataclasses.replace(params, **top)


def convert(name: str, value: Any, kind: type) -> Any:
    """``value`` as the parameter type ``kind`` (texts such as "0.3", "true" accepted).

    The one codec of :mod:`components.values` for ``float``, ``int``, ``bool`` and ``str``.
    """
    try:
        return to_value(value, kind_of(kind))
    except ValueTextError as exc:
        raise ParameterError(f"parameter {name!r} expects a {kind.__name__}: {exc}") from exc
