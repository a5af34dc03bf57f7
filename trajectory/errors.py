"""Exceptions and warnings of the trajectory package.

Every input check raises a subclass of :class:`TrajectoryError` (a :class:`ValueError`
and a :class:`~components.common.errors.ContouringError`, the root of the library's
errors), so a caller can catch one type for "the user gave us something we cannot turn
into a trajectory" and show its message, which names the input and what was expected.
"""

from __future__ import annotations

import math
import numbers

from components.common.errors import ContouringError
from components.common.errors import NamesParameters as NamesParameters  # its old home


class TrajectoryError(ContouringError, ValueError):
    """Base class: an input cannot be turned into a reference trajectory."""


class ImageError(TrajectoryError):
    """The image cannot be read or decoded."""


class ShapeError(TrajectoryError):
    """The image holds no usable closed shape (none, not closed, too small, ...)."""


class TrajectoryParameterError(TrajectoryError):
    """A generation parameter is out of range (non-positive feed, size, step, ...).

    ``parameter`` names the parameter (``"laps"``) and ``requirement`` says what was
    expected (``"must be an integer >= 1, got 0"``) when the check is about one
    parameter, so a front end can name its own flag instead.
    """

    def __init__(self, message: str, parameter: str | None = None,
                 requirement: str | None = None, parameters: tuple[str, ...] = ()) -> None:
        super().__init__(message, parameters or ((parameter,) if parameter else ()))
        self.parameter = parameter
        self.requirement = requirement


def _bad(name: str, requirement: str) -> TrajectoryParameterError:
    return TrajectoryParameterError(f"{name} {requirement}", parameter=name, requirement=requirement)


class TableError(TrajectoryError):
    """A reference-table file or DataFrame does not have the expected layout."""


class TrajectoryWarning(UserWarning):
    """Something was decided on the user's behalf (e.g. several shapes: largest taken)."""


def check_positive(name: str, value: object, unit: str) -> float:
    """Return ``value`` as a float, or raise :class:`TrajectoryParameterError` unless finite and > 0."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _bad(name, f"must be a positive number in {unit}, got {value!r}") from None
    if not math.isfinite(number) or number <= 0.0:
        raise _bad(name, f"must be a positive number in {unit}, got {value!r}")
    return number


def check_nonnegative(name: str, value: object, unit: str) -> float:
    """Return ``value`` as a float, or raise :class:`TrajectoryParameterError` unless finite and >= 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _bad(name, f"must be a number >= 0 in {unit}, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number < 0.0:
        raise _bad(name, f"must be a number >= 0 in {unit}, got {value!r}")
    return number


def check_count(name: str, value: object, minimum: int) -> int:
    """Return ``value`` as an int, or raise :class:`TrajectoryParameterError` unless integral >= minimum."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value)
            or value != int(value)):
        raise _bad(name, f"must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise _bad(name, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise :class:`TrajectoryParameterError`."""
    if value not in choices:
        raise _bad(name, f"must be one of {', '.join(choices)}; got {value!r}")
    return str(value)


def check_grey_level(name: str, value: object) -> float | None:
    """Return ``value`` (``None`` allowed) as a float in 0..255, else raise TrajectoryParameterError."""
    if value is None:
        return None
    number = check_positive(name, value, "grey levels") if value != 0 else 0.0
    if number > 255.0:
        raise _bad(name, f"must be a grey level in 0..255, got {value!r}")
    return number
