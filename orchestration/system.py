"""The system description: which blocks, their parameters, their connections, the order.

The loop of the paper's Fig. 4 is a set of roles (:mod:`components.roles`: Reference,
Contour, Controller, Plant), each filled by a block of the catalogue whose ports fit it;
:func:`paper_system` builds it from the blocks chosen per role (:data:`PAPER_BLOCKS` by
default) and wires each block's inputs from the role that provides the signal, so any
fitting block drops in.  The master (:mod:`orchestration.engines.master`) steps whatever a
:class:`System` declares.  A variable is addressed as ``"<Component>.<port>"``
(``"Plant.q.x"``).  The reference signals come from the master's feed of the table,
addressed as ``"feed.<column>"`` (``"feed.q_ref.x"``), or from a TrajectoryReference
component, the player, named ``"Reference"`` in the paper's loop (``"Reference.q_ref.x"``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from components.catalogue import CATALOGUE, default_parameters, fill, for_role
from components.catalogue import spec as block_spec
from components.common.errors import ContouringError
from components.parameters import ParameterError, convert
from components.roles import (
    AXES,
    CONTOUR,
    CONTROLLER,
    NO_BLOCK,
    PLANT,
    REFERENCE,
    ROLES,
    RoleError,
    source_role,
)
from components.table import SIGNALS, UNITS

#: The source name of the reference signals the master feeds from the table itself.
FEED = "feed"
#: The reference signals, as the table's columns and the player's outputs name them.
REFERENCE_SIGNALS = SIGNALS
#: The master's execution modes (:mod:`orchestration.engines.master`).
GAUSS_SEIDEL = "gauss-seidel"
JACOBI = "jacobi"
EXECUTION_MODES = (GAUSS_SEIDEL, JACOBI)
#: The blocks of the paper's loop, by role (the Reference role is empty: the master feeds).
PAPER_BLOCKS: dict[str, str] = {CONTOUR: "SlidingModeContour", CONTROLLER: "AccelerationDOB",
                                PLANT: "XYStage"}
#: The parameter of a contour block that switches its current off (estimate only).
ENABLED = "enabled"
#: The engines that run a system read from an SSP (``orchestration.interop.ssp.run_ssp``):
#: the project's master, or libcosim.
ENGINES = ("master", "libcosim")


class SystemDescriptionError(ContouringError, ValueError):
    """The system description is inconsistent; the message names the element."""


@dataclass(frozen=True)
class Component:
    """One block instance: its name, kind (a block of :mod:`components.catalogue`), parameters."""

    name: str
    kind: str
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """A connection from an output (or reference signal) to an input."""

    src: str
    dst: str


@dataclass(frozen=True)
class System:
    """A declared co-simulation system.

    Parameters
    ----------
    components : tuple of Component
    connections : tuple of Connection
    order : tuple of str
        Component names in the order a Gauss-Seidel step calls them.
    open : tuple of str
        Inputs (``"Controller.i_c.x"``) deliberately left unconnected: they hold 0 (or an
        FMU's start value).  Any other input must be connected exactly once.

    The connections are checked when the system is made: every source an output of a
    component or a reference signal of the feed, every destination an input, the units
    alike at both ends, no input connected twice, none left open unless declared.
    """

    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    order: tuple[str, ...]
    open: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise SystemDescriptionError(f"component names must be unique, got {names}")
        for c in self.components:
            if c.kind not in CATALOGUE:
                raise SystemDescriptionError(
                    f"component {c.name!r} has unknown kind {c.kind!r}; known: {sorted(CATALOGUE)}"
                )
        if sorted(self.order) != sorted(names):
            raise SystemDescriptionError(f"order {list(self.order)} must list each component {names} once")
        self._check_connections()

    def _check_connections(self) -> None:
        outputs = {f"{FEED}.{s}": UNITS[s] for s in REFERENCE_SIGNALS}
        inputs: dict[str, str] = {}
        for c in self.components:
            entry = block_spec(c.kind)
            outputs.update({f"{c.name}.{p.name}": p.unit for p in entry.outputs})
            inputs.update({f"{c.name}.{p.name}": p.unit for p in entry.inputs})
        seen: set[str] = set()
        for conn in self.connections:
            where = f"connection {conn.src} -> {conn.dst}"
            if conn.src not in outputs:
                raise SystemDescriptionError(f"{where}: no such output or signal")
            if conn.dst not in inputs:
                raise SystemDescriptionError(f"{where}: no such input")
            if outputs[conn.src] != inputs[conn.dst]:
                raise SystemDescriptionError(f"{where}: {conn.src} is in {outputs[conn.src]}, "
                                             f"{conn.dst} in {inputs[conn.dst]}")
            if conn.dst in seen:
                raise SystemDescriptionError(f"{where}: input {conn.dst} is connected twice")
            seen.add(conn.dst)
        for name in self.open:
            if name not in inputs:
                raise SystemDescriptionError(f"open input {name}: no such input")
            if name in seen:
                raise SystemDescriptionError(f"input {name} is declared open and connected")
        left = [name for name in inputs if name not in seen and name not in self.open]
        if left:
            raise SystemDescriptionError(f"inputs {', '.join(left)} are not connected (connect "
                                         f"them or declare them open)")

    @property
    def blocks(self) -> dict[str, str | None]:
        """The block filling each role of the loop (:mod:`components.roles`; ``None``: empty)."""
        kinds = {c.name: c.kind for c in self.components}
        reference = [c.kind for c in self.components if REFERENCE in block_spec(c.kind).roles]
        out: dict[str, str | None] = {r.name: kinds.get(r.name) for r in ROLES}
        out[REFERENCE] = reference[0] if reference else None
        return out

    def component(self, name: str) -> Component:
        """The component called ``name``."""
        for c in self.components:
            if c.name == name:
                return c
        raise SystemDescriptionError(
            f"no component {name!r}; components: {[c.name for c in self.components]}"
        )

    def with_parameters(self, values: Mapping[str, Any]) -> System:
        """A copy with ``{"Plant.M.x": 0.35, "Contour.enabled": False}`` applied.

        Values are converted to the parameter's type (``"0.35"`` -> 0.35, ``"false"`` ->
        False), so a CLI ``--set`` and a Python call declare the same system.

        Raises
        ------
        SystemDescriptionError
            For an unknown component or parameter, naming the known ones.
        """
        changes: dict[str, dict[str, Any]] = {}
        for key, value in values.items():
            comp_name, _, pname = key.partition(".")
            comp = self.component(comp_name)
            known = default_parameters(comp.kind)
            if pname not in known:
                raise SystemDescriptionError(
                    f"unknown parameter {key!r}; {comp_name} ({comp.kind}) has: "
                    f"{', '.join(sorted(known))}"
                )
            try:
                value = convert(key, value, type(known[pname]))
            except ParameterError as exc:
                raise SystemDescriptionError(str(exc)) from exc
            changes.setdefault(comp_name, {})[pname] = value
        comps = tuple(
            dataclasses.replace(c, parameters={**c.parameters, **changes.get(c.name, {})})
            if c.name in changes else c
            for c in self.components
        )
        # the same names, kinds and wiring as this system's, checked when it was made
        new = copy.copy(self)
        object.__setattr__(new, "components", comps)
        return new


def open_inputs(components: tuple[Component, ...], connections: tuple[Connection, ...]
                ) -> tuple[str, ...]:
    """The inputs of ``components`` that no connection feeds, for a system read from a
    foreign description (an SSP, a container FMU), where such an input keeps its start
    value: declared open, so the system's connection check accepts it."""
    fed = {c.dst for c in connections}
    return tuple(f"{c.name}.{p.name}" for c in components for p in block_spec(c.kind).inputs
                 if f"{c.name}.{p.name}" not in fed)


def loop_blocks(blocks: Mapping[str, str | None] | None = None) -> dict[str, str | None]:
    """The block of each role: :data:`PAPER_BLOCKS` with ``blocks`` applied, each checked.

    ``blocks`` maps a role to a block name of the catalogue, or to ``None`` /
    :data:`NO_BLOCK` to leave an optional role empty (``{"Contour": "none"}``).

    Raises
    ------
    SystemDescriptionError
        For an unknown role or block, an empty role that is not optional, or a block whose
        ports do not fit its role (the message names the ports, with units).
    """
    chosen: dict[str, str | None] = {REFERENCE: None, **PAPER_BLOCKS}
    for name, kind in (blocks or {}).items():
        if name not in chosen:
            raise SystemDescriptionError(f"unknown role {name!r}; the roles are "
                                         f"{', '.join(r.name for r in ROLES)}")
        chosen[name] = None if kind in (None, NO_BLOCK) else kind
    for r in ROLES:
        kind = chosen[r.name]
        if kind is None:
            if not r.optional:
                raise SystemDescriptionError(
                    f"the role {r.name} must be filled; blocks for it: {', '.join(for_role(r.name))}")
            continue
        if kind not in CATALOGUE:
            raise SystemDescriptionError(
                f"unknown block {kind!r} for the role {r.name}; blocks for it: "
                f"{', '.join(for_role(r.name)) or 'none'}")
        try:
            fill(r.name, kind)
        except RoleError as exc:
            raise SystemDescriptionError(str(exc)) from exc
    return chosen


def paper_system(contour: bool = True, reference: Component | None = None,
                 blocks: Mapping[str, str | None] | None = None) -> System:
    """The loop of Fig. 4 (:func:`_paper_system`); made once per process for each choice of
    blocks with the master feeding the reference (a batch, a sweep: thousands of runs of
    one loop; a :class:`System` is immutable)."""
    if reference is None:
        return _fed_loop(bool(contour), tuple(sorted((blocks or {}).items())))
    return _paper_system(contour, reference, blocks)


@functools.lru_cache(maxsize=256)
def _fed_loop(contour: bool, blocks: tuple[tuple[str, str | None], ...]) -> System:
    return _paper_system(contour, None, dict(blocks))


def _paper_system(contour: bool = True, reference: Component | None = None,
                  blocks: Mapping[str, str | None] | None = None) -> System:
    """The loop of Fig. 4: each role filled by its block, wired by the ports.

    Parameters
    ----------
    contour : bool
        With ``False`` the contour block stays in the loop with ``enabled = false``, so its
        contour error estimate of Eq. 24 is recorded for both runs (the block must have
        the parameter ``enabled``).
    reference : Component, optional
        A component that plays the reference (a block of the Reference role, first in
        the order); by default the master feeds the reference signals (``"feed.*"``).
    blocks : mapping, optional
        The block of a role, ``{"Contour": "SlidingModeContour"}`` (see
        :func:`loop_blocks`); :data:`PAPER_BLOCKS` by default.

    Each input of a block is connected from the role that provides the signal
    (:func:`components.roles.source_role`), a reference signal with no player from the
    feed; an input nothing provides (``i_c`` with the contour role empty) is declared open.
    """
    chosen = loop_blocks({**(blocks or {}),
                          **({REFERENCE: reference.kind} if reference is not None else {})})
    components: list[Component] = []
    names: dict[str, str] = {}
    for r in ROLES:
        kind = chosen[r.name]
        if kind is None:
            continue
        comp = reference if r.name == REFERENCE and reference else Component(r.name, kind, {})
        names[r.name] = comp.name
        components.append(comp)
    if not contour:
        if chosen[CONTOUR] is None or ENABLED not in default_parameters(chosen[CONTOUR]):
            raise SystemDescriptionError(
                f"the contour role's block {chosen[CONTOUR]} has no parameter {ENABLED!r} to "
                f"switch it off; leave the role empty ({CONTOUR}: {NO_BLOCK}) instead")
        components = [dataclasses.replace(c, parameters={ENABLED: False}) if c.name == CONTOUR
                      else c for c in components]
    connections, open_inputs = [], []
    for comp in components:
        for port in block_spec(comp.kind).inputs:
            dst = f"{comp.name}.{port.name}"
            src = source_role(port.name, names)
            if src is not None:
                connections.append(Connection(f"{names[src]}.{port.name}", dst))
            elif port.name in REFERENCE_SIGNALS:
                connections.append(Connection(f"{FEED}.{port.name}", dst))
            else:
                open_inputs.append(dst)
    return System(tuple(components), tuple(connections), tuple(c.name for c in components),
                  tuple(open_inputs))


def build_system(
    table: Any,
    contour: bool = True,
    parameters: Mapping[str, Any] | None = None,
    player: Component | None = None,
    blocks: Mapping[str, str | None] | None = None,
) -> System:
    """The loop of :func:`paper_system` with the plant starting at the reference's first point.

    ``table`` is a :class:`trajectory.table.ReferenceTable`; ``parameters`` are
    ``{"Plant.M.x": 0.35, ...}`` and override the start position too.  ``player`` is a
    TrajectoryReference component to play the reference, ``blocks`` the block of a role.
    """
    data = table.data  # (one element each: no column Series made)
    start = {f"{PLANT}.q0.{a}": float(data.iat[0, data.columns.get_loc(f"q_ref.{a}")])
             for a in AXES}
    system = paper_system(contour, player, blocks)
    given = {**start, **reference_circle(system, table, parameters or {}), **(parameters or {})}
    return system.with_parameters(given)


#: The parameters of a contour block that follows one given circle (PolarContour).
CIRCLE_PARAMETERS = ("centre_x", "centre_y", "R")


class SystemNote(UserWarning):
    """A value the loop took from its reference, not from the caller (said in one line)."""


def reference_circle(system: System, table: Any, parameters: Mapping[str, Any]) -> dict:
    """The circle of a circle-following contour block (:data:`CIRCLE_PARAMETERS`) from a
    circular reference, when the caller gives none of them.

    A table made from an exact circle carries ``metadata["circle"]`` (its centre and
    radius [m]); a block of the contour role with ``centre_x``, ``centre_y`` and ``R``
    (PolarContour) then follows that circle instead of its default one (Experiment 1's
    150 um), with a :class:`SystemNote` saying so. Nothing for another block, a table
    without a circle, or when ``parameters`` names any of the three.
    """
    circle = getattr(table, "metadata", {}).get("circle")
    try:
        comp = system.component(CONTOUR)
    except SystemDescriptionError:
        return {}
    known = default_parameters(comp.kind)
    if (not circle or not all(p in known for p in CIRCLE_PARAMETERS)
            or any(f"{CONTOUR}.{p}" in parameters for p in CIRCLE_PARAMETERS)):
        return {}
    (cx, cy), radius = circle["centre_m"], circle["radius_m"]
    values = dict(zip(CIRCLE_PARAMETERS, (float(cx), float(cy), float(radius)), strict=True))
    if all(values[p] == known[p] for p in CIRCLE_PARAMETERS):
        return {}
    warnings.warn(f"{CONTOUR} ({comp.kind}) follows the reference's circle: radius "
                  f"{radius * 1e3:.6g} mm about ({cx * 1e3:.6g}, {cy * 1e3:.6g}) mm (set "
                  f"{', '.join(f'{CONTOUR}.{p}' for p in CIRCLE_PARAMETERS)} to give another)",
                  SystemNote, stacklevel=3)
    return {f"{CONTOUR}.{p}": v for p, v in values.items()}


class NotPeriodicError(SystemDescriptionError):
    """A reference with no lap period, given to a block that learns over laps."""


def lap_period(metadata: Mapping[str, Any]) -> float:
    """The lap period [s] of a reference of several laps of one closed path at one feed.

    From the table's record (``metadata``): ``parameters.laps`` (the trajectory
    pipeline's and the exact paths'), the path length over all laps
    (``summary.path_length_m``) and the feed (``parameters.feed``): :math:`T = L / (n_{laps}
    V)`, the cruise's lap (the ramps at both ends are not periodic; the learning corrects
    what repeats).

    Raises
    ------
    NotPeriodicError
        For a reference that is not periodic (one lap, or no record of its laps), naming why.
    """
    params = metadata.get("parameters") or {}
    laps = params.get("laps")
    if laps is None:
        raise NotPeriodicError(f"the reference is not periodic: it has no record of laps (source "
                               f"{metadata.get('source', 'unknown')!r}); repetitive control "
                               f"needs a closed path driven for 2 or more laps")
    if int(laps) < 2:
        raise NotPeriodicError(f"the reference is not periodic: it is {laps} lap of its path; "
                               f"repetitive control needs 2 or more laps")
    length = (metadata.get("summary") or {}).get("path_length_m")
    feed = params.get("feed")
    if not (length and feed):
        raise NotPeriodicError("the reference records its laps but not its path length and "
                               "feed, so its lap period is unknown")
    return float(length) / (int(laps) * float(feed))


def played_parameters(blocks: Mapping[str, str | None] | None, table: Any,
                      table_csv: str | Path | None, v_ahead: float, a_ahead: float
                      ) -> dict[str, Any]:
    """What a block picked for the Reference role takes from the run: the run's table
    (``table``: the CSV ``table_csv``; ``None`` leaves the ``table`` parameter empty, for
    the engine to hand the block the run's table, in memory in-process:
    :func:`orchestration.run.execute`, the batch), its look-ahead, and its lap period
    (:func:`lap_period`), each for the parameter of that name the block has
    (``RepetitiveControl``: ``table``, ``v_ahead``, ``a_ahead``, ``lap_period``).  Nothing
    when the role is left to the master's feed.

    Raises
    ------
    SystemDescriptionError
        For a fractional look-ahead given to a block that plays whole samples ahead, or
        (:class:`NotPeriodicError`) a reference with no lap period for a block that needs one.
    """
    kind = (blocks or {}).get(REFERENCE)
    if kind in (None, NO_BLOCK):
        return {}
    known = default_parameters(kind)
    given: dict[str, Any] = {"table": "" if table_csv is None else str(table_csv)}
    for name, value in (("v_ahead", v_ahead), ("a_ahead", a_ahead)):
        if isinstance(known.get(name), int) and value != int(value):
            raise SystemDescriptionError(f"{kind} plays whole samples ahead: {name} must be a "
                                         f"whole number of samples, got {value!r}",
                                         parameters=(name,))
        given[name] = type(known.get(name, value))(value)
    if "lap_period" in known:
        given["lap_period"] = lap_period(getattr(table, "metadata", {}))
    return {f"{REFERENCE}.{name}": value for name, value in given.items() if name in known}


#: Component name -> block kind of the paper's loop (:func:`paper_system`; the same for
#: both controllers), built once for the modules that only need the names.
PAPER_COMPONENTS: dict[str, str] = {c.name: c.kind for c in paper_system().components}
