"""The parsed sweep: its dataclasses (:class:`Base`, :class:`Axis`, :class:`Point`,
:class:`Sweep`), the columns of ``results.csv`` and the run ids' hash.

Nothing here reads a file or checks a value: :mod:`orchestration.sweep.spec` makes these
objects from a sweep file, :mod:`orchestration.sweep.expand` expands the axes into points.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from components.catalogue import SAMPLE_PERIOD
from components.roles import CONTOUR
from orchestration.results.metrics import METRIC_KEYS
from orchestration.system import GAUSS_SEIDEL

#: Columns of the metrics in ``results.csv`` (um, from :func:`orchestration.results.metrics.summarize`).
METRICS = METRIC_KEYS
#: Columns of ``results.csv`` with the feed and size of each run's reference table, SI
#: like the axis columns (the metrics are the one exception: um, as the name says).
REFERENCE_COLUMNS = {"feed": "reference_feed_m_s", "size": "reference_size_m"}
#: The component of the contour controller: its parameters do nothing with the
#: acceleration controller alone (``Contour.enabled = false``).
CONTOUR_COMPONENT = CONTOUR


@dataclass(frozen=True)
class Base:
    """One base case: a shape image with its trajectory fields, or a reference table.

    Attributes
    ----------
    name : str
        Name in the results table (``circle``).
    image, reference : Path or None
        Exactly one is set.
    trajectory : dict
        Keyword arguments of :func:`trajectory.pipeline.generate_reference` (SI units).
    digest : str
        SHA-1 of the image or table bytes, part of every run id.
    """

    name: str
    image: Path | None
    reference: Path | None
    trajectory: Mapping[str, Any]
    digest: str


@dataclass(frozen=True)
class Axis:
    """One swept quantity.

    Attributes
    ----------
    name : str
        Its column in the results table.
    targets : tuple of str
        ``"Plant.M.x"`` or ``"trajectory.feed"``; all move together.
    values : tuple
        Grid values (or factors); empty for a random axis.
    factors : bool
        ``values`` multiply each target's nominal value.
    random : tuple or None
        ``("uniform" | "loguniform", low, high)``.
    unit : str
    """

    name: str
    targets: tuple[str, ...]
    values: tuple[Any, ...] = ()
    factors: bool = False
    random: tuple[str, float, float] | None = None
    unit: str = "1"

    @property
    def contour_only(self) -> bool:
        """Every target is a contour-controller parameter: the axis does not change an
        acceleration-only run (:data:`CONTOUR_COMPONENT`)."""
        return all(t.partition(".")[0] == CONTOUR_COMPONENT for t in self.targets)

    @property
    def label(self) -> str:
        """Axis label for plots and tables, with its unit (mm/s and mm for feed and size)."""
        return f"{self.name} [{display_scale(self)[1]}]"


def display_scale(axis: Axis) -> tuple[float, str]:
    """Factor and unit to show an axis with: mm/s for speeds, mm for lengths, else SI."""
    if axis.factors:
        return 1.0, "x nominal"
    return {"m/s": (1e3, "mm/s"), "m": (1e3, "mm")}.get(axis.unit, (1.0, axis.unit))


@dataclass(frozen=True)
class Point:
    """One run of a sweep, everything a worker needs (small and picklable)."""

    index: int
    run_id: str
    base: str
    controller: str
    axes: Mapping[str, Any]
    parameters: Mapping[str, Any]
    trajectory: Mapping[str, Any]
    image: str | None
    reference: str | None
    trajectory_key: str
    #: The block of the contour role (None: the paper's; see ``[sweep] contour``).
    contour: str | None = None
    #: The learning block of the Reference role (None: the master's feed; ``[sweep] learn``).
    learn: str | None = None


@dataclass(frozen=True)
class Sweep:
    """A parsed and validated sweep (see :mod:`orchestration.sweep` for the file format)."""

    name: str
    description: str
    bases: tuple[Base, ...]
    controllers: tuple[str, ...]
    axes: tuple[Axis, ...]
    parameters: Mapping[str, Any]
    backend: str = "fmi"
    order: str = GAUSS_SEIDEL
    feedback: str = "parallel"
    combine: str = "grid"
    samples: int = 0
    seed: int = 0
    timeseries: bool = False
    step_size: float = SAMPLE_PERIOD
    source: Path | None = None
    points: tuple[Point, ...] = field(default=(), repr=False)
    #: The blocks of the contour role the contour runs take, one run each (``[sweep]
    #: contour``); ``(None,)``: the paper's, and no ``contour`` column.
    contours: tuple[str | None, ...] = (None,)
    #: The learning block every run takes (``[sweep] learn``); None: none, no ``learn`` column.
    learn: str | None = None

    @property
    def columns(self) -> list[str]:
        """Columns of ``results.csv``."""
        blocks = ([] if self.contours == (None,) else ["contour"]) + \
            ([] if self.learn is None else ["learn"])
        return ["run_id", "index", "base", "controller", *blocks, *(a.name for a in self.axes),
                *REFERENCE_COLUMNS.values(), *METRICS, "steps", "simulated_time_s", "wall_time_s",
                "status", "error", "warning", "worker", "finished_at"]

    @property
    def fingerprint(self) -> str:
        """A hash of what the sweep runs (its columns and every run id): two sweep files
        with the same fingerprint make the same ``results.csv``."""
        return digest({"columns": self.columns, "runs": sorted(p.run_id for p in self.points)})


def digest(obj: Any) -> str:
    """A short stable hash of a JSON-able ``obj`` (run ids, trajectory keys, fingerprints)."""
    text = json.dumps(obj, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:12]
