"""The roles of the paper's loop (Fig. 4): the places a block of the catalogue can fill.

The loop is four roles, stepped in this order (the Gauss-Seidel order of Fig. 4):

- ``Reference`` (optional): plays the reference table (the master feeds it otherwise);
- ``Contour`` (optional): a contour controller, adding ``i_c`` to the current (Eq. 29);
- ``Controller``: the acceleration controller, the current ``i`` to the amplifier;
- ``Plant``: the XY stage.

Each role declares the ports it *offers* (the signals of the loop a block in it may read)
and the ports it *needs* (the outputs the rest of the loop reads from it).  A block fits a
role when every input it declares is one the role offers, with the same unit, and it
provides every output the role needs (:func:`misfit`); the loop is wired from the ports
alone (:func:`source_role`), so a block reading only ``q_ref``, ``v_ref`` and ``q`` gets
just those.  The contour role offers ``a_ref`` too: some contour controllers feed the
path's curvature forward from it.  Outputs a role *records* when present (the contour
controller's estimates ``e_n``, ``e_t`` of Eq. 24) are recorded like any other output;
a run without them gets the same errors computed from the reference frame
(:func:`orchestration.results.metrics.frame_errors`).

A role the user picks a block for declares how (:class:`Pick`): the flag ``--<flag>
NAME|none`` that every command building the loop takes, and the key ``<flag>`` of a sweep
file's ``[sweep]``, are made from it (``orchestration.cli.common.role_options``,
``orchestration.sweep``), so adding a role is one entry here.  ``none`` leaves the role
empty: the Contour role with no contour controller, the Reference role with the master's
feed (the paper's loop, no learning).

The names here are the only place the roles (and so the loop's component names) are
spelled.  Standard library only.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from components.common.errors import ContouringError
from components.ports import AXES, Port, xy
from components.table import UNITS

__all__ = ["AXES", "CONTOUR", "CONTROLLER", "NO_BLOCK", "PICKED", "PLANT", "REFERENCE", "ROLES",
           "ROLE_NAMES", "Pick", "Role", "RoleError", "misfit", "role", "source_role"]

REFERENCE = "Reference"
CONTOUR = "Contour"
CONTROLLER = "Controller"
PLANT = "Plant"
#: The name that leaves an optional role empty (``--contour none``, ``--learn none``).
NO_BLOCK = "none"


class RoleError(ContouringError, ValueError):
    """A block that cannot fill a role, or an unknown role; the message names the ports."""


def _signal(name: str, description: str) -> tuple[Port, Port]:
    return xy(name, UNITS[f"{name}.x"], description)


#: The reference signals, as the table and the player name them (units: the table's).
_REFERENCE = (*_signal("q_ref", "reference position"), *_signal("v_ref", "reference velocity"),
              *_signal("a_ref", "reference acceleration"))
_MEASURED = (*xy("q", "m", "measured position"), *xy("v", "m/s", "measured velocity"))
_CONTOUR_CURRENT = xy("i_c", "A", "contour correction current, Eq. 28")
_CURRENT = xy("i", "A", "reference current to the amplifier, Eq. 29")


@dataclass(frozen=True)
class Pick:
    """How the user picks a role's block: ``--<flag> NAME|none`` and ``[sweep] <flag>``.

    Parameters
    ----------
    flag : str
        The option's name without dashes (``"contour"``), also the sweep file's key.
    help : str
        The option's help: what the role's block does in the run, what ``none`` means.
    sources : bool
        Blocks of the role with no inputs are offered too; ``False`` offers only blocks
        that read the loop (the Reference role's learning players, not the plain player
        a run puts there itself).
    """

    flag: str
    help: str
    sources: bool = True


@dataclass(frozen=True)
class Role:
    """One role of the loop.

    Parameters
    ----------
    name : str
        The role's name, also the name of the component that fills it (``"Plant"``).
    summary : str
        What a block in this role does.
    offers : tuple of Port
        The signals a block in this role may take as inputs.
    needs : tuple of Port
        The outputs a block in this role must provide.
    optional : bool
        The loop runs with the role empty (``Reference``: the master feeds the table;
        ``Contour``: the acceleration controller alone, its ``i_c`` zero).
    records : tuple of str
        Outputs recorded when the block has them (the contour errors of Eq. 24).
    pick : Pick, optional
        How the user picks the block (the option and the sweep key); none: the loop's own.
    """

    name: str
    summary: str
    offers: tuple[Port, ...]
    needs: tuple[Port, ...]
    optional: bool = False
    records: tuple[str, ...] = ()
    pick: Pick | None = None

    def describe(self) -> str:
        """One line: the role, what it offers and what it needs."""
        return (f"{self.name} ({self.summary}): offers {_ports(self.offers) or 'nothing'}; "
                f"needs {_ports(self.needs)}")


def _ports(ports: Iterable[Port]) -> str:
    return ", ".join(f"{p.name} [{p.unit}]" for p in ports)


#: The roles in the order a Gauss-Seidel step calls them.
ROLES: tuple[Role, ...] = (
    # the measured q is offered for a player that learns (RepetitiveControl, docs/learning.md)
    Role(REFERENCE, "the reference player", _MEASURED[:2], _REFERENCE, optional=True,
         pick=Pick("learn", "A learning block in the Reference role (docs/learning.md): it plays "
                   "the reference and learns over its laps (RepetitiveControl; tune it with --set "
                   "Reference.gain=..., Reference.taps=...); e_contour is against the original "
                   "path, e_n and e_t the contour block's, against the commanded one. none: no "
                   "learning, the paper's loop. ILC runs over trials: contouring learn.",
                   sources=False)),
    Role(CONTOUR, "a contour controller", (*_REFERENCE, *_MEASURED), _CONTOUR_CURRENT,
         optional=True, records=("e_n", "e_t"),
         pick=Pick("contour", "Block of the contour role (default: the paper's sliding-mode "
                   "controller); none: no contour controller at all (e_n, e_t computed from "
                   "the path frame).")),
    Role(CONTROLLER, "the acceleration controller", (*_REFERENCE, *_MEASURED, *_CONTOUR_CURRENT),
         _CURRENT),
    Role(PLANT, "the XY stage", _CURRENT,
         (*_MEASURED, *xy("q_true", "m", "true position"))),
)
ROLE_NAMES = tuple(r.name for r in ROLES)
#: The roles the user picks a block for, in stepping order (each with its :class:`Pick`).
PICKED: tuple[Role, ...] = tuple(r for r in ROLES if r.pick is not None)
_BY_NAME = {r.name: r for r in ROLES}


def role(name: str) -> Role:
    """The role called ``name``; an unknown name is refused, listing the roles."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise RoleError(f"unknown role {name!r}; the roles are {', '.join(ROLE_NAMES)}") from None


def misfit(r: Role, inputs: Iterable[Port], outputs: Iterable[Port]) -> list[str]:
    """Why a block with these ports cannot fill role ``r`` (empty: it fits).

    An input must be one the role offers, with the role's unit; every port the role needs
    must be an output, with the role's unit.
    """
    offered = {p.name: p for p in r.offers}
    have = {p.name: p for p in outputs}
    inputs = tuple(inputs)
    problems = []
    foreign = [p for p in inputs if p.name not in offered]
    if foreign:
        problems.append(f"inputs {_ports(foreign)} are not offered (the role offers "
                        f"{_ports(r.offers) or 'no inputs'})")
    problems += [f"input {p.name} is in {p.unit}, the role offers it in {offered[p.name].unit}"
                 for p in inputs if p.name in offered and offered[p.name].unit != p.unit]
    missing = [p for p in r.needs if p.name not in have]
    if missing:
        problems.append(f"outputs {_ports(missing)} are missing")
    problems += [f"output {p.name} is in {have[p.name].unit}, the role needs {p.unit}"
                 for p in r.needs if p.name in have and have[p.name].unit != p.unit]
    return problems


def source_role(port: str, filled: Mapping[str, object] | Iterable[str]) -> str | None:
    """The role whose needed outputs include ``port``, among the roles ``filled``.

    ``None`` if no filled role provides it (a reference signal with no player: the
    master's feed; ``i_c`` with no contour controller: an open input).
    """
    names = set(filled)
    for r in ROLES:
        if r.name in names and any(p.name == port for p in r.needs):
            return r.name
    return None
