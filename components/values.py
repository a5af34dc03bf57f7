"""One codec for scalar parameter values and their text: the spelling of XML Schema.

Every place that turns a parameter value into text or text into a value goes through
:func:`to_value` and :func:`to_text`: the ``--set`` parser and :func:`components.parameters.convert`,
the FMU backend setting parameters, the SSP writer and reader, the container FMU's start
values.  So a value that one of them accepts, every one accepts, with the same result.

Four kinds, named as FMI 2.0 and SSP 1.0 name the scalar types (the Python type in brackets):
``Real`` (float), ``Integer`` (int), ``Boolean`` (bool), ``String`` (str).  The text
spellings are those of XML Schema, which the model descriptions and SSDs use:

- ``Real``: a decimal or exponent number (``0.35``, ``1e-4``), ``INF``, ``-INF``, ``NaN``;
  written as Python's shortest round-trip ``repr`` (``0.35``), so text -> value -> text
  is exact;
- ``Integer``: an optional sign and digits (``4``, ``-2``); not ``4.0``;
- ``Boolean``: ``true``, ``false``, ``1``, ``0`` (case-insensitive here, so ``True`` from a
  Python habit is taken too); written ``true`` / ``false``;
- ``String``: the text itself.

Surrounding white space of a number or Boolean is ignored (XML Schema collapses it); a
String is taken as it is.  Standard library only: the
module is vendored into the FMUs with the rest of ``components``.
"""

from __future__ import annotations

import math
import operator
import re
from typing import Any

from components.common.errors import ContouringError

#: The four kinds by their FMI / SSP name, with the Python type of their values.
KINDS: dict[str, type] = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
#: The FMI 3.0 names of the variable types this project's FMUs use, by the kind they hold.
FMI3_TYPES: dict[str, str] = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean",
                              "String": "String"}
_KIND_OF_TYPE = {t: k for k, t in KINDS.items()}
_BOOLEAN = {"true": True, "false": False, "1": True, "0": False}
_SPECIAL = {"INF": math.inf, "-INF": -math.inf, "NaN": math.nan}
_REAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")


class ValueTextError(ContouringError, ValueError):
    """A value or a text is not of the kind asked for; the message says what was expected."""


def kind_of(python_type: type) -> str:
    """The kind (``"Real"``...) of values of ``python_type`` (``float``, ``int``, ``bool``, ``str``).

    Raises
    ------
    ValueTextError
        For any other type.
    """
    try:
        return _KIND_OF_TYPE[python_type]
    except KeyError:
        raise ValueTextError(f"no value kind for type {python_type.__name__}; "
                             f"known: {[t.__name__ for t in KINDS.values()]}") from None


def kind_of_fmi_type(fmi_type: str) -> str:
    """The value kind of an FMI 2.0 or 3.0 variable type (``Float64`` -> ``Real``)."""
    return FMI3_TYPES.get(fmi_type, fmi_type)


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueTextError(f"value kind must be one of {list(KINDS)}, got {kind!r}")


def _parse(text: str, kind: str) -> Any:
    if kind == "String":
        return text
    text = text.strip()
    if kind == "Real":
        if text in _SPECIAL:
            return _SPECIAL[text]
        if _REAL.fullmatch(text):
            return float(text)
    elif kind == "Integer":
        if _INTEGER.fullmatch(text):
            return int(text)
    elif text.lower() in _BOOLEAN:
        return _BOOLEAN[text.lower()]
    expected = {"Real": "a number such as 0.35, 1e-4, INF or NaN",
                "Integer": "a whole number such as 4",
                "Boolean": "true, false, 1 or 0"}[kind]
    raise ValueTextError(f"expected a {kind} value ({expected}), got {text!r}")


def to_value(value: Any, kind: str) -> Any:
    """``value`` (a text or a Python value) as a value of ``kind``.

    A text is parsed with the spelling of the module docstring.  A Python value is taken
    when it is of the kind: any real number but a bool for ``Real``; an integer, or a
    float with a whole value, for ``Integer``; a bool, or a number equal to 0 or 1, for
    ``Boolean``; a str for ``String``.

    Raises
    ------
    ValueTextError
        Naming the kind, what it takes and the value.
    """
    _check_kind(kind)
    if isinstance(value, str):
        return _parse(value, kind)
    is_bool = type(value).__name__ in ("bool", "bool_")  # bool, numpy.bool_ (numpy.bool in 2.x)
    try:
        if kind == "Boolean":
            if is_bool or float(value) in (0.0, 1.0):
                return bool(value)
        elif kind == "Real" and not is_bool:
            return float(value)
        elif kind == "Integer" and not is_bool:
            try:
                return operator.index(value)
            except TypeError:
                number = float(value)
                if number.is_integer():
                    return int(number)
    except (TypeError, ValueError, OverflowError):
        pass
    raise ValueTextError(f"expected a {kind} value, got {value!r} ({type(value).__name__})")


def to_text(value: Any, kind: str) -> str:
    """The text of ``value`` as a value of ``kind`` (see :func:`to_value` for what it takes).

    ``to_value(to_text(v, kind), kind) == v`` for every value of the kind (NaN aside).
    """
    value = to_value(value, kind)
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Real":
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "INF" if value > 0 else "-INF"
        return repr(value)
    return str(value)
