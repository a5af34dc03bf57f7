"""The batched direct backend: N runs of the loop stepped in lockstep as numpy arrays.

The N runs share one reference table (N parameter sets and block choices on one
trajectory), or each has its own: references of different lengths are padded (their last
sample held) and each run stops being stepped into its metrics at the end of its own
reference, so its metrics, reversal windows and contour error are those of its own path
and its state beyond its end is never read.

Each block is the one the FMUs and the direct backend run, through its array protocol
(:mod:`components.arrays`: ``array_state``, ``array_outputs``,
``array_step``, the scalar step's own function with ``xp`` = numpy and each state, input
and parameter an array of N values).  The per-run constants are the scalar blocks' own
(each run's blocks are built as the direct backend builds them, and their derived constants
stacked), so a run differs from its scalar run only where numpy's ``exp``, ``sin`` or
``hypot`` round differently from the C library's (see :mod:`components.arrays`): a test
checks 1e-12 relative on a batch that mixes parameter values, both readings of Eq. 21,
blocks in the contour role and friction on and off.

This module names no block: the runs are grouped by component, block and wiring, and each
group steps its runs at once; the signals of all runs are one matrix (a row per
``"<Component>.<port>"``, a column per run), each group reading its inputs from the rows
its connections name and writing its outputs to its own rows.  The loop and its alignment
are the master's (:mod:`orchestration.engines.master`): Gauss-Seidel (each component reading
the others' latest outputs, in the system's order) or Jacobi (each reading the outputs of
the last step); row ``k`` of a record holds the continuous blocks' outputs before step
``k`` and the sampled blocks' outputs computed at ``t_k``.

Memory: the metrics of every run (:func:`orchestration.results.metrics.summarize`: mean absolute,
RMS and maximum of e_n, e_t and the true contour error, and the saturated fraction)
accumulate as the batch steps, so a run costs a few hundred bytes; the full time series
is kept only for the runs in ``keep`` and returned as :class:`Results` equal to the
direct backend's.  A run that fails (the stage leaves its travel, a NaN) stops there as
it would alone: its metrics cover the steps before, its error says where and why in the
words of the direct backend, and the other runs go on.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from components.arrays import has_array_step
from components.catalogue import SAMPLE_PERIOD, default_parameters, spec
from components.parameters import ParameterError, with_values
from components.roles import AXES, CONTOUR, PLANT
from orchestration.engines.master import MasterError, record
from orchestration.engines.plan import step_plan
from orchestration.engines.prerun import RunError, check_paths, check_reference, table_columns
from orchestration.results import Results, to_results
from orchestration.results.iso230 import reversal_summary, reversal_windows
from orchestration.results.metrics import (
    ERROR_SIGNALS,
    ESTIMATES,
    UM,
    PathDistance,
    error_metrics,
    path_errors,
    reference_frame,
)
from orchestration.system import (
    EXECUTION_MODES,
    GAUSS_SEIDEL,
    REFERENCE_SIGNALS,
    System,
    SystemDescriptionError,
    build_system,
)
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable


def _any(a: Any) -> bool:
    """``numpy.any`` of an array by its method (a third of the call's cost), else numpy's."""
    return bool(a.any()) if type(a) is np.ndarray else bool(np.any(a))


def _all(a: Any) -> bool:
    """``numpy.all`` of an array by its method (a third of the call's cost), else numpy's."""
    return bool(a.all()) if type(a) is np.ndarray else bool(np.all(a))


#: The array namespace of :mod:`components.arrays` over numpy: the blocks' operations
#: elementwise on arrays of N runs (the names of :data:`components.arrays.SCALAR` and
#: those the array protocol adds).
XP = SimpleNamespace(name="numpy", exp=np.exp, sin=np.sin, hypot=np.hypot,
                     copysign=np.copysign, abs=np.abs, rint=np.rint, where=np.where,
                     any=_any, all=_all, asarray=np.asarray, isnan=np.isnan,
                     zeros=np.zeros, max=np.max, min=np.min)
#: Saturation as :func:`orchestration.results.metrics.saturated_fraction` counts it.
AT_LIMIT = 1.0 - 1e-12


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


def _stack(objects: Sequence[Any], fields: Sequence[str]) -> SimpleNamespace:
    """A namespace of arrays, field ``f`` holding ``[o.f for o in objects]``."""
    return SimpleNamespace(**{f: np.array([getattr(o, f) for o in objects]) for f in fields})


class _Accumulator:
    """Mean |e|, RMS and max |e| of the error signals, and the saturated steps, per run.

    The steps are buffered :attr:`BLOCK` at a time and measured together: the true contour
    error of a block of steps is one query of the path's k-d tree (the cost of a query is
    mostly its call, not its points), and the sums are added step by step in the order of
    the steps, so the metrics are the same to the last bit as adding each step alone.
    """

    #: Steps buffered before they are measured.
    BLOCK = 256

    def __init__(self, n_runs: int, i_max: np.ndarray,
                 windows: Sequence[Sequence[tuple[str, int, int, int]]],
                 path: PathDistance, which: np.ndarray) -> None:
        # each run's reference's axis reversals (iso230.reversal_windows): the peak
        # |e_contour| in each window; windows[r] are run r's
        self.windows = [list(w) for w in windows] or [[] for _ in range(n_runs)]
        self.first = np.concatenate([[0], np.cumsum([len(w) for w in self.windows])]).astype(int)
        self.reversal_peak = np.zeros(int(self.first[-1]))
        # every (step, window, run) of the windows, sorted by step: a block of steps finds
        # its part by bisection
        lo = np.array([w[2] for ws in self.windows for w in ws], int)
        count = np.array([w[3] - w[2] + 1 for ws in self.windows for w in ws], int)
        run = np.repeat(np.arange(len(self.windows)), [len(ws) for ws in self.windows])
        offset = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        k = np.repeat(lo, count) + offset
        order = np.argsort(k, kind="stable")
        self.active_k = k[order]
        self.active_j = np.repeat(np.arange(len(lo)), count)[order]
        self.active_r = np.repeat(run, count)[order]
        self.sum_abs = {s: np.zeros(n_runs) for s in ERROR_SIGNALS}
        self.sum_sq = {s: np.zeros(n_runs) for s in ERROR_SIGNALS}
        self.max_abs = {s: np.zeros(n_runs) for s in ERROR_SIGNALS}
        self.saturated = np.zeros(n_runs)
        self.i_max = i_max
        # the true contour error: each run's point to its own path (PathDistance(which))
        self.path = path
        self.which = np.asarray(which, int)
        # the buffer: a row per step (e_n, e_t, the true position, the applied current)
        self.buffer = {name: np.empty((self.BLOCK, n_runs)) for name in
                       ("e_n", "e_t", "x", "y", *(f"i.{a}" for a in range(len(i_max))))}
        self.alive = np.empty((self.BLOCK, n_runs), bool)
        self.k0 = 0  # the step of the buffer's first row
        self.rows = 0  # rows of the buffer in use

    def add(self, alive: np.ndarray, e_n: np.ndarray, e_t: np.ndarray,
            q_true: Sequence[np.ndarray], i_applied: Sequence[np.ndarray], k: int) -> None:
        """Step ``k``'s estimates ``e_n, e_t``, true position and applied current (the runs
        in ``alive`` counted)."""
        b, buf = self.rows, self.buffer
        if b == 0:
            self.k0 = k
        buf["e_n"][b], buf["e_t"][b] = e_n, e_t
        buf["x"][b], buf["y"][b] = q_true
        for axis, current in enumerate(i_applied):
            buf[f"i.{axis}"][b] = current
        self.alive[b] = alive
        self.rows = b + 1
        if self.rows == self.BLOCK:
            self.flush()

    def flush(self) -> None:
        """Measure the buffered steps."""
        b, buf = self.rows, self.buffer
        if b == 0:
            return
        alive = self.alive[:b]
        x, y = buf["x"][:b], buf["y"][:b]
        which = np.broadcast_to(self.which, x.shape)
        contour = self.path(x.ravel(), y.ravel(), which.ravel()).reshape(x.shape)
        for name, e in (("e_n", buf["e_n"][:b]), ("e_t", buf["e_t"][:b]), ("e_contour", contour)):
            e = np.where(alive, e * UM, 0.0)  # um, as summarize
            a = np.abs(e)
            sq = e * e
            sum_abs, sum_sq = self.sum_abs[name], self.sum_sq[name]
            for i in range(b):  # in step order: the sums of adding each step alone
                sum_abs += a[i]
                sum_sq += sq[i]
            np.maximum(self.max_abs[name], a.max(axis=0), out=self.max_abs[name])
            if name == "e_contour":  # the peak in each reversal window
                lo, hi = np.searchsorted(self.active_k, (self.k0, self.k0 + b))
                np.maximum.at(self.reversal_peak, self.active_j[lo:hi],
                              a[self.active_k[lo:hi] - self.k0, self.active_r[lo:hi]])
        hit = np.zeros(alive.shape, bool)
        for axis in range(len(self.i_max)):
            hit |= np.abs(buf[f"i.{axis}"][:b]) >= self.i_max[axis] * AT_LIMIT
        self.saturated += np.count_nonzero(hit & alive, axis=0)
        self.rows = 0

    def metrics(self, r: int, steps: int) -> dict[str, float]:
        out: dict[str, float] = {}
        for name in ERROR_SIGNALS:
            if steps == 0:
                out.update(error_metrics(name, np.nan, np.nan, np.nan))
                continue
            out.update(error_metrics(name, self.sum_abs[name][r] / steps,
                                     self.sum_sq[name][r] / steps, self.max_abs[name][r]))
        out["saturated_fraction"] = float(self.saturated[r] / steps) if steps else float("nan")
        if steps:  # the reversals the run reached, as summarize finds them in its rows
            out.update(reversal_summary([self.reversal_peak[self.first[r] + j]
                                         for j, w in enumerate(self.windows[r]) if w[1] < steps]))
        return out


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
    if order not in EXECUTION_MODES:
        raise RunError(f"order must be one of {list(EXECUTION_MODES)}, got {order!r}")
    if isinstance(reference, ReferenceTable):
        references = [reference] * len(runs)
    else:
        references = list(reference)
        if len(references) != len(runs):
            raise RunError(f"reference: one table per run expected ({len(runs)} runs), got "
                           f"{len(references)} tables")
    distinct: dict[int, ReferenceTable] = {id(t): t for t in references}
    for table in distinct.values():
        if not isinstance(table, ReferenceTable):
            raise RunError(f"reference: a ReferenceTable expected, got {type(table).__name__}")
        check_reference(table, step_size)
    outcomes: list[BatchOutcome | None] = [None] * len(runs)
    systems: list[System] = []
    index: list[int] = []
    checked: dict[Any, Any] = {}  # each component's values checked (and made) once
    columns = {key: table_columns(table) for key, table in distinct.items()}
    for r, run in enumerate(runs):
        table = references[r]
        try:
            system = build_system(table, run.contour, run.parameters, blocks=run.blocks)
        except SystemDescriptionError as exc:
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=exc)
            continue
        try:
            for comp in system.components:
                _made(comp, checked)
                if not has_array_step(spec(comp.kind).block):
                    raise RunError(f"{comp.name} ({comp.kind}) has no array step (the array "
                                   f"protocol of components.arrays): run it on the direct "
                                   f"or an FMU backend")
                if spec(comp.kind).check_reference is not None:
                    key = ("path", id(table), comp.name, comp.kind,
                           tuple(sorted(comp.parameters.items())))
                    if key not in checked:
                        try:
                            check_paths(columns[id(table)], System((comp,), (), (comp.name,),
                                                        _inputs(comp)))
                            checked[key] = None
                        except RunError as exc:
                            checked[key] = exc
                    if checked[key] is not None:
                        raise checked[key]
        except ParameterError as exc:  # as run() words it
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=RunError(str(exc)))
            continue
        except RunError as exc:
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=exc)
            continue
        systems.append(system)
        index.append(r)
    if systems:
        fed = {key: table.shifted(v_ahead, a_ahead) for key, table in distinct.items()}
        signals = {key: {s: f[s].to_numpy() for s in REFERENCE_SIGNALS} for key, f in fed.items()}
        keep_set = set(keep)
        keep_local = [j for j, r in enumerate(index) if r in keep_set]
        done = _lockstep(systems, [references[r] for r in index],
                         [signals[id(references[r])] for r in index], order, float(step_size),
                         keep_local, progress, checked, series)
        look = {"v_ahead": v_ahead, "a_ahead": a_ahead, "source": "master"}
        for j, (outcome, raw) in enumerate(done):
            r = index[j]
            if raw is not None:
                outcome.results = to_results(raw, references[r], systems[j], backend="batch",
                                             look_ahead=look,
                                             label=labels[r] if labels else None)
            outcomes[r] = outcome
    return outcomes  # type: ignore[return-value]


def _inputs(comp: Any) -> tuple[str, ...]:
    """Every input of a component, as open inputs of a system of it alone."""
    return tuple(f"{comp.name}.{p.name}" for p in spec(comp.kind).inputs)


def _made(comp: Any, made: dict[Any, Any]) -> Any:
    """The parameter dataclass of a component, made (and so checked) once per set of values.

    The checks are :func:`orchestration.engines.slaves.check_parameters`' (the block's own), with
    its message; raises the :class:`ParameterError` for values the block refuses.
    """
    key = (comp.name, comp.kind, tuple(sorted(comp.parameters.items())))
    if key not in made:
        try:
            made[key] = with_values(spec(comp.kind).defaults(), comp.parameters)
        except ParameterError as exc:
            made[key] = ParameterError(f"{comp.name} ({comp.kind}): {exc}")
    if isinstance(made[key], ParameterError):
        raise made[key]
    return made[key]


class _Group:
    """The runs whose component ``name`` is the block ``kind`` wired alike: stepped at once.

    ``runs`` are their indices in the batch (``None``: every run); ``inputs`` and
    ``outputs`` the rows of the signal matrix the block reads (in ``INPUTS`` order) and
    writes (in ``OUTPUTS`` order).
    """

    def __init__(self, name: str, kind: str, runs: list[int], n_runs: int,
                 inputs: list[int], outputs: list[int], state: Any) -> None:
        self.name, self.kind = name, kind
        self.who = f"{name} ({kind})"
        self.block = spec(kind).block
        self.runs = None if len(runs) == n_runs else np.asarray(runs)
        self.index = np.arange(n_runs) if self.runs is None else self.runs
        self.inputs, self.outputs = inputs, outputs
        self.state = state

    def read(self, S: np.ndarray, copy: bool) -> list[np.ndarray]:
        """The inputs from the signal matrix (views unless ``copy`` or a subset of runs)."""
        if self.runs is not None:
            return list(S[np.ix_(self.inputs, self.runs)])
        return list(S[self.inputs]) if copy else [S[i] for i in self.inputs]

    def write(self, S: np.ndarray, y: Sequence[np.ndarray]) -> None:
        if self.runs is None:
            S[self.outputs] = y
        else:
            S[np.ix_(self.outputs, self.runs)] = y


def _merged_order(systems: Sequence[System]) -> list[str]:
    """One order of the component names of every system, each system's order kept."""
    order: list[str] = []
    for system in systems:
        at = 0
        for name in system.order:
            if name in order:
                at = order.index(name) + 1
            else:
                order.insert(at, name)
                at += 1
    return order


@dataclass
class Loop:
    """N runs' blocks ready to step: the signal matrix and the groups in stepping order.

    ``S`` holds a row per signal (``row``: ``"<Component>.<port>"`` -> row) and a column
    per run, the last row a constant zero (open inputs); ``plan`` lists the groups in the
    order a step calls them; ``plans`` are the runs' stepping plans.  Made by
    :func:`prepare`; :func:`_lockstep` steps it along a reference and the linear analysis
    (:mod:`orchestration.tuning.linearize`) steps it from perturbed states.
    """

    S: np.ndarray
    row: dict[str, int]
    zero: int
    sampled_key: dict[str, bool]
    groups: dict[str, list[_Group]]
    plan: list[_Group]
    plans: list[Any]
    names: list[str]


def prepare(systems: Sequence[System], order: str, h: float,
            made: dict[Any, Any] | None = None) -> Loop:
    """The :class:`Loop` of ``systems`` (each a run): blocks built and grouped, outputs written."""
    made = {} if made is None else made
    N = len(systems)
    names = _merged_order(systems)
    # the signal matrix: the feed's rows, each component's outputs, a zero row (open inputs)
    # each run's stepping plan (orchestration.engines.plan): its signals, order and wiring
    by_id: dict[int, Any] = {}  # a system given for several runs is planned once
    for system in systems:
        if id(system) not in by_id:
            by_id[id(system)] = step_plan(system, order)
    plans = [by_id[id(system)] for system in systems]
    row: dict[str, int] = {}
    sampled_key: dict[str, bool] = {}
    members: dict[tuple[str, str, tuple[str, ...]], list[int]] = {}
    for r, plan in enumerate(plans):
        for key, sampled in zip(plan.signals, plan.sampled, strict=True):
            row.setdefault(key, len(row))
            sampled_key[key] = sampled
        for st in plan.steps:
            members.setdefault((st.name, st.kind, st.sources), []).append(r)
    zero = len(row)
    S = np.zeros((zero + 1, N))
    groups: dict[str, list[_Group]] = {name: [] for name in names}
    for (name, kind, wiring), runs in members.items():
        entry = spec(kind)
        blocks, built = [], {}  # a system given for several runs: its block built once
        for r in runs:
            if id(systems[r]) not in built:
                built[id(systems[r])] = entry.block(_made(systems[r].component(name), made))
            blocks.append(built[id(systems[r])])
        g = _Group(name, kind, runs, N, [row[src] if src else zero for src in wiring],
                   [row[f"{name}.{p.name}"] for p in entry.outputs],
                   entry.block.array_state(XP, blocks, h))
        g.write(S, g.block.array_outputs(XP, g.state))
        groups[name].append(g)
    return Loop(S, row, zero, sampled_key, groups, [g for name in names for g in groups[name]],
                plans, names)


def _lockstep(systems: Sequence[System], tables: Sequence[ReferenceTable],
              signals: Sequence[Mapping[str, np.ndarray]], order: str, h: float,
              keep: Sequence[int],
              progress: Callable[[int], None] | None, made: dict[Any, Any],
              series: Sequence[str] = ()
              ) -> list[tuple[BatchOutcome, Any]]:
    t_wall = time.perf_counter()
    N = len(systems)
    loop = prepare(systems, order, h, made)
    S, row, zero, sampled_key = loop.S, loop.row, loop.zero, loop.sampled_key
    groups, plans, plan = loop.groups, loop.plans, loop.plan
    # each run's reference, padded to the longest (its last sample held): ref[k] is
    # (signal, run); a run is stepped into its metrics up to its own length only
    lengths = np.array([len(s[REFERENCE_SIGNALS[0]]) for s in signals])
    n = int(lengths.max())
    distinct: dict[int, int] = {}  # id of a reference's signals -> its index
    which = np.array([distinct.setdefault(id(s), len(distinct)) for s in signals])
    firsts = [int(np.flatnonzero(which == i)[0]) for i in range(len(distinct))]

    def padded(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x, np.full(n - len(x), x[-1])]) if len(x) < n else x

    own = [np.column_stack([padded(signals[r][s]) for s in REFERENCE_SIGNALS]) for r in firsts]
    ref_own = np.stack(own, axis=2)  # (step, signal, reference)
    frames = [reference_frame(padded(signals[r]["v_ref.x"]), padded(signals[r]["v_ref.y"]))
              for r in firsts]
    frame_own = [np.stack([f[i] for f in frames], axis=1) for i in range(2)]  # (step, reference)
    estimated = np.zeros(N, bool)
    for g in groups.get(CONTOUR, []):
        if all(f"{CONTOUR}.{e}" in row for e in ESTIMATES) and all(
                e in {p.name for p in spec(g.kind).outputs} for e in ESTIMATES):
            estimated[g.index] = True
    est_rows = [row.get(f"{CONTOUR}.{e}", zero) for e in ESTIMATES]
    all_estimated = bool(estimated.all())
    q_rows = [row[f"{PLANT}.q.{a}"] for a in AXES]
    q_true_rows = [row[f"{PLANT}.q_true.{a}"] for a in AXES]
    applied_rows = [row.get(f"{PLANT}.i_applied.{a}") for a in AXES]
    plant_parameters = [{**default_parameters(s.component(PLANT).kind),
                         **dict(s.component(PLANT).parameters)} for s in systems]
    i_max = np.array([[float(p.get(f"i_max.{a}", np.inf)) for p in plant_parameters]
                      for a in AXES])
    windows = [reversal_windows(t.data["t"].to_numpy(), t.data["v_ref.x"].to_numpy(),
                                t.data["v_ref.y"].to_numpy()) for t in (tables[r] for r in firsts)]
    path = PathDistance([(tables[r].data["q_ref.x"].to_numpy(), tables[r].data["q_ref.y"].to_numpy())
                         for r in firsts])
    metrics = _Accumulator(N, i_max, [windows[i] for i in which], path, which)
    alive = np.ones(N, bool)
    no_current = np.zeros(N)  # a plant with no applied-current output: never at the limit
    ends = {int(k): np.flatnonzero(lengths == k) for k in np.unique(lengths) if k < n}
    steps = np.zeros(N, int)
    errors: list[str | None] = [None] * N
    jacobi = plans[0].jacobi
    # the kept runs' records, one array (run, row, signal): a step writes them all at once
    kept = np.array(sorted(set(keep)), dtype=int)
    rec_all = np.empty((len(kept), n + 1, zero))
    if len(kept):
        rec_all[:, 0, :] = S[:zero, kept].T
    missing = [name for name in series if name not in row]
    if missing:
        raise RunError(f"series {missing} are not signals of the loop; its signals: "
                       f"{sorted(row)}")
    series_rows = [row[name] for name in series]
    kept_series = np.empty((len(series_rows), n, N))

    def fail(g: _Group, mask: np.ndarray, message: Callable[[int], str], k: int) -> None:
        for local in np.flatnonzero(mask):
            r = int(g.index[local])
            if alive[r]:
                errors[r] = f"{g.who} at t = {k * h:.6f} s: {message(local)}"
                steps[r] = k
        alive[g.index[mask]] = False

    def step(g: _Group, u: list[np.ndarray], k: int) -> list[np.ndarray]:
        y, faults = g.block.array_step(XP, g.state, u, h)
        for mask, message in faults:
            if mask.any():
                fail(g, mask, message, k)
        return y

    with np.errstate(all="ignore"):  # a failed run goes on as garbage, masked out
        for k in range(n):
            if k in ends:  # these runs' references are done: they are no longer counted
                alive[ends[k]] = False
            ref_k = ref_own[k][:, which]  # (signal, run)
            S[:len(REFERENCE_SIGNALS)] = ref_k
            # the continuous outputs before the step (row k of the record)
            q_m = [S[i].copy() for i in q_rows]
            q_true = [S[i].copy() for i in q_true_rows]
            applied = [S[i].copy() if i is not None else no_current for i in applied_rows]
            if jacobi:
                inputs = [g.read(S, copy=True) for g in plan]
                outputs = [step(g, u, k) for g, u in zip(plan, inputs, strict=True)]
                for g, y in zip(plan, outputs, strict=True):
                    g.write(S, y)
            else:
                for g in plan:
                    g.write(S, step(g, g.read(S, copy=False), k))
            # row k: the plant before the step, the controllers' outputs at t_k
            if all_estimated:
                e_n, e_t = S[est_rows[0]], S[est_rows[1]]
            else:
                e_n, e_t = path_errors((frame_own[0][k][which], frame_own[1][k][which]),
                                       q_m[0], q_m[1], ref_k[0], ref_k[1])
                if estimated.any():
                    e_n = np.where(estimated, S[est_rows[0]], e_n)
                    e_t = np.where(estimated, S[est_rows[1]], e_t)
            metrics.add(alive, e_n, e_t, q_true, applied, k)
            steps[alive] = k + 1
            if len(kept):
                rec_all[:, k + 1, :] = S[:zero, kept].T
            if series_rows:
                kept_series[:, k, :] = S[series_rows]
            if progress is not None and (k + 1) % 1000 == 0:
                progress(k + 1)
    metrics.flush()
    wall = time.perf_counter() - t_wall
    recs = {int(j): rec_all[i] for i, j in enumerate(kept)}
    done = []
    for r in range(N):
        k = int(steps[r])
        outcome = BatchOutcome(metrics.metrics(r, k), k, k * h, wall / N, error=errors[r],
                               series={name: kept_series[i, :k, r].copy()
                                       for i, name in enumerate(series)})
        raw = None
        if r in recs:
            keys = list(plans[r].signals)
            raw = record(keys, recs[r][: k + 1, [row[key] for key in keys]],
                         [sampled_key[key] for key in keys], start_time=0.0, step_size=h,
                         mode=order, wall_time=wall / N, error=errors[r])
        done.append((outcome, raw))
    return done


__all__ = ["XP", "BatchOutcome", "BatchRun", "Loop", "MasterError", "prepare", "run_batch"]
