"""What every ``contouring`` command shares: ``--set`` parsing and the user-error types.

A user mistake (one of :data:`USER_ERRORS`) becomes a click error message, never a
traceback; each command adds the errors of its own domain.
"""

from __future__ import annotations

import click

from components.parameters import ParameterError
from orchestration.system import SystemDescriptionError
from trajectory.errors import TrajectoryError

#: Errors that mean the user gave a bad input, common to every command.
USER_ERRORS: tuple[type[Exception], ...] = (
    SystemDescriptionError, ParameterError, TrajectoryError, OSError,
)


def parse_sets(values: tuple[str, ...]) -> dict[str, str]:
    """``("Plant.M.x=0.35", ...)`` -> ``{"Plant.M.x": "0.35"}`` (types come from the system)."""
    out = {}
    for item in values:
        key, sep, value = item.partition("=")
        if not sep or "." not in key or not value:
            raise click.BadParameter(f"{item!r} is not COMPONENT.PARAM=VALUE", param_hint="--set")
        out[key.strip()] = value.strip()
    return out
