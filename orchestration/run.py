"""The Python API for one closed-loop run: a reference table in, :class:`Results` out.

>>> from orchestration.run import run                              # doctest: +SKIP
>>> res = run("ref.csv", contour=True, backend="fmi")              # doctest: +SKIP
>>> res.metrics["mean_abs_e_n_um"], res.df[["t", "e_n", "e_t"]]    # doctest: +SKIP

The CLI's ``contouring run`` is a thin layer over :func:`run`.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from typing import Any

from components.catalogue import SAMPLE_PERIOD, spec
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
from orchestration.engines.prerun import RunError, check_reference
from orchestration.engines.run_description import (
    REFERENCE_SOURCES,
    RunDescription,
    describe,
    load_reference,
)
from orchestration.engines.slaves import (
    SlaveError,
    TableSlave,
    block_maker,
    memory_columns,
    plays_run_table,
)
from orchestration.results import Results, to_results
from orchestration.system import GAUSS_SEIDEL, build_system
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

__all__ = ["BACKENDS", "DEFAULT_FMU_DIR", "DEFAULT_FMU_DIRS", "FMI_BACKENDS", "REFERENCE_SOURCES",
           "RebuildWarning", "RunDescription", "RunError", "build_paper_fmus", "build_system",
           "check_reference", "describe", "ensure_fmus", "execute", "fmu_backend",
           "load_reference", "run"]

BACKENDS = ("fmi", "fmi3", "direct")
#: The FMI version of each FMU backend.
FMI_BACKENDS = {"fmi": 2, "fmi3": 3}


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
        Look-ahead of Section 3.3 in samples, 0 .. ``components.reference.MAX_LOOK_AHEAD``
        (10) (paper: 1 and 2;
        0 = off; fractions are interpolated, ``a_ahead = 0.5`` feeds the mean acceleration
        over the sample).
    reference_source : {"master", "player"}
        The master feeds the table's references (default), or a TrajectoryReference
        component plays them: its block handed the table in memory on the direct
        backend, the TrajectoryReference FMU with the FMU backend (its parameter
        ``table`` naming the table written once for the run, so no FMU is rebuilt).  Both
        give the same result.

    Every argument but the backend and the FMU folder is the run's description,
    validated once before anything is built
    (:func:`orchestration.engines.run_description.describe`).
    progress : bool
        Show a progress bar for runs longer than 20 000 steps (2 s).

    Returns
    -------
    Results
        Complete or, if a slave failed, everything up to the failure with
        ``complete = False``.
    """
    if backend not in BACKENDS:
        raise RunError(f"backend must be one of {list(BACKENDS)}, got {backend!r}",
                       parameters=("backend",))
    description = describe(reference, contour=contour, blocks=blocks, parameters=parameters,
                           step_size=step_size, v_ahead=v_ahead, a_ahead=a_ahead,
                           source=reference_source, order=order)
    return execute(description, backend=backend, fmu_dir=fmu_dir, progress=progress,
                   label=label)


def execute(description: RunDescription, *, backend: str = "fmi",
            fmu_dir: str | Path | None = None, progress: bool = False,
            label: str | None = None) -> Results:
    """Run a validated :class:`~orchestration.engines.run_description.RunDescription` on
    ``backend`` (as :func:`run` does after describing the run); nothing of the description
    is checked again.

    The table reaches every block that plays the run's table (the player, the repetitive
    controller, their ``table`` parameter left empty:
    :func:`~orchestration.engines.slaves.plays_run_table`) in memory on the direct
    backend; an FMU reads it from a file (an FMU's only way in), written once for the run.
    """
    system, table = description.system, description.table
    players = {c.name: spec(c.kind).resource[0] for c in system.components if plays_run_table(c)}
    with contextlib.ExitStack() as stack:
        factory: Callable[[str, str], Any] = direct_factory
        if backend in FMI_BACKENDS:
            version = FMI_BACKENDS[backend]
            users = fmu_dir is not None  # the user's FMUs: their descriptions must be their slaves'
            fmu_dir = Path(fmu_dir) if fmu_dir is not None else ensure_fmus(DEFAULT_FMU_DIRS[version],
                                                                           version)
            try:
                if users:
                    from orchestration.engines.fmu_check import check_fmu_dir

                    check_fmu_dir(fmu_dir, [c.kind for c in system.components])
                factory = fmu_backend(version)(fmu_dir)
            except SlaveError as exc:
                raise RunError(str(exc)) from exc
            if players:
                tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="contouring-run-")))
                csv = str(table.to_csv(tmp / FILE_NAME))
                system = system.with_parameters({f"{n}.{p}": csv for n, p in players.items()})
        elif players:
            factory = _playing(table, factory, players)
        n = description.n_steps
        bar, callback = _progress(n, progress)
        try:
            raw = simulate(system, description.fed(), step_size=description.step_size,
                           mode=description.order, n_steps=n, slave_factory=factory,
                           progress=callback, checked=True)
        except MasterError as exc:
            raise RunError(str(exc)) from exc
        finally:
            if bar is not None:
                bar.close()
    return to_results(raw, table, system, backend=backend, look_ahead=description.look_ahead,
                      label=label)


def _playing(table: ReferenceTable, factory: Callable[[str, str], Any],
             players: Collection[str]) -> Callable[[str, str], Any]:
    """``factory`` with the components ``players`` (blocks that play a table) given
    ``table`` in memory."""
    columns = memory_columns(table)

    def make(name: str, kind: str) -> Any:
        if name in players:  # the direct backend: the block, or its C on the core
            return TableSlave(name, kind, columns, block_maker(kind))
        return factory(name, kind)

    return make


def _progress(n: int, enabled: bool) -> tuple[Any, Callable[[int], None] | None]:
    if not enabled or n <= 20000:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=n, unit="step", unit_scale=True, leave=False)

    def update(k: int) -> None:
        bar.update(k - bar.n)

    return bar, update
