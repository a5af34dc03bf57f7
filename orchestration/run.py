"""The Python API for one closed-loop run: a reference table in, :class:`Results` out.

>>> from orchestration.run import run                              # doctest: +SKIP
>>> res = run("ref.csv", contour=True, backend="fmi")              # doctest: +SKIP
>>> res.metrics["mean_abs_e_n_um"], res.df[["t", "e_n", "e_t"]]    # doctest: +SKIP

The CLI's ``contouring run`` is a thin layer over :func:`run`.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD
from components.reference import MAX_LOOK_AHEAD
from components.roles import REFERENCE
from components.table import FILE_NAME
from orchestration.engines.cache import (
    DEFAULT_FMU_DIR,
    DEFAULT_FMU_DIRS,
    RebuildWarning,
    build_paper_fmus,
    ensure_fmus,
    fmu_backend,
)
from orchestration.engines.master import MasterError, direct_factory, simulate
from orchestration.engines.prerun import RunError, check_reference, check_run
from orchestration.engines.slaves import SlaveError
from orchestration.results import Results, to_results
from orchestration.system import GAUSS_SEIDEL, REFERENCE_SIGNALS, Component, System, build_system
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

__all__ = ["BACKENDS", "DEFAULT_FMU_DIR", "DEFAULT_FMU_DIRS", "FMI_BACKENDS", "REFERENCE_SOURCES",
           "RebuildWarning", "RunError", "build_paper_fmus", "build_system", "check_reference",
           "ensure_fmus", "fmu_backend", "load_reference", "run"]

BACKENDS = ("fmi", "fmi3", "direct")
#: The FMI version of each FMU backend.
FMI_BACKENDS = {"fmi": 2, "fmi3": 3}
#: Where the references come from: fed by the master from the table, or played by a
#: TrajectoryReference component (the FMU carrying the table, or its component directly).
REFERENCE_SOURCES = ("master", "player")


def load_reference(reference: ReferenceTable | str | Path) -> ReferenceTable:
    """A :class:`ReferenceTable` from a table or a CSV path."""
    if isinstance(reference, ReferenceTable):
        return reference
    return ReferenceTable.read_csv(reference)


def run(
    reference: ReferenceTable | str | Path,
    *,
    contour: bool = True,
    blocks: Mapping[str, str | None] | None = None,
    backend: str = "fmi",
    order: str = GAUSS_SEIDEL,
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
    blocks : mapping, optional
        The block of a role of the loop (:mod:`components.roles`), ``{"Contour":
        "SlidingModeContour"}``, ``{"Contour": "none"}`` for no contour controller; the
        paper's blocks by default.  A block whose ports do not fit its role is refused
        before anything runs.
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
            player = Component(REFERENCE, "TrajectoryReference",
                               {"table": str(table_csv), "v_ahead": v_ahead, "a_ahead": a_ahead})
            system = build_system(table, contour, parameters, player, blocks)
            signals: dict[str, np.ndarray] = {}
        else:
            system = build_system(table, contour, parameters, blocks=blocks)
            fed = table.shifted(v_ahead, a_ahead)
            signals = {s: fed[s].to_numpy() for s in REFERENCE_SIGNALS}
        # once, before any FMU is looked for (the master is told: checked=True)
        check_run(table, system, step_size)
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


def _progress(n: int, enabled: bool) -> tuple[Any, Callable[[int], None] | None]:
    if not enabled or n <= 20000:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=n, unit="step", unit_scale=True, leave=False)

    def update(k: int) -> None:
        bar.update(k - bar.n)

    return bar, update
