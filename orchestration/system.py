"""The system description: which blocks, their parameters, their connections, the order.

The loop of the paper's Fig. 4 is :func:`paper_system`; the master
(:mod:`orchestration.engines.master`) steps whatever a :class:`System` declares.  A variable is
addressed as ``"<Component>.<port>"`` (``"Plant.q.x"``).  The reference signals come
from the master's feed of the table, addressed as ``"feed.<column>"`` (``"feed.q_ref.x"``),
or from a TrajectoryReference component, the player, named ``"Reference"`` in the paper's
loop (``"Reference.q_ref.x"``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from components.catalogue import CATALOGUE
from components.parameters import ParameterError, convert
from components.table import SIGNALS
from orchestration.engines.slaves import default_parameters

#: The source name of the reference signals the master feeds from the table itself.
FEED = "feed"
#: The reference signals, as the table's columns and the player's outputs name them.
REFERENCE_SIGNALS = SIGNALS
EXECUTION_MODES = ("gauss-seidel", "jacobi")
#: The engines that run a system read from an SSP (``orchestration.interop.ssp.run_ssp``):
#: the project's master, or libcosim.
ENGINES = ("master", "libcosim")


class SystemDescriptionError(ValueError):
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
    """

    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    order: tuple[str, ...]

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
            for c in self.components
        )
        return dataclasses.replace(self, components=comps)


def _xy(src: str, dst: str, signals: tuple[str, ...]) -> list[Connection]:
    return [Connection(f"{src}.{s}.{a}", f"{dst}.{s}.{a}") for s in signals for a in "xy"]


def paper_system(contour: bool = True, reference: Component | None = None) -> System:
    """The loop of Fig. 4: contour controller, acceleration controller with DOB, plant.

    Parameters
    ----------
    contour : bool
        With ``False`` the SlidingModeContour block stays in the loop with
        ``enabled = false``, so the contour error estimate of Eq. 24 is recorded for
        both runs.
    reference : Component, optional
        A ``TrajectoryReference`` component that plays the reference (first in the
        order); by default the master feeds the reference signals (``"feed.*"``).
    """
    source = FEED
    head: tuple[Component, ...] = ()
    if reference is not None:
        if reference.kind != "TrajectoryReference":
            raise SystemDescriptionError(
                f"reference component {reference.name!r} must be of kind TrajectoryReference, "
                f"got {reference.kind!r}"
            )
        source, head = reference.name, (reference,)
    components = (
        *head,
        Component("Contour", "SlidingModeContour", {"enabled": contour}),
        Component("Controller", "AccelerationDOB", {}),
        Component("Plant", "XYStage", {}),
    )
    connections = [
        *_xy(source, "Contour", ("q_ref", "v_ref")),
        *_xy(source, "Controller", ("q_ref", "v_ref", "a_ref")),
        *_xy("Plant", "Contour", ("q", "v")),
        *_xy("Plant", "Controller", ("q", "v")),
        *_xy("Contour", "Controller", ("i_c",)),
        *(Connection(f"Controller.i.{a}", f"Plant.i.{a}") for a in "xy"),
    ]
    return System(components, tuple(connections),
                  (*(c.name for c in head), "Contour", "Controller", "Plant"))


#: Component name -> block kind of the paper's loop (:func:`paper_system`; the same for
#: both controllers), built once for the modules that only need the names.
PAPER_COMPONENTS: dict[str, str] = {c.name: c.kind for c in paper_system().components}
