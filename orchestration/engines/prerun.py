"""The checks of a run's reference before it runs, and the error of a run that cannot start.

:func:`orchestration.engines.run_description.describe`, the one validation of a run, makes
them: the reference's sample time against the step (:func:`check_reference`) and each
block's check of the reference path (:func:`check_paths`: the catalogue entry's
``check_reference`` hook; the stage refuses a path beyond its travel, a polar controller
one that is not a circle).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from components.catalogue import default_parameters, spec
from components.common.errors import ContouringError
from components.parameters import ParameterError, with_values
from orchestration.system import System


class RunError(ContouringError, ValueError):
    """A run cannot start: the message names the input and what was expected.

    ``parameters`` are the parameters the message names (``("sample_time",)``), by their
    Python names, for a front end to name its own flags.
    """


def check_reference(table: Any, step_size: float) -> None:
    """Refuse a table whose sample time differs from the master's step.

    Finite values and a uniform time column are guaranteed by
    :class:`trajectory.table.ReferenceTable` itself (it refuses anything else when it is
    made or read).
    """
    if not math.isclose(table.sample_time, step_size, rel_tol=1e-9):
        raise RunError(
            f"reference sample time {table.sample_time!r} s differs from the master step "
            f"{step_size!r} s; regenerate the table with sample_time {step_size}",
            parameters=("sample_time",))


def table_columns(table: Any) -> dict[str, Sequence[float]]:
    """The columns of a reference table by name (numpy arrays), as the hooks take them."""
    return {name: table.data[name].to_numpy() for name in table.data.columns}


def check_paths(columns: Mapping[str, Sequence[float]], system: System) -> None:
    """Each block's own check of the reference path (its catalogue entry's
    ``check_reference``), before any run.

    Raises
    ------
    RunError
        ``<component> (<kind>): <what the block refuses>``.
    """
    for comp in system.components:
        entry = spec(comp.kind)
        if entry.check_reference is None:
            continue
        known = default_parameters(comp.kind)
        own = {k: v for k, v in comp.parameters.items() if k in known}
        try:
            params = with_values(entry.defaults(), own)
        except ParameterError as exc:
            raise RunError(f"{comp.name} ({comp.kind}): {exc}") from None
        check_path(columns, comp, params)


def check_path(columns: Mapping[str, Sequence[float]], comp: Any, params: Any) -> None:
    """Component ``comp``'s check of the reference path with its parameter dataclass
    ``params`` (the batch's, made once per set of values).

    Raises
    ------
    RunError
        ``<component> (<kind>): <what the block refuses>``.
    """
    try:
        spec(comp.kind).check_reference(columns, params)
    except ParameterError as exc:
        raise RunError(f"{comp.name} ({comp.kind}): {exc}") from None
