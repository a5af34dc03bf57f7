"""The batch's loop: N runs' blocks built, grouped and stepped in lockstep as numpy arrays.

Each block is the one the FMUs and the direct backend run, through its array protocol
(:mod:`components.arrays`: ``array_state``, ``array_outputs``, ``array_step``, the scalar
step's own function with ``xp`` = :data:`XP`, numpy, and each state, input and parameter
an array of N values).  The runs are grouped by component, block and wiring
(:func:`prepare`), and each group steps its runs at once; the signals of all runs are one
matrix (a row per ``"<Component>.<port>"``, a column per run), each group reading its
inputs from the rows its connections name and writing its outputs to its own rows.  The
loop and its alignment are the master's (:mod:`orchestration.engines.master`): Gauss-Seidel
(each component reading the others' latest outputs, in the system's order) or Jacobi (each
reading the outputs of the last step); row ``k`` of a record holds the continuous blocks'
outputs before step ``k`` and the sampled blocks' outputs computed at ``t_k``.

:func:`lockstep` steps the loop along the runs' references, feeding each step to the
running metrics (:class:`orchestration.engines.batch_metrics.BatchMetrics`) and keeping the
records asked for; the API and its checks are :mod:`orchestration.engines.batch`.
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
from orchestration.engines.batch_metrics import BatchMetrics
from orchestration.engines.batch_native import NativeBatch, core_for, lockstep_native
from orchestration.engines.master import record
from orchestration.engines.plan import step_plan
from orchestration.engines.prerun import RunError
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
                     zeros=np.zeros, max=np.max, min=np.min)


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
                built[id(systems[r])] = entry.block(made_parameters(systems[r].component(name), made))
            blocks.append(built[id(systems[r])])
        g = _Group(name, kind, runs, N, [row[src] if src else zero for src in wiring],
                   [row[f"{name}.{p.name}"] for p in entry.outputs],
                   entry.block.array_state(XP, blocks, h))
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


def lockstep(systems: Sequence[System], tables: Sequence[ReferenceTable],
             signals: Sequence[Mapping[str, np.ndarray]], order: str, h: float,
             keep: Sequence[int],
             progress: Callable[[int], None] | None, made: dict[Any, Any],
             series: Sequence[str] = ()
             ) -> list[Stepped]:
    """Step the runs ``systems`` (each on its table, fed ``signals``) to the end of the
    longest reference; each run's :class:`Stepped` in the order of ``systems``."""
    t_wall = time.perf_counter()
    N = len(systems)
    core = core_for("batch", systems)  # the runs on the compiled core (batch_native), or numpy
    if core is not None:
        loop: Any = NativeBatch(core, systems, order, h)
        plan: list[_Group] = []
    else:
        loop = prepare(systems, order, h, made)
        plan = loop.plan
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
    all_estimated = bool(estimated.all())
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
    if native:  # the rows the steps below read, for every run; the kept runs' records
        need = sorted({*q_rows, *q_true_rows, *(i for i in applied_rows if i is not None),
                       *(i for i in est_rows if i != zero), *series_rows})
        loop.start(ref_own, which, n, need, kept, rec_all)
        at = {i: j for j, i in enumerate(need)}

        def estimates(k: int, c: int, before: np.ndarray, after: np.ndarray) -> tuple[Any, Any]:
            """Steps k .. k + c - 1's (e_n, e_t), as the step below takes them."""
            if all_estimated:
                return after[:, at[est_rows[0]]], after[:, at[est_rows[1]]]
            e_n, e_t = path_errors((frame_own[0][k:k + c][:, which], frame_own[1][k:k + c][:, which]),
                                   before[:, at[q_rows[0]]], before[:, at[q_rows[1]]],
                                   ref_own[k:k + c, 0][:, which], ref_own[k:k + c, 1][:, which])
            if estimated.any():
                e_n = np.where(estimated, after[:, at[est_rows[0]]], e_n)
                e_t = np.where(estimated, after[:, at[est_rows[1]]], e_t)
            return np.ascontiguousarray(e_n), np.ascontiguousarray(e_t)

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

    if native:  # the kernel steps a chunk of steps at a time, the metrics observe it
        steps, errors = lockstep_native(
            loop, metrics, lengths, need, {"q_true": q_true_rows, "applied": applied_rows,
                                           "series": series_rows}, estimates, kept_series,
            progress)
    with np.errstate(all="ignore"):  # a failed run goes on as garbage, masked out
        for k in range(0 if native else n):  # (the runs on the core: stepped above)
            if k in ends:  # these runs' references are done: they are no longer counted
                alive[ends[k]] = False
            np.take(ref_own[k], which, axis=1, out=ref_k)  # (signal, run)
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


__all__ = ["XP", "Loop", "Stepped", "lockstep", "made_parameters", "prepare"]
