"""The Python API for one closed-loop run: a reference table in, :class:`Results` out.

>>> from orchestration.run import run                              # doctest: +SKIP
>>> res = run("ref.csv", contour=True, backend="fmi")              # doctest: +SKIP
>>> res.metrics["mean_abs_e_n_um"], res.df[["t", "e_n", "e_t"]]    # doctest: +SKIP

The CLI's ``contouring run`` is a thin layer over :func:`run`.
"""

from __future__ import annotations

import math
import tempfile
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD
from components.parameters import ParameterError
from components.reference import MAX_LOOK_AHEAD
from components.table import FILE_NAME
from fmus import cache_dir
from orchestration.engines.master import MasterError, direct_factory, simulate
from orchestration.engines.slaves import SlaveError, check_parameters, default_parameters
from orchestration.results import Results, to_results
from orchestration.system import REFERENCE_SIGNALS, Component, System, paper_system
from trajectory.errors import NamesParameters
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

BACKENDS = ("fmi", "fmi3", "direct")
#: The FMI version of each FMU backend.
FMI_BACKENDS = {"fmi": 2, "fmi3": 3}
#: Where the references come from: fed by the master from the table, or played by a
#: TrajectoryReference component (the FMU carrying the table, or its component directly).
REFERENCE_SOURCES = ("master", "player")
#: Units of the columns that are not a block output: time, the references (as the
#: reference player declares them) and the true contour error.
#: Default FMU directory of each FMI version: the FMU cache in the user's cache folder
#: (:func:`fmus.build.cache_dir`; ``contouring fmus build`` writes there too).
DEFAULT_FMU_DIRS = {v: cache_dir(v) for v in (2, 3)}
DEFAULT_FMU_DIR = DEFAULT_FMU_DIRS[2]


class RunError(NamesParameters, ValueError):
    """A run cannot start: the message names the input and what was expected.

    ``parameters`` are the parameters the message names (``("sample_time",)``), by their
    Python names, for a front end to name its own flags.
    """


class RebuildWarning(NamesParameters, UserWarning):
    """The default FMU folder was (re)built: its FMUs were missing or from other sources."""


def load_reference(reference: ReferenceTable | str | Path) -> ReferenceTable:
    """A :class:`ReferenceTable` from a table or a CSV path."""
    if isinstance(reference, ReferenceTable):
        return reference
    return ReferenceTable.read_csv(reference)


def check_reference(table: ReferenceTable, step_size: float) -> None:
    """Refuse a table whose sample time differs from the master's step.

    Finite values and a uniform time column are guaranteed by :class:`ReferenceTable`
    itself (it refuses anything else when it is made or read).
    """
    if not math.isclose(table.sample_time, step_size, rel_tol=1e-9):
        raise RunError(
            f"reference sample time {table.sample_time!r} s differs from the master step "
            f"{step_size!r} s; regenerate the table with sample_time {step_size}",
            parameters=("sample_time",))


def check_travel(table: ReferenceTable, system: System) -> None:
    """Refuse a reference that leaves the travel of the system's stage (``Plant.travel.*``).

    The stage would stop at its end stops part-way through the run; better to say so
    before it starts.
    """
    for comp in system.components:
        if comp.kind != "XYStage":
            continue
        params = {**default_parameters(comp.kind), **dict(comp.parameters)}
        for axis in ("x", "y"):
            q = table.data[f"q_ref.{axis}"].to_numpy()
            travel = float(params[f"travel.{axis}"])
            lo, hi = float(q.min()), float(q.max())
            if lo < -travel or hi > travel:
                raise RunError(
                    f"the reference's {axis} spans {lo * 1e3:.4g} .. {hi * 1e3:.4g} mm, beyond the "
                    f"travel +/-{travel * 1e3:.4g} mm of {comp.name}.travel.{axis}: make the "
                    f"shape smaller (the trajectory's size) or set {comp.name}.travel.{axis}",
                    parameters=("size",))


def build_system(
    table: ReferenceTable,
    contour: bool = True,
    parameters: Mapping[str, Any] | None = None,
    player: Component | None = None,
) -> System:
    """The paper's loop with the plant starting at the reference's first point.

    ``parameters`` are ``{"Plant.M.x": 0.35, ...}``; they override the start position too.
    ``player`` is a TrajectoryReference component to play the reference (see
    :func:`orchestration.system.paper_system`).
    """
    start = {"Plant.q0.x": float(table.data["q_ref.x"].iloc[0]),
             "Plant.q0.y": float(table.data["q_ref.y"].iloc[0])}
    return paper_system(contour, player).with_parameters({**start, **(parameters or {})})


def run(
    reference: ReferenceTable | str | Path,
    *,
    contour: bool = True,
    backend: str = "fmi",
    order: str = "gauss-seidel",
    parameters: Mapping[str, Any] | None = None,
    v_ahead: float = PAPER_V_AHEAD,
    a_ahead: float = PAPER_A_AHEAD,
    step_size: float = SAMPLE_PERIOD,
    fmu_dir: str | Path | None = None,
    reference_source: str = "master",
    label: str | None = None,
    progress: bool = False,
) -> Results:
    """Run the paper's loop (Fig. 4) against a reference table.

    Parameters
    ----------
    reference : ReferenceTable or path
        The table (``contouring trajectory`` writes one); its sample time must equal
        ``step_size``.
    contour : bool
        Contour controller on; off keeps it in the loop with ``enabled = false``.
    backend : {"fmi", "fmi3", "direct"}
        FMI 2.0 FMUs through fmpy (built into ``fmu_dir`` if missing), the FMI 3.0 FMUs
        (``fmpy.fmi3.FMU3Slave``, :mod:`orchestration.engines.fmu3_slave`), or the components
        called directly.
    order : {"gauss-seidel", "jacobi"}
        Execution mode of the master.
    parameters : mapping, optional
        ``{"Plant.M.x": 0.35, "Contour.k1": 5}``; unknown names are refused, naming the
        known ones.
    v_ahead, a_ahead : float
        Look-ahead of Section 3.3 in samples, 0 .. ``MAX_LOOK_AHEAD`` (10) (paper: 1 and 2;
        0 = off; fractions are interpolated, ``a_ahead = 0.5`` feeds the mean acceleration
        over the sample).
    reference_source : {"master", "player"}
        The master feeds the table's references (default), or a TrajectoryReference
        component plays them (the TrajectoryReference FMU with the FMU backend), its
        parameter ``table`` set to this table, so no FMU is rebuilt.  Both give the same
        result.
    progress : bool
        Show a progress bar for runs longer than 20 000 steps (2 s).

    Returns
    -------
    Results
        Complete or, if a slave failed, everything up to the failure with
        ``complete = False``.
    """
    if backend not in BACKENDS:
        raise RunError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    for name, value in (("v_ahead", v_ahead), ("a_ahead", a_ahead)):
        if (isinstance(value, bool) or not isinstance(value, float | int)
                or not 0 <= value <= MAX_LOOK_AHEAD):
            raise RunError(f"{name} must be a number of samples in 0 .. {MAX_LOOK_AHEAD:g}, "
                           f"got {value!r}")
    if not (isinstance(step_size, float | int) and math.isfinite(step_size) and step_size > 0):
        raise RunError(f"step_size must be a positive number of seconds, got {step_size!r}")
    if reference_source not in REFERENCE_SOURCES:
        raise RunError(f"reference_source must be one of {list(REFERENCE_SOURCES)}, "
                       f"got {reference_source!r}")
    table = load_reference(reference)
    check_reference(table, step_size)
    with tempfile.TemporaryDirectory(prefix="contouring-run-") as tmp:
        if reference_source == "player":
            table_csv = table.to_csv(Path(tmp) / FILE_NAME)
            player = Component("Reference", "TrajectoryReference",
                               {"table": str(table_csv), "v_ahead": v_ahead, "a_ahead": a_ahead})
            system = build_system(table, contour, parameters, player)
            signals: dict[str, np.ndarray] = {}
        else:
            system = build_system(table, contour, parameters)
            fed = table.shifted(v_ahead, a_ahead)
            signals = {s: fed[s].to_numpy() for s in REFERENCE_SIGNALS}
        try:  # once, before any FMU is looked for (the master is told: checked=True)
            check_parameters(system.components)
        except ParameterError as exc:
            raise RunError(str(exc)) from exc
        check_travel(table, system)
        return _execute(system, table, signals, backend=backend, order=order,
                        step_size=step_size, fmu_dir=fmu_dir, progress=progress, label=label,
                        look_ahead={"v_ahead": v_ahead, "a_ahead": a_ahead,
                                    "source": reference_source})


def _execute(system: System, table: ReferenceTable, signals: Mapping[str, np.ndarray], *,
             backend: str, order: str, step_size: float, fmu_dir: str | Path | None,
             progress: bool, label: str | None, look_ahead: Mapping[str, Any]) -> Results:
    factory = direct_factory
    if backend in FMI_BACKENDS:
        version = FMI_BACKENDS[backend]
        users = fmu_dir is not None  # the user's FMUs: their descriptions must be their slaves'
        fmu_dir = Path(fmu_dir) if fmu_dir is not None else ensure_fmus(DEFAULT_FMU_DIRS[version], version)
        try:
            if users:
                from orchestration.engines.fmu_check import check_fmu_dir

                check_fmu_dir(fmu_dir, [c.kind for c in system.components])
            factory = fmu_backend(version)(fmu_dir)
        except SlaveError as exc:
            raise RunError(str(exc)) from exc
    n = len(table)
    bar, callback = _progress(n, progress)
    try:
        raw = simulate(system, signals, step_size=step_size, mode=order, n_steps=n,
                       slave_factory=factory, progress=callback, checked=True)
    except MasterError as exc:
        raise RunError(str(exc)) from exc
    finally:
        if bar is not None:
            bar.close()
    return to_results(raw, table, system, backend=backend,
                      look_ahead=look_ahead, label=label)


def fmu_backend(fmi_version: int = 2) -> Callable[[str | Path], Any]:
    """The FMU factory of an FMI version: ``fmu_factory(fmu_dir)`` of
    :mod:`orchestration.engines.fmu_slave` (2) or :mod:`orchestration.engines.fmu3_slave` (3)."""
    if fmi_version == 3:
        from orchestration.engines.fmu3_slave import fmu3_factory

        return fmu3_factory
    from orchestration.engines.fmu_slave import fmu_factory

    return fmu_factory


def ensure_fmus(fmu_dir: Path, fmi_version: int = 2) -> Path:
    """Build into ``fmu_dir`` the FMUs that are missing or not from these sources.

    Only the stale ones are rebuilt (:func:`fmus.build.stale_fmus`), never run, with a
    :class:`RebuildWarning`; a TrajectoryReference FMU built here carries the paper circle
    (:func:`build_paper_fmus`).
    """
    from fmus.build import stale_fmus

    stale = stale_fmus(fmu_dir, fmi_version=fmi_version)
    if stale:
        warnings.warn(RebuildWarning(f"building {', '.join(stale)} into {fmu_dir} (missing, damaged "
                                     f"or built from other sources); give fmu_dir to run FMUs of "
                                     f"your own", parameters=("fmu_dir",)), stacklevel=2)
        build_paper_fmus(fmu_dir, stale, fmi_version=fmi_version)
    return fmu_dir


def build_paper_fmus(fmu_dir: str | Path, names: Sequence[str] | None = None,
                     overwrite: bool = True, fmi_version: int = 2) -> dict[str, Path]:
    """:func:`fmus.build.build_fmus` with the circle of Experiment 1 as the default table.

    The TrajectoryReference FMU carries :func:`trajectory.circle.paper_circle` (the
    ``fmus`` package makes no trajectory of its own).
    """
    from fmus.build import build_fmus
    from trajectory.circle import paper_circle

    with tempfile.TemporaryDirectory(prefix="contouring-circle-") as tmp:
        return build_fmus(fmu_dir, paper_circle().to_csv(Path(tmp) / FILE_NAME), names,
                          overwrite=overwrite, fmi_version=fmi_version)


def _progress(n: int, enabled: bool) -> tuple[Any, Callable[[int], None] | None]:
    if not enabled or n <= 20000:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=n, unit="step", unit_scale=True, leave=False)

    def update(k: int) -> None:
        bar.update(k - bar.n)

    return bar, update
