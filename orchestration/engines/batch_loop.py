"""The batch's loop: N runs' blocks built, grouped and stepped in lockstep as numpy arrays.

Each block is the one the FMUs and the direct backend run, through its array protocol
(:mod:`components.arrays`: ``array_state``, ``array_outputs``, ``array_step``, the scalar
step's own function with ``xp`` = :data:`XP`, numpy, and each state, input and parameter
an array of N values).  The runs are grouped by component, block and wiring
(:func:`prepare`), and each group steps its runs at once; the signals of all runs are one
matrix (a row per ``"<Component>.<port>"``, a column per run), each group reading its
inputs from the rows its connections name and writing its outputs to its own rows.  The
loop is the master's, :func:`orchestration.engines.plan.step_loop`, each group a unit of it
(:func:`turns`: the slave protocol over arrays): Gauss-Seidel (each component reading the
others' latest outputs, in the system's order) or Jacobi (each reading the outputs of the
last step); on the compiled core (:mod:`orchestration.engines.batch_native`) the kernel
steps the whole plan as one turn.  Row ``k`` of a record holds the continuous blocks'
outputs before step ``k`` and the sampled blocks' outputs computed at ``t_k`` (the
master's alignment, :func:`orchestration.engines.master.record`).

:func:`lockstep` steps the loop along the runs' references; what it keeps are observers of
the loop (:class:`orchestration.engines.plan.Observer`, the master's
:class:`~orchestration.engines.master.Recorder`'s interface): the running metrics
(:class:`orchestration.engines.batch_metrics.BatchMetrics`, attached as it is), the records
of the kept runs, the series asked for, and any the caller adds.  The API and its checks
are :mod:`orchestration.engines.batch`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from components.catalogue import default_parameters, spec
from components.parameters import ParameterError, with_values
from components.roles import AXES, CONTOUR, PLANT
from orchestration.engines import batch_buffers as buffers
from orchestration.engines.batch_metrics import BatchMetrics
from orchestration.engines.batch_native import NativeBatch, core_for, lockstep_native
from orchestration.engines.master import record
from orchestration.engines.plan import Observer, Turn, step_loop, step_plan
from orchestration.engines.prerun import RunError
from orchestration.engines.slaves import block_maker, memory_columns, plays_run_table
from orchestration.results.metrics import ESTIMATES, path_errors, reference_frame
from orchestration.system import REFERENCE_SIGNALS, System
from trajectory.table import ReferenceTable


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
                     zeros=np.zeros, max=np.max, min=np.min, take=buffers.take,
                     put=buffers.put, lerp=buffers.lerp, sum_left=buffers.sum_left)


def made_parameters(comp: Any, made: dict[Any, Any]) -> Any:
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
                 inputs: list[int], outputs: list[int], block: Any, state: Any) -> None:
        self.name, self.kind = name, kind
        self.who = f"{name} ({kind})"
        self.block = block  # its array protocol: the class of the blocks built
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
    :func:`prepare`; :func:`lockstep` steps it along a reference and the linear analysis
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
            made: dict[Any, Any] | None = None,
            tables: Sequence[ReferenceTable] | None = None) -> Loop:
    """The :class:`Loop` of ``systems`` (each a run): blocks built and grouped, outputs written.

    With ``tables`` (each run's), a block that plays the run's table
    (:func:`~orchestration.engines.slaves.plays_run_table`) is handed its columns, made
    once per table for the batch (:func:`~orchestration.engines.slaves.memory_columns`).
    """
    made = {} if made is None else made
    columns: dict[int, Any] = {}  # each table's columns, made once for every run playing it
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
        entry, make = spec(kind), block_maker(kind)  # the class, or its C on the core
        blocks, built = [], {}  # a system given for several runs: its block built once
        for r in runs:
            if id(systems[r]) not in built:
                comp = systems[r].component(name)
                given = (memory_columns(tables[r], columns),) if tables and plays_run_table(comp) else ()
                built[id(systems[r])] = make(made_parameters(comp, made), *given)
            blocks.append(built[id(systems[r])])
        cls = type(blocks[0])  # the catalogue's class, or its C (a table block on the core)
        g = _Group(name, kind, runs, N, [row[src] if src else zero for src in wiring],
                   [row[f"{name}.{p.name}"] for p in entry.outputs], cls,
                   cls.array_state(XP, blocks, h))
        g.write(S, g.block.array_outputs(XP, g.state))
        groups[name].append(g)
    return Loop(S, row, zero, sampled_key, groups, [g for name in names for g in groups[name]],
                plans, names)


@dataclass
class Stepped:
    """What the loop gives for one run: its metrics over its ``steps`` steps, its error
    (None: complete), the series asked for and, for a kept run, its raw record."""

    metrics: dict[str, float]
    steps: int
    wall_time_s: float
    error: str | None
    series: dict[str, np.ndarray] = field(default_factory=dict)
    raw: Any = None


class _ArraySlave:
    """A group of runs as a unit of the plan's loop: the slave protocol over arrays
    (:func:`turns`).  ``fail(group, mask, message)`` is told of each fault of a step (runs
    ``mask`` of the group), or the faults are not looked at (``None``: the linearization)."""

    __slots__ = ("S", "copy", "fail", "group", "u", "y")

    def __init__(self, group: _Group, S: np.ndarray, copy: bool,
                 fail: Callable[[_Group, np.ndarray, Callable[[int], str]], None] | None) -> None:
        self.group, self.S, self.copy, self.fail = group, S, copy, fail
        self.u: list[np.ndarray] = []
        self.y: list[np.ndarray] = []

    def read(self, S: np.ndarray) -> list[np.ndarray]:
        return self.group.read(S, self.copy)

    def set_inputs(self, u: list[np.ndarray]) -> None:
        self.u = u

    def do_step(self, t: float, h: float) -> None:
        g = self.group
        self.y, faults = g.block.array_step(XP, g.state, self.u, h)
        if self.fail is not None:
            for mask, message in faults:
                if mask.any():
                    self.fail(g, mask, message)

    def collect(self, t: float) -> None:
        self.group.write(self.S, self.y)


def turns(loop: Loop, copy: bool,
          fail: Callable[[_Group, np.ndarray, Callable[[int], str]], None] | None = None
          ) -> list[Turn]:
    """The :class:`~orchestration.engines.plan.Turn` of each group of ``loop``, in its
    stepping order, for :func:`~orchestration.engines.plan.step_loop`: each reads its rows
    of ``loop.S`` (copies if ``copy``, else views where it can), steps through its block's
    ``array_step`` and writes its outputs' rows; ``fail`` as :class:`_ArraySlave`'s."""
    out = []
    for g in loop.plan:
        unit = _ArraySlave(g, loop.S, copy, fail)
        out.append(Turn(unit.read, unit.set_inputs, unit.do_step, unit.collect))
    return out


class _Metrics:
    """The batch's running metrics (:class:`~orchestration.engines.batch_metrics.BatchMetrics`,
    attached as it is) as an observer of the loop: after step ``k`` each run's e_n, e_t
    (the contour block's estimates, else measured from the plant's position before the step
    and the run's own reference frame), true position and applied current before the step,
    the runs still counted (``alive``); ``steps`` counts each counted run's steps.  Of the
    accumulator it calls ``add`` only (``flush`` and ``metrics`` after the loop are
    :func:`lockstep`'s), so its internals are its own."""

    def __init__(self, metrics: BatchMetrics, alive: np.ndarray, steps: np.ndarray,
                 ref_k: np.ndarray, frame_own: Sequence[np.ndarray], which: np.ndarray,
                 estimated: np.ndarray, est_rows: Sequence[int], q_rows: Sequence[int],
                 q_true_rows: Sequence[int], applied_rows: Sequence[int | None]) -> None:
        self.metrics, self.alive, self.steps, self.ref_k = metrics, alive, steps, ref_k
        self.frame_own, self.which = frame_own, which
        self.estimated, self.all_estimated = estimated, bool(estimated.all())
        self.est_rows, self.q_rows, self.q_true_rows = est_rows, q_rows, q_true_rows
        self.applied_rows = applied_rows
        self.no_current = np.zeros(len(alive))  # no applied-current output: never at the limit
        self.q_m: list[np.ndarray] = []
        self.q_true: list[np.ndarray] = []
        self.applied: list[np.ndarray] = []

    def observe(self, steps: int, S: np.ndarray) -> None:
        if steps:  # row k = steps - 1: the plant before the step, the controllers' at t_k
            k = steps - 1
            est = self.est_rows
            if self.all_estimated:
                e_n, e_t = S[est[0]], S[est[1]]
            else:
                e_n, e_t = path_errors((self.frame_own[0][k][self.which],
                                        self.frame_own[1][k][self.which]),
                                       self.q_m[0], self.q_m[1], self.ref_k[0], self.ref_k[1])
                if self.estimated.any():
                    e_n = np.where(self.estimated, S[est[0]], e_n)
                    e_t = np.where(self.estimated, S[est[1]], e_t)
            self.metrics.add(self.alive, e_n, e_t, self.q_true, self.applied, k)
            self.steps[self.alive] = steps
        # the continuous outputs before the next step (no step writes them before it does)
        self.q_m = [S[i].copy() for i in self.q_rows]
        self.q_true = [S[i].copy() for i in self.q_true_rows]
        self.applied = [S[i].copy() if i is not None else self.no_current
                        for i in self.applied_rows]


class _Records:
    """The kept runs' records as an observer: the signal rows of runs ``kept`` after
    ``steps`` steps into ``rec`` (run, steps, signal)."""

    def __init__(self, rec: np.ndarray, kept: np.ndarray, zero: int) -> None:
        self.rec, self.kept, self.zero = rec, kept, zero

    def observe(self, steps: int, S: np.ndarray) -> None:
        self.rec[:, steps, :] = S[:self.zero, self.kept].T


class _Series:
    """The series asked for, of every run, as an observer: rows ``rows`` of the signals after
    step ``k`` into ``out[:, k, :]`` (series, step, run)."""

    def __init__(self, out: np.ndarray, rows: Sequence[int]) -> None:
        self.out, self.rows = out, rows

    def observe(self, steps: int, S: np.ndarray) -> None:
        if steps:
            self.out[:, steps - 1, :] = S[self.rows]


def lockstep(systems: Sequence[System], tables: Sequence[ReferenceTable],
             signals: Sequence[Mapping[str, np.ndarray]], order: str, h: float,
             keep: Sequence[int],
             progress: Callable[[int], None] | None, made: dict[Any, Any],
             series: Sequence[str] = (), observers: Sequence[Observer] = ()
             ) -> list[Stepped]:
    """Step the runs ``systems`` (each on its table, fed ``signals``) to the end of the
    longest reference by the plan's loop (:func:`~orchestration.engines.plan.step_loop`);
    each run's :class:`Stepped` in the order of ``systems``.  The running metrics, the kept
    runs' records, the series and any ``observers`` given
    (:class:`~orchestration.engines.plan.Observer`) observe the signal matrix (a row per
    signal, a column per run) after the start and after each step."""
    t_wall = time.perf_counter()
    N = len(systems)
    core = core_for("batch", systems)  # the runs on the compiled core (batch_native), or numpy
    loop: Any = NativeBatch(core, systems, order, h) if core is not None else prepare(
        systems, order, h, made, tables)
    native = isinstance(loop, NativeBatch)
    S, row, zero, sampled_key = loop.S, loop.row, loop.zero, loop.sampled_key
    groups, plans = loop.groups, loop.plans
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
    q_rows = [row[f"{PLANT}.q.{a}"] for a in AXES]
    q_true_rows = [row[f"{PLANT}.q_true.{a}"] for a in AXES]
    applied_rows = [row.get(f"{PLANT}.i_applied.{a}") for a in AXES]
    plant_parameters = [{**default_parameters(s.component(PLANT).kind),
                         **dict(s.component(PLANT).parameters)} for s in systems]
    i_max = np.array([[float(p.get(f"i_max.{a}", np.inf)) for p in plant_parameters]
                      for a in AXES])
    metrics = BatchMetrics([tables[r] for r in firsts], which, i_max)
    ref_k = np.empty((len(REFERENCE_SIGNALS), N))  # the step's reference of each run
    alive = np.ones(N, bool)
    ends = {int(k): np.flatnonzero(lengths == k) for k in np.unique(lengths) if k < n}
    steps = np.zeros(N, int)
    errors: list[str | None] = [None] * N
    # the kept runs' records, one array (run, row, signal): a step writes them all at once
    kept = np.array(sorted(set(keep)), dtype=int)
    rec_all = np.empty((len(kept), n + 1, zero))
    records = _Records(rec_all, kept, zero)
    missing = [name for name in series if name not in row]
    if missing:
        raise RunError(f"series {missing} are not signals of the loop; its signals: "
                       f"{sorted(row)}")
    series_rows = [row[name] for name in series]
    kept_series = np.empty((len(series_rows), n, N))
    at = [0]  # the step being taken (a failure's step)

    def feed(k: int) -> None:
        """Step ``k``'s reference of each run into ``S``; the runs whose references are
        done are no longer counted."""
        if k in ends:
            alive[ends[k]] = False
        np.take(ref_own[k], which, axis=1, out=ref_k)  # (signal, run)
        S[:len(REFERENCE_SIGNALS)] = ref_k
        at[0] = k

    def stopped(r: int, message: Callable[[], str]) -> None:
        """Run ``r`` failed at this step: the first failure of a counted run is its error."""
        if alive[r]:
            errors[r] = message()
            steps[r] = at[0]
        alive[r] = False

    if native:  # the rows the observers read, for every run; the kept runs' records
        need = sorted({*q_rows, *q_true_rows, *(i for i in applied_rows if i is not None),
                       *(i for i in est_rows if i != zero), *series_rows})
        # chunked (no observers): a run is not stepped past its reference, which nothing
        # reads (its metrics, records and series end there); observers see every step
        loop.start(ref_own, which, n, need, kept, rec_all, None if observers else lengths)
        col = {i: j for j, i in enumerate(need)}  # a row of S -> its column in the chunk
        all_estimated = bool(estimated.all())

        def estimates(k: int, c: int, before: np.ndarray, after: np.ndarray) -> tuple[Any, Any]:
            """Steps k .. k + c - 1's (e_n, e_t), as the step below takes them."""
            if all_estimated:
                return after[:, col[est_rows[0]]], after[:, col[est_rows[1]]]
            e_n, e_t = path_errors((frame_own[0][k:k + c][:, which], frame_own[1][k:k + c][:, which]),
                                   before[:, col[q_rows[0]]], before[:, col[q_rows[1]]],
                                   ref_own[k:k + c, 0][:, which], ref_own[k:k + c, 1][:, which])
            if estimated.any():
                e_n = np.where(estimated, after[:, col[est_rows[0]]], e_n)
                e_t = np.where(estimated, after[:, col[est_rows[1]]], e_t)
            return np.ascontiguousarray(e_n), np.ascontiguousarray(e_t)

        def kernel_step(t: float, h: float) -> None:
            for r, message in loop.step(at[0]):
                stopped(r, lambda m=message: m)

        # the kernel steps the whole plan in its order (core_loop): one turn
        stepping = [Turn(_nothing, _nothing, kernel_step, _nothing)]
    else:
        def fail(g: _Group, mask: np.ndarray, message: Callable[[int], str]) -> None:
            for local in np.flatnonzero(mask):
                stopped(int(g.index[local]),
                        lambda i=local: f"{g.who} at t = {at[0] * h:.6f} s: {message(i)}")

        # Jacobi's reads are copies: the writes after the steps must not reach them
        stepping = turns(loop, copy=plans[0].jacobi, fail=fail)
    if native and len(kept):  # the start; the kernel fills the kept runs' records after it
        records.observe(0, S)
    if native and not observers:  # the kernel steps a chunk at a time, the metrics observe it
        steps, errors = lockstep_native(
            loop, metrics, lengths, col, {"q_true": q_true_rows, "applied": applied_rows,
                                          "series": series_rows}, estimates, kept_series,
            progress)
    else:  # the plan's loop, a step at a time, shown to every observer
        watchers: list[Any] = [_Metrics(metrics, alive, steps, ref_k, frame_own, which,
                                        estimated, est_rows, q_rows, q_true_rows,
                                        applied_rows)]
        if len(kept) and not native:
            watchers.append(records)
        if series_rows:
            watchers.append(_Series(kept_series, series_rows))
        watchers += observers
        for watcher in watchers:
            watcher.observe(0, S)
        with np.errstate(all="ignore"):  # a failed run goes on as garbage, masked out
            step_loop(stepping, plans[0].jacobi and not native, n, h, feed=feed, signals=S,
                      observers=watchers, progress=progress)
    metrics.flush()
    wall = time.perf_counter() - t_wall
    recs = {int(j): rec_all[i] for i, j in enumerate(kept)}
    done = []
    for r in range(N):
        k = int(steps[r])
        raw = None
        if r in recs:
            keys = list(plans[r].signals)
            raw = record(keys, recs[r][: k + 1, [row[key] for key in keys]],
                         [sampled_key[key] for key in keys], start_time=0.0, step_size=h,
                         mode=order, wall_time=wall / N, error=errors[r])
        done.append(Stepped(metrics.metrics(r, k), k, wall / N, errors[r],
                            {name: kept_series[i, :k, r].copy() for i, name in enumerate(series)},
                            raw))
    return done


def _nothing(*args: Any) -> None:
    """A turn's call with nothing to do (the kernel reads and writes its own vectors)."""


__all__ = ["XP", "Loop", "Stepped", "lockstep", "made_parameters", "prepare", "turns"]
