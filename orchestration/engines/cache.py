"""The FMU cache every engine may use: the default FMU folders, built when stale.

``contouring fmus build`` writes :data:`fmus.build.DEFAULT_OUTS`; a run, an SSP export or a
container with no FMU folder given uses those, rebuilt (with a :class:`RebuildWarning`)
when missing, built from other sources or carrying start values other than the defaults
(an FMU built with tuned gains is never handed to a run of the defaults).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from components.catalogue import spec
from components.common.errors import NamesParameters
from fmus import DEFAULT_OUTS, PLAYER
from orchestration.system import System, paper_system

#: Default FMU directory per FMI version: the FMU cache in the user's cache folder
#: (:func:`fmus.cache_dir`; ``contouring fmus build`` writes there too).
DEFAULT_FMU_DIRS = DEFAULT_OUTS
DEFAULT_FMU_DIR = DEFAULT_FMU_DIRS[2]


class RebuildWarning(NamesParameters, UserWarning):
    """The default FMU folder was (re)built: its FMUs were missing or from other sources."""


def fmu_backend(fmi_version: int = 2) -> Callable[[str | Path], Any]:
    """The FMU factory of an FMI version: ``fmu_factory(fmu_dir)`` of
    :mod:`orchestration.engines.fmu_slave` (2) or :mod:`orchestration.engines.fmu3_slave` (3)."""
    if fmi_version == 3:
        from orchestration.engines.fmu3_slave import fmu3_factory

        return fmu3_factory
    from orchestration.engines.fmu_slave import fmu_factory

    return fmu_factory


def ensure_fmus(fmu_dir: Path, fmi_version: int = 2, own_fmus: bool = True,
                names: Collection[str] | None = None) -> Path:
    """Build into ``fmu_dir`` the FMUs that are missing, not from these sources or not of
    the catalogue's default start values (of ``names`` only, when given).

    Only the stale ones are rebuilt (:func:`fmus.build.stale_fmus`), never run, with a
    :class:`RebuildWarning` (which says ``fmu_dir`` runs FMUs of one's own when the
    caller takes one: ``own_fmus``); a TrajectoryReference FMU built here carries the
    paper circle (:func:`build_paper_fmus`).
    """
    from fmus.build import stale_fmus

    stale = [n for n in stale_fmus(fmu_dir, fmi_version=fmi_version) if names is None or n in names]
    if stale:
        hint = "; give fmu_dir to run FMUs of your own" if own_fmus else ""
        warnings.warn(RebuildWarning(f"building {', '.join(stale)} into {fmu_dir} (missing, damaged, "
                                     f"built from other sources or with other start values){hint}",
                                     parameters=("fmu_dir",) if own_fmus else ()),
                      stacklevel=2)
        build_paper_fmus(fmu_dir, stale, fmi_version=fmi_version)
    return fmu_dir


def build_paper_fmus(fmu_dir: str | Path, names: Sequence[str] | None = None,
                     overwrite: bool = True, fmi_version: int = 2,
                     start_values: Mapping[str, Mapping[str, Any]] | None = None,
                     origin: Mapping[str, Any] | None = None,
                     native: bool = False) -> dict[str, Path]:
    """:func:`fmus.build.build_fmus` with the circle of Experiment 1 as the default table.

    The TrajectoryReference FMU carries :func:`trajectory.circle.paper_circle` (the
    ``fmus`` package makes no trajectory of its own); ``start_values`` and ``origin`` are
    :func:`fmus.build.build_fmus`'s (see :func:`start_values`).  With ``native``, the
    native FMUs (:func:`fmus.native.build.build_native_fmus`: C, no Python) of the blocks
    the core has.
    """
    from trajectory.circle import paper_circle

    if native:
        from fmus.native.build import build_native_fmus as build
    else:
        from fmus.build import build_fmus as build
    table = paper_circle() if names is None or PLAYER in names else None
    return build(fmu_dir, table, names, overwrite=overwrite, fmi_version=fmi_version,
                 start_values=start_values, origin=origin)


def loop_fmus(system: System, table: Any, work: Path, fmi_version: int = 2,
              native: bool = False) -> dict[str, Path]:
    """The FMUs of a loop whose player plays ``table``, by block kind, for an archive (the
    SSP export, the container FMU): the block that plays the table (TrajectoryReference or
    RepetitiveControl) built carrying ``table`` into ``work``, every other block's from the
    FMU cache (built there if stale; the cache's own player is not built for it); with
    ``native`` every block's native FMU, built into ``work``.
    """
    kinds = sorted({c.kind for c in system.components})
    if native:
        from fmus.native.build import build_native_fmus

        return build_native_fmus(work, table, names=kinds, fmi_version=fmi_version)
    from fmus.build import build_fmus

    players = [k for k in kinds if spec(k).plays_table]  # each carries the table
    others = [k for k in kinds if k not in players]
    cache = ensure_fmus(DEFAULT_FMU_DIRS[fmi_version], fmi_version, own_fmus=False, names=others)
    fmus = {kind: cache / f"{kind}.fmu" for kind in others}
    if players:
        fmus.update(build_fmus(work, table, names=players, fmi_version=fmi_version))
    return fmus


def start_values(parameters: Mapping[str, Any],
                 blocks: Mapping[str, str | None] | None = None) -> dict[str, dict[str, Any]]:
    """The FMU start values of loop parameters: ``{"Contour.k1": 12.5}`` in the loop of
    ``blocks`` (:func:`orchestration.system.paper_system`; the paper's by default) ->
    ``{"SlidingModeContour": {"k1": 12.5}}``, the ``start_values`` of
    :func:`fmus.build.build_fmus`. The values are those a run with these ``parameters``
    gives its components (:meth:`~orchestration.system.System.with_parameters`).

    Raises
    ------
    orchestration.system.SystemDescriptionError
        For a component the loop does not have, or a parameter its block does not.
    """
    system = paper_system(blocks=blocks).with_parameters(parameters)
    return {c.kind: dict(c.parameters) for c in system.components if c.parameters}
