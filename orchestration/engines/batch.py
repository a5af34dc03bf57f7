"""The batched direct backend: N runs of the loop stepped in lockstep as numpy arrays.

The N runs share one reference table (N parameter sets and block choices on one
trajectory), or each has its own: references of different lengths are padded (their last
sample held) and each run stops being stepped into its metrics at the end of its own
reference, so its metrics, reversal windows and contour error are those of its own path
and its state beyond its end is never read.

This module is the API and its checks: :func:`run_batch` checks the batch's settings as
:func:`orchestration.run.run` does (the same refusal, raised), describes each run
(:func:`orchestration.engines.run_description.describe`: its system, parameters, blocks
and path, each distinct set of values checked once) and refuses a run alone
(``outcome.refused``, as :func:`orchestration.run.run` would have raised it), then steps
the others together.  The loop is :mod:`orchestration.engines.batch_loop` (each block the
one the FMUs and the direct backend run, through its array protocol
:mod:`components.arrays`, the runs grouped by component, block and wiring; the master's
Gauss-Seidel or Jacobi order and alignment); the running metrics are
:mod:`orchestration.engines.batch_metrics`.  A run differs from its scalar run only where
numpy's ``exp``, ``sin`` or ``hypot`` round differently from the C library's (see
:mod:`components.arrays`): a test checks 1e-12 relative on a batch that mixes parameter
values, both readings of Eq. 21, blocks in the contour role and friction on and off.

Memory: the metrics of every run (:func:`orchestration.results.metrics.summarize`: mean
absolute, RMS and maximum of e_n, e_t and the true contour error, the saturated fraction
and the reversal peaks) accumulate as the batch steps, so a run costs a few hundred bytes
and its cost does not grow with N; the full time series is kept only for the runs in
``keep`` and returned as :class:`Results` equal to the direct backend's.  A run that fails
(the stage leaves its travel, a NaN) stops there as it would alone: its metrics cover the
steps before, its error says where and why in the words of the direct backend, and the
other runs go on.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from components.arrays import has_array_step
from components.catalogue import SAMPLE_PERIOD, spec
from orchestration.engines.batch_loop import XP, Loop, lockstep, prepare
from orchestration.engines.master import MasterError
from orchestration.engines.prerun import RunError, check_reference
from orchestration.engines.run_description import RunDescription, check_settings, describe
from orchestration.results import Results, to_results
from orchestration.system import GAUSS_SEIDEL, REFERENCE_SIGNALS, SystemDescriptionError
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

#: The most bytes a batch may hold at once (every run's state and metric buffers, the
#: series kept), a third of this 24 GiB machine: a larger batch is refused before anything
#: is built (``docs/reliability.md``, "Resource bounds"); split it (a sweep does, by its
#: chunk size) or keep fewer series.
MAX_BATCH_BYTES = 8 * 2**30
#: A run's state and metric buffers, rounded up from the ~15 kB measured
#: (``docs/performance.md``, bench_batch-4).
RUN_BYTES = 16_000
#: The signals a kept run records per step, rounded up (the paper loop records about 40).
KEPT_SIGNALS = 64


def batch_bytes(n_runs: int, steps: int, n_keep: int, n_series: int) -> int:
    """The memory a batch of ``n_runs`` runs of ``steps`` steps holds at once, from above:
    the runs' state, ``n_keep`` full records and ``n_series`` signals kept for every run
    (8 bytes a value)."""
    return n_runs * RUN_BYTES + 8 * steps * (n_keep * KEPT_SIGNALS + n_series * n_runs)


@dataclass
class BatchRun:
    """One run of a batch: the controller, the parameter values and the blocks (as for
    :func:`orchestration.run.run`: ``{"Plant.M.x": 0.35, ...}``, ``{"Contour": "none"}``)."""

    contour: bool = True
    parameters: Mapping[str, Any] | None = None
    blocks: Mapping[str, str | None] | None = field(default=None)


@dataclass
class BatchOutcome:
    """What a batch gives for one run.

    ``error`` is None for a complete run; ``refused`` is the exception when the run could
    not start (a bad parameter value, a reference beyond the travel), as
    :func:`orchestration.run.run` would have raised it; ``results`` is the full time
    series (only for the runs asked for).
    """

    metrics: dict[str, float]
    steps: int
    simulated_time_s: float
    wall_time_s: float
    error: str | None = None
    refused: Exception | None = None
    results: Results | None = None
    #: The signals asked for in ``run_batch(series=...)``, one value per step of the run.
    series: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return self.error is None and self.refused is None



def run_batch(
    reference: ReferenceTable | Sequence[ReferenceTable],
    runs: Sequence[BatchRun],
    *,
    order: str = GAUSS_SEIDEL,
    v_ahead: float = PAPER_V_AHEAD,
    a_ahead: float = PAPER_A_AHEAD,
    step_size: float = SAMPLE_PERIOD,
    keep: Collection[int] = (),
    labels: Sequence[str | None] | None = None,
    progress: Callable[[int], None] | None = None,
    series: Sequence[str] = (),
) -> list[BatchOutcome]:
    """Run every run of ``runs`` against ``reference`` in lockstep.

    Parameters
    ----------
    reference : ReferenceTable or sequence of ReferenceTable
        Shared by all runs, or one per run (``len(runs)`` of them, of any lengths: each
        run is stepped, measured and recorded over its own reference's steps only); every
        sample time must equal ``step_size``.
    runs : sequence of BatchRun
    order : {"gauss-seidel", "jacobi"}
        Execution mode, as the master's.
    v_ahead, a_ahead : float
        Look-ahead of Section 3.3 in samples, as for :func:`orchestration.run.run`.
    keep : collection of int
        Indices of the runs whose full time series is returned (``outcome.results``).
    labels : sequence, optional
        The label of each kept run's results.
    progress : callable, optional
        Called with the number of steps done, every 1000 steps.
    series : sequence of str
        Signals (``"Controller.i.x"``) whose series is kept for *every* run
        (``outcome.series``, row k as a record's): a few signals cost 8 bytes a step each,
        where ``keep`` records them all.

    Returns
    -------
    list of BatchOutcome
        One per run, in the order of ``runs``.
    """
    # the settings once for the batch, refused as run() refuses them
    check_settings(step_size=step_size, v_ahead=v_ahead, a_ahead=a_ahead, order=order)
    if isinstance(reference, ReferenceTable):
        references = [reference] * len(runs)
    else:
        references = list(reference)
        if len(references) != len(runs):
            raise RunError(f"reference: one table per run expected ({len(runs)} runs), got "
                           f"{len(references)} tables", parameters=("reference",))
    distinct: dict[int, ReferenceTable] = {id(t): t for t in references}
    for table in distinct.values():
        if not isinstance(table, ReferenceTable):
            raise RunError(f"reference: a ReferenceTable expected, got {type(table).__name__}",
                           parameters=("reference",))
    steps = max((len(t) for t in distinct.values()), default=0)
    n_keep = len({k for k in keep if 0 <= k < len(runs)})
    need = batch_bytes(len(runs), steps, n_keep, len(series))
    if need > MAX_BATCH_BYTES:
        raise RunError(f"a batch of {len(runs)} runs of {steps} steps keeping {n_keep} records "
                       f"and {len(series)} series would hold about {need / 2**30:.3g} GiB, more "
                       f"than the {MAX_BATCH_BYTES / 2**30:.3g} GiB a batch may use here: give "
                       f"fewer runs, keep or series", ("runs", "keep", "series"))
    for table in distinct.values():  # a table refused is the batch's error, as run()'s
        check_reference(table, step_size)
    outcomes: list[BatchOutcome | None] = [None] * len(runs)
    descriptions: list[RunDescription] = []
    index: list[int] = []
    checked: dict[Any, Any] = {}  # each check of a set of values made once (the blocks' too)
    for r, run in enumerate(runs):
        try:
            description = describe(references[r], contour=run.contour, blocks=run.blocks,
                                   parameters=run.parameters, step_size=step_size,
                                   v_ahead=v_ahead, a_ahead=a_ahead, order=order,
                                   cache=checked)
            for comp in description.system.components:
                if not has_array_step(spec(comp.kind).block):
                    raise RunError(f"{comp.name} ({comp.kind}) has no array step (the array "
                                   f"protocol of components.arrays): run it on the direct "
                                   f"or an FMU backend")
        except (RunError, SystemDescriptionError) as exc:
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=exc)
            continue
        descriptions.append(description)
        index.append(r)
    systems = [d.system for d in descriptions]
    if systems:
        fed = {key: table.shifted(v_ahead, a_ahead) for key, table in distinct.items()}
        signals = {key: {s: f[s].to_numpy() for s in REFERENCE_SIGNALS} for key, f in fed.items()}
        keep_set = set(keep)
        keep_local = [j for j, r in enumerate(index) if r in keep_set]
        done = lockstep(systems, [references[r] for r in index],
                        [signals[id(references[r])] for r in index], order, float(step_size),
                        keep_local, progress, checked, series)
        for j, got in enumerate(done):
            r = index[j]
            outcome = BatchOutcome(got.metrics, got.steps, got.steps * float(step_size),
                                   got.wall_time_s, error=got.error, series=got.series)
            if got.raw is not None:
                outcome.results = to_results(got.raw, references[r], systems[j], backend="batch",
                                             look_ahead=descriptions[j].look_ahead,
                                             label=labels[r] if labels else None)
            outcomes[r] = outcome
    return outcomes  # type: ignore[return-value]


__all__ = ["XP", "BatchOutcome", "BatchRun", "Loop", "MasterError", "prepare", "run_batch"]
