"""The run description: everything that defines one run of the loop, validated once.

:func:`describe` is the one validation of a run, made by every entry point before anything
is built or run: :func:`orchestration.run.run`, the batch backend's
:func:`~orchestration.engines.batch.run_batch` (once per run, its checks of a set of values
cached across the batch), the SSP export, the container FMU, and through them the sweeps,
the tuning and the benchmark.  It checks, in this order and each with one message
(:class:`~orchestration.engines.prerun.RunError`, ``parameters`` naming the input):

1. the settings (:func:`check_settings`): the step size, the look-ahead of Section 3.3
   (0 .. :data:`components.reference.MAX_LOOK_AHEAD` samples), where the reference comes
   from, the execution order;
2. the reference: a :class:`~trajectory.table.ReferenceTable` (or a CSV path, read once),
   sampled at the step size;
3. the loop (:func:`check_loop`): the block of each role, the parameters (unknown names
   refused naming the known ones, every value by its block's own checks), the inputs left
   open;
4. each block's check of the path (the stage's travel, a polar controller's circle).

The result is a frozen :class:`RunDescription`; an engine takes it as it is and checks
nothing of it again.  A plain frozen dataclass, not a pydantic model: every check but the
number ranges is the blocks' own (their parameter dataclasses, their path hooks), which a
model would only call from validators and whose errors it would re-wrap in its
``ValidationError``, where the library's errors must be its own classes with
``parameters``; and the batch validates thousands of runs, the repeated sets of values
once (``cache``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD, default_parameters, spec
from components.parameters import ParameterError
from components.reference import MAX_LOOK_AHEAD
from components.roles import REFERENCE
from fmus import PLAYER
from orchestration.engines.prerun import (
    RunError,
    check_path,
    check_paths,
    check_reference,
    table_columns,
)
from orchestration.engines.slaves import check_parameters
from orchestration.system import (
    EXECUTION_MODES,
    GAUSS_SEIDEL,
    NO_BLOCK,
    REFERENCE_SIGNALS,
    Component,
    System,
    build_system,
    lap_period,
    paper_system,
)
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

#: Where the references come from: fed by the master from the table, or played by a
#: TrajectoryReference component (the FMU carrying the table, or its block in-process).
REFERENCE_SOURCES = ("master", "player")
MASTER, PLAYER_SOURCE = REFERENCE_SOURCES
#: The look-ahead parameters of the player, the TrajectoryReference component (Section 3.3).
LOOK_AHEAD = ("v_ahead", "a_ahead")


@dataclass(frozen=True)
class RunDescription:
    """One run, validated (made by :func:`describe`, never by hand).

    Parameters
    ----------
    table : ReferenceTable
        The reference, sampled at ``step_size``.
    system : System
        The loop: the block of each role, every parameter value, the inputs left open.
    step_size : float
        The master's step [s].
    v_ahead, a_ahead : float
        The look-ahead of Section 3.3 [samples]: the master's feed, or the player's
        parameters when a player plays the table.
    source : {"master", "player"}
        Who gives the controllers the reference.
    order : {"gauss-seidel", "jacobi"}
        The master's execution mode (an archive's engines choose their own).
    """

    table: ReferenceTable
    system: System
    step_size: float = SAMPLE_PERIOD
    v_ahead: float = PAPER_V_AHEAD
    a_ahead: float = PAPER_A_AHEAD
    source: str = MASTER
    order: str = GAUSS_SEIDEL

    @property
    def blocks(self) -> dict[str, str | None]:
        """The block of each role (``None``: empty)."""
        return self.system.blocks

    @property
    def open_inputs(self) -> tuple[str, ...]:
        """The inputs deliberately left unconnected (they hold 0 or an FMU's start)."""
        return self.system.open

    @property
    def parameters(self) -> dict[str, Any]:
        """Every parameter value the run sets, ``{"Plant.M.x": 0.35, ...}``."""
        return {f"{c.name}.{k}": v for c in self.system.components for k, v in c.parameters.items()}

    @property
    def look_ahead(self) -> dict[str, Any]:
        """The look-ahead and its source, as the results' sidecar records it."""
        return {"v_ahead": self.v_ahead, "a_ahead": self.a_ahead, "source": self.source}

    @property
    def n_steps(self) -> int:
        """One step per sample of the table."""
        return len(self.table)

    def fed(self) -> dict[str, np.ndarray]:
        """The reference signals the master feeds (the look-ahead applied); none when a
        player plays the table."""
        if self.source != MASTER:
            return {}
        shifted = self.table.shifted(self.v_ahead, self.a_ahead)
        return {s: shifted[s].to_numpy() for s in REFERENCE_SIGNALS}


def _look_ahead_message(name: str, value: object) -> str | None:
    if (isinstance(value, bool) or not isinstance(value, float | int)
            or not 0 <= value <= MAX_LOOK_AHEAD):
        return f"{name} must be a number of samples in 0 .. {MAX_LOOK_AHEAD:g}, got {value!r}"
    return None


def check_settings(*, step_size: object = SAMPLE_PERIOD, v_ahead: object = PAPER_V_AHEAD,
                   a_ahead: object = PAPER_A_AHEAD, source: object = MASTER,
                   order: object = GAUSS_SEIDEL) -> None:
    """The settings of a run: the look-ahead (``None``: the player's own parameter), the
    step, the reference's source, the execution order.

    Raises
    ------
    RunError
        Naming the setting (``parameters``) and what was expected.
    """
    for name, value in (("v_ahead", v_ahead), ("a_ahead", a_ahead)):
        message = None if value is None else _look_ahead_message(name, value)
        if message:
            raise RunError(message, parameters=(name,))
    if (isinstance(step_size, bool) or not isinstance(step_size, float | int)
            or not math.isfinite(step_size) or step_size <= 0):
        raise RunError(f"step_size must be a positive number of seconds, got {step_size!r}",
                       parameters=("step_size",))
    if source not in REFERENCE_SOURCES:
        raise RunError(f"reference_source must be one of {list(REFERENCE_SOURCES)}, "
                       f"got {source!r}", parameters=("reference_source",))
    if order not in EXECUTION_MODES:
        raise RunError(f"order must be one of {list(EXECUTION_MODES)}, got {order!r}",
                       parameters=("order",))


def check_values(system: System, error: type[Exception] = RunError,
                 cache: MutableMapping[Any, Any] | None = None,
                 checked: set[Any] | None = None) -> None:
    """Every component's parameter values by its block's own checks
    (:func:`~orchestration.engines.slaves.check_parameters`, ``checked`` its sets already
    checked; with ``cache``, each set of values once, made as the batch builds its blocks
    from them).

    Raises
    ------
    RunError
        (or ``error``) ``<component> (<kind>): <what the block refuses>``.
    """
    try:
        if cache is None:
            check_parameters(system.components, checked)
        else:  # the batch's: the parameter dataclasses it builds its blocks from
            from orchestration.engines.batch_loop import made_parameters

            for comp in system.components:
                made_parameters(comp, cache)
    except ParameterError as exc:
        raise error(str(exc)) from exc


def check_loop(contour: bool = True, blocks: Mapping[str, str | None] | None = None,
               parameters: Mapping[str, Any] | None = None,
               checked: set[Any] | None = None) -> System:
    """The loop of a run whose reference is not known yet (a sweep's points before their
    tables are made): its blocks and every parameter value, by the same checks as
    :func:`describe`; the path is checked when the run is described.  ``checked``: the
    components' sets of values already checked (a sweep's points), each checked once.

    Raises
    ------
    SystemDescriptionError
        For an unknown role, block or parameter.
    RunError
        For a value its block refuses.
    """
    system = paper_system(contour, blocks=blocks).with_parameters(parameters or {})
    check_values(system, checked=checked)
    return system


def load_reference(reference: ReferenceTable | str | Path) -> ReferenceTable:
    """A :class:`ReferenceTable` from a table or a CSV path (with its sidecar)."""
    if isinstance(reference, ReferenceTable):
        return reference
    return ReferenceTable.read_csv(reference)


def describe(
    reference: ReferenceTable | str | Path,
    *,
    contour: bool = True,
    blocks: Mapping[str, str | None] | None = None,
    parameters: Mapping[str, Any] | None = None,
    step_size: float = SAMPLE_PERIOD,
    v_ahead: float | None = PAPER_V_AHEAD,
    a_ahead: float | None = PAPER_A_AHEAD,
    source: str = MASTER,
    order: str = GAUSS_SEIDEL,
    archive: type[Exception] | None = None,
    cache: MutableMapping[Any, Any] | None = None,
) -> RunDescription:
    """The validated description of one run (the module docstring lists the checks).

    Parameters
    ----------
    reference : ReferenceTable or path
    contour, blocks, parameters
        As :func:`orchestration.run.run` takes them.
    step_size, order
        The master's step [s] and execution mode.
    v_ahead, a_ahead : float or None
        The look-ahead [samples]; with the player, ``None`` leaves it to the player's
        parameters (``Reference.v_ahead`` in ``parameters``, else the block's default).
    source : {"master", "player"}
        With ``"player"`` a component named ``Reference`` plays the table, first in the
        order (its ``table`` parameter empty: an engine hands it the table, an archive's
        FMU carries it): the block ``blocks`` picks for the Reference role
        (RepetitiveControl, its lap period from the table's record unless given), else
        TrajectoryReference.
    archive : exception class, optional
        The run is written as an archive (SSP, container FMU) whose player FMU carries the
        table: ``Reference.table`` is refused, and so is a value a block refuses, as this
        class (an :class:`~orchestration.engines.foreign.InteropError`).
    cache : dict, optional
        Checks already made, kept across the runs of a batch: the sample time per table,
        each set of parameter values, each block's path check.

    Raises
    ------
    RunError
        For a setting, the table's sample time, a parameter value, a path a block refuses.
    SystemDescriptionError
        For an unknown role, block or parameter.
    TableError
        For a CSV that is not a reference table.
    """
    check_settings(step_size=step_size, v_ahead=v_ahead, a_ahead=a_ahead, source=source,
                   order=order)
    if source == MASTER and (v_ahead is None or a_ahead is None):
        raise RunError("the master feeds the table: give v_ahead and a_ahead",
                       parameters=("v_ahead", "a_ahead"))
    table = load_reference(reference)
    _once(cache, ("sample", id(table)), lambda: check_reference(table, step_size))
    parameters = dict(parameters or {})
    if archive is not None and f"{REFERENCE}.table" in parameters:
        raise archive(f"parameter {REFERENCE}.table cannot be set: the archive plays the "
                      f"table its Reference FMU carries (give it as reference)",
                      parameters=("reference",))
    player = None
    if source == PLAYER_SOURCE:
        player = _player(table, blocks, parameters, v_ahead, a_ahead)
    system = build_system(table, contour, parameters, player, blocks)
    check_values(system, archive or RunError, cache)
    columns = _once(cache, ("columns", id(table)), lambda: table_columns(table))
    if cache is None:
        check_paths(columns, system)
    else:
        from orchestration.engines.batch_loop import made_parameters

        for comp in system.components:
            if spec(comp.kind).check_reference is None:
                continue
            key = ("path", id(table), comp.name, comp.kind, tuple(sorted(comp.parameters.items())))
            # on the parameter dataclass check_values made of these values (made once)
            _once(cache, key, lambda comp=comp: check_path(columns, comp,
                                                           made_parameters(comp, cache)))
    if player is not None:
        # what the player plays: the values given, else its parameters (or defaults)
        played = default_parameters(player.kind) | dict(system.component(REFERENCE).parameters)
        v_ahead, a_ahead = (given if given == played[k] else played[k]
                            for k, given in zip(LOOK_AHEAD, (v_ahead, a_ahead), strict=True))
    return RunDescription(table, system, float(step_size), v_ahead, a_ahead, source, order)


def _player(table: ReferenceTable, blocks: Mapping[str, str | None] | None,
            parameters: Mapping[str, Any], v_ahead: float | None,
            a_ahead: float | None) -> Component:
    """The component that plays the table, first in the order: the block picked for the
    Reference role (RepetitiveControl), else TrajectoryReference; the look-ahead given, and
    for a block with a lap period not given that of the table's record
    (:func:`orchestration.system.lap_period`, refused naming why for a reference that is
    not periodic)."""
    kind = (blocks or {}).get(REFERENCE)
    kind = PLAYER if kind in (None, NO_BLOCK) else kind
    given = {k: v for k, v in zip(LOOK_AHEAD, (v_ahead, a_ahead), strict=True) if v is not None}
    if "lap_period" in default_parameters(kind) and f"{REFERENCE}.lap_period" not in parameters:
        given["lap_period"] = lap_period(getattr(table, "metadata", {}))
    return Component(REFERENCE, kind, given)


def _once(cache: MutableMapping[Any, Any] | None, key: Any, check: Any) -> Any:
    """``check()`` (its result, or the error it raised, kept in ``cache`` under ``key``)."""
    if cache is None:
        return check()
    if key not in cache:
        try:
            cache[key] = (check(), None)
        except RunError as exc:
            cache[key] = (None, exc)
    value, error = cache[key]
    if error is not None:
        raise error
    return value


__all__ = ["LOOK_AHEAD", "REFERENCE_SOURCES", "RunDescription", "check_loop", "check_settings",
           "check_values", "describe", "load_reference"]
