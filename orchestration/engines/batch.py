"""The batched direct backend: N runs of the paper loop stepped in lockstep as numpy arrays.

The N runs share one reference table (N parameter sets, either controller, on one
trajectory).  Each block is the one the FMUs and the direct backend run, its step written
against the array namespace of :mod:`components.arrays`: here ``xp`` is numpy and each
state, input and parameter an array of N values.  The per-run constants are the scalar
blocks' own (each run's blocks are built as the direct backend builds them, and their
derived constants stacked), so a run differs from its scalar run only where numpy's
``exp``, ``sin`` or ``hypot`` round differently from the C library's (see
:mod:`components.arrays`): a test checks 1e-12 relative on a batch that mixes parameter
values, both readings of Eq. 21, both controllers and friction on and off.

The loop and its alignment are the master's (:mod:`orchestration.engines.master`): Gauss-Seidel
(Contour, Controller, Plant, each reading the others' latest outputs) or Jacobi (each
reading the outputs of the last step); row ``k`` holds the plant's state before step
``k`` and the controllers' outputs computed at ``t_k``.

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
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD, spec
from components.contour import contour_step
from components.dob import DOB_AXIS_FIELDS, dob_axis_step, observer_coefficients
from components.parameters import ParameterError, with_values
from components.stage import AxisConstants, axis_flags, axis_step, travel_message
from orchestration.engines.master import MasterError, record
from orchestration.results import Results, to_results
from orchestration.results.iso230 import reversal_summary, reversal_windows
from orchestration.results.metrics import ERROR_SIGNALS, PathDistance
from orchestration.run import RunError, build_system, check_reference, check_travel
from orchestration.system import (
    EXECUTION_MODES,
    FEED,
    REFERENCE_SIGNALS,
    System,
    SystemDescriptionError,
)
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

#: The array namespace of :mod:`components.arrays` over numpy: the blocks' operations
#: elementwise on arrays of N runs (the names of :data:`components.arrays.SCALAR`).
XP = SimpleNamespace(name="numpy", exp=np.exp, sin=np.sin, hypot=np.hypot,
                     copysign=np.copysign, abs=np.abs, rint=np.rint, where=np.where,
                     any=np.any, all=np.all)
AXES = ("x", "y")
#: Saturation as :func:`orchestration.results.metrics.saturated_fraction` counts it.
AT_LIMIT = 1.0 - 1e-12


@dataclass
class BatchRun:
    """One run of a batch: the controller and the parameter values (as for
    :func:`orchestration.run.run`: ``{"Plant.M.x": 0.35, ...}``)."""

    contour: bool = True
    parameters: Mapping[str, Any] | None = None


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

    @property
    def complete(self) -> bool:
        return self.error is None and self.refused is None


def _stack(objects: Sequence[Any], fields: Sequence[str]) -> SimpleNamespace:
    """A namespace of arrays, field ``f`` holding ``[o.f for o in objects]``."""
    return SimpleNamespace(**{f: np.array([getattr(o, f) for o in objects]) for f in fields})


class _Accumulator:
    """Mean |e|, RMS and max |e| of the error signals, and the saturated steps, per run."""

    def __init__(self, n_runs: int, i_max: np.ndarray,
                 windows: Sequence[tuple[str, int, int, int]] = ()) -> None:
        # the reference's axis reversals (iso230.reversal_windows): peak |e_contour| in each window
        self.windows = list(windows)
        self.reversal_peak = np.zeros((n_runs, len(self.windows)))
        self.active: dict[int, list[int]] = {}
        for j, (_, _, lo, hi) in enumerate(self.windows):
            for k in range(lo, hi + 1):
                self.active.setdefault(k, []).append(j)
        self.sum_abs = {s: np.zeros(n_runs) for s in ERROR_SIGNALS}
        self.sum_sq = {s: np.zeros(n_runs) for s in ERROR_SIGNALS}
        self.max_abs = {s: np.zeros(n_runs) for s in ERROR_SIGNALS}
        self.saturated = np.zeros(n_runs)
        self.i_max = i_max

    def add(self, alive: np.ndarray, errors: Mapping[str, np.ndarray],
            i_applied: Sequence[np.ndarray], k: int = -1) -> None:
        for name, e in errors.items():
            e = np.where(alive, e * 1e6, 0.0)  # um, as summarize
            a = np.abs(e)
            self.sum_abs[name] += a
            self.sum_sq[name] += e * e
            np.maximum(self.max_abs[name], a, out=self.max_abs[name])
            if name == "e_contour" and k in self.active:
                for j in self.active[k]:
                    np.maximum(self.reversal_peak[:, j], a, out=self.reversal_peak[:, j])
        hit = np.zeros(len(alive), bool)
        for axis, current in enumerate(i_applied):
            hit |= np.abs(current) >= self.i_max[axis] * AT_LIMIT
        self.saturated += hit & alive

    def metrics(self, r: int, steps: int) -> dict[str, float]:
        out: dict[str, float] = {}
        for name in ERROR_SIGNALS:
            if steps == 0:
                out.update(dict.fromkeys((f"mean_abs_{name}_um", f"rms_{name}_um",
                                          f"max_abs_{name}_um"), float("nan")))
                continue
            out[f"mean_abs_{name}_um"] = float(self.sum_abs[name][r] / steps)
            out[f"rms_{name}_um"] = float(np.sqrt(self.sum_sq[name][r] / steps))
            out[f"max_abs_{name}_um"] = float(self.max_abs[name][r])
        out["saturated_fraction"] = float(self.saturated[r] / steps) if steps else float("nan")
        if steps:  # the reversals the run reached, as summarize finds them in its rows
            out.update(reversal_summary([self.reversal_peak[r, j] for j, w in enumerate(self.windows)
                                         if w[1] < steps]))
        return out


def run_batch(
    reference: ReferenceTable,
    runs: Sequence[BatchRun],
    *,
    order: str = "gauss-seidel",
    v_ahead: float = PAPER_V_AHEAD,
    a_ahead: float = PAPER_A_AHEAD,
    step_size: float = SAMPLE_PERIOD,
    keep: Collection[int] = (),
    labels: Sequence[str | None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[BatchOutcome]:
    """Run every run of ``runs`` against ``reference`` in lockstep.

    Parameters
    ----------
    reference : ReferenceTable
        Shared by all runs; its sample time must equal ``step_size``.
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

    Returns
    -------
    list of BatchOutcome
        One per run, in the order of ``runs``.
    """
    if order not in EXECUTION_MODES:
        raise RunError(f"order must be one of {list(EXECUTION_MODES)}, got {order!r}")
    check_reference(reference, step_size)
    outcomes: list[BatchOutcome | None] = [None] * len(runs)
    systems: list[System] = []
    index: list[int] = []
    checked: dict[Any, Any] = {}  # each component's values checked (and made) once
    for r, run in enumerate(runs):
        try:
            system = build_system(reference, run.contour, run.parameters)
        except SystemDescriptionError as exc:
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=exc)
            continue
        try:
            for comp in system.components:
                _made(comp, checked)
            travel = tuple(system.component("Plant").parameters.get(f"travel.{a}") for a in AXES)
            if travel not in checked:
                try:
                    check_travel(reference, system)
                    checked[travel] = None
                except RunError as exc:
                    checked[travel] = exc
            if checked[travel] is not None:
                raise checked[travel]
        except ParameterError as exc:  # as run() words it
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=RunError(str(exc)))
            continue
        except RunError as exc:
            outcomes[r] = BatchOutcome({}, 0, 0.0, 0.0, refused=exc)
            continue
        systems.append(system)
        index.append(r)
    if systems:
        fed = reference.shifted(v_ahead, a_ahead)
        signals = {s: fed[s].to_numpy() for s in REFERENCE_SIGNALS}
        keep_set = set(keep)
        keep_local = [j for j, r in enumerate(index) if r in keep_set]
        done = _lockstep(systems, reference, signals, order, float(step_size), keep_local,
                         progress, checked)
        look = {"v_ahead": v_ahead, "a_ahead": a_ahead, "source": "master"}
        for j, (outcome, raw) in enumerate(done):
            r = index[j]
            if raw is not None:
                outcome.results = to_results(raw, reference, systems[j], backend="batch",
                                             look_ahead=look,
                                             label=labels[r] if labels else None)
            outcomes[r] = outcome
    return outcomes  # type: ignore[return-value]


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


def _blocks(system: System, h: float, made: dict[Any, Any]) -> dict[str, Any]:
    """Each component's block, built as the direct backend builds it."""
    blocks = {comp.name: spec(comp.kind).block(_made(comp, made)) for comp in system.components}
    for axis in (blocks["Plant"].x, blocks["Plant"].y):
        axis.set_step(h)
    return blocks


def _lockstep(systems: Sequence[System], table: ReferenceTable,
              signals: Mapping[str, np.ndarray], order: str, h: float, keep: Sequence[int],
              progress: Callable[[int], None] | None, made: dict[Any, Any]
              ) -> list[tuple[BatchOutcome, Any]]:
    t_wall = time.perf_counter()
    N = len(systems)
    blocks = [_blocks(s, h, made) for s in systems]
    stages = [b["Plant"] for b in blocks]
    dobs = [b["Controller"] for b in blocks]
    contours = [b["Contour"] for b in blocks]
    ax = [_stack([getattr(s, a).constants for s in stages], AxisConstants.FIELDS) for a in AXES]
    for c in ax:
        axis_flags(c, np.any, np.all, np.min)
    n_max = int(max(int(c.n.max()) for c in ax))
    dc = [_stack([getattr(d, a) for d in dobs], DOB_AXIS_FIELDS) for a in AXES]
    coeff = np.array([observer_coefficients(d.params, h) for d in dobs])
    decay, L = coeff[:, 0], coeff[:, 1]
    cp = _stack([c.params for c in contours],
                ("C11", "C22", "k1", "k2", "alpha", "length_unit", "enabled", "v_min"))
    # state: plant (per axis), observer, contour frame and outputs
    q = [np.array([getattr(s, a).q for s in stages]) for a in AXES]
    v = [np.zeros(N), np.zeros(N)]
    acc = [np.zeros(N), np.zeros(N)]
    z = [np.zeros(N), np.zeros(N)]
    qm = [np.array([getattr(s, a).q_meas for s in stages]) for a in AXES]
    vm = [np.zeros(N), np.zeros(N)]
    F_dis = [np.zeros(N), np.zeros(N)]
    i_app = [np.zeros(N), np.zeros(N)]
    w = [np.zeros(N), np.zeros(N)]
    started = False
    i_out = [np.zeros(N), np.zeros(N)]
    i_dis = [np.zeros(N), np.zeros(N)]
    has_frame = np.zeros(N, bool)
    nx, ny = np.zeros(N), np.zeros(N)
    cout = [np.zeros(N) for _ in range(6)]  # i_c.x, i_c.y, e_n, e_t, s_n, s_t
    alive = np.ones(N, bool)
    steps = np.zeros(N, int)
    errors: list[str | None] = [None] * N
    i_max = np.array([[getattr(s, a).params.i_max for s in stages] for a in AXES])
    data = table.data
    metrics = _Accumulator(N, i_max, reversal_windows(
        data["t"].to_numpy(), data["v_ref.x"].to_numpy(), data["v_ref.y"].to_numpy()))
    path = PathDistance(table.data["q_ref.x"].to_numpy(), table.data["q_ref.y"].to_numpy())
    ref = np.column_stack([signals[s] for s in REFERENCE_SIGNALS])
    n = len(ref)
    jacobi = order == "jacobi"
    # the kept runs' records, one array (run, row, column): a step writes them all at once
    kept = np.array(sorted(set(keep)), dtype=int)
    rec_all = np.empty((len(kept), n + 1, 6 + 6 + 4 + 12))
    recs = {int(j): rec_all[i] for i, j in enumerate(kept)}

    def record_row(row: int, k: int) -> None:
        if len(kept):
            rec_all[:, row, :6] = ref[k]
            outs = (*cout, *i_out, *i_dis, *qm, *vm, *q, *v, *F_dis, *i_app)
            rec_all[:, row, 6:] = np.array(outs)[:, kept].T

    record_row(0, 0)

    def fail(mask: np.ndarray, who: str, message: Callable[[int], str], k: int) -> None:
        for r in np.flatnonzero(mask & alive):
            errors[r] = f"{who} at t = {k * h:.6f} s: {message(r)}"
            steps[r] = k
        alive[mask] = False

    with np.errstate(all="ignore"):  # a failed run goes on as garbage, masked out
        for k in range(n):
            qrx, qry, vrx, vry, arx, ary = ref[k]
            q_true_before = (q[0], q[1])
            i_applied_before = (i_app[0], i_app[1])
            # Contour: reads the plant's measured outputs of the last step
            has_frame, nx, ny, *new_c, _speed = contour_step(  # a table is finite: no NaN
                XP, cp, has_frame, nx, ny, qrx, qry, vrx, vry, qm[0], qm[1], vm[0], vm[1], *cout)
            bad = has_frame & (np.isnan(new_c[4]) | np.isnan(new_c[5]))
            if bad.any():
                fail(bad, "Contour (SlidingModeContour)",
                     lambda r: "contour controller input is NaN (q, v or q_ref)", k)
            i_c_prev = cout[0], cout[1]
            cout = new_c
            i_c = i_c_prev if jacobi else (cout[0], cout[1])
            # Controller: Eqs. 19-23, 29
            i_prev = (i_out[0], i_out[1])
            new_i = []
            for a, (qr, vr, ar) in enumerate(((qrx, vrx, arx), (qry, vry, ary))):
                i_a, i_dis[a], w[a] = dob_axis_step(XP, dc[a], w[a], started, qr, vr, ar,
                                                    qm[a], vm[a], i_c[a], decay, L)
                bad = np.isnan(i_a)
                if bad.any():
                    fail(bad, "Controller (AccelerationDOB)",
                         lambda r, a=a: f"output 'i.{AXES[a]}' is NaN: check the inputs", k)
                new_i.append(i_a)
            started = True
            i_out = new_i
            i_in = i_prev if jacobi else (i_out[0], i_out[1])
            # Plant: Eq. 18 per axis (x first: its error is the one reported, as alone)
            for a in range(2):
                bad = np.isnan(i_in[a])
                if bad.any():
                    fail(bad, "Plant (XYStage)", lambda r, a=a: f"input 'i.{AXES[a]}' is NaN", k)
                (q_a, v[a], acc[a], z[a], qm[a], vm[a], F_dis[a], i_app[a]) = axis_step(
                    XP, ax[a], q[a], v[a], acc[a], z[a], qm[a], vm[a],
                    np.where(bad, 0.0, i_in[a]), h, n_max)
                out = ~((-ax[a].travel <= q_a) & (q_a <= ax[a].travel))
                if out.any():
                    fail(out, "Plant (XYStage)",
                         lambda r, a=a, q_a=q_a: travel_message(AXES[a], float(q_a[r]),
                                                                float(ax[a].travel[r])), k)
                q[a] = q_a
            # row k: the plant before the step, the controllers' outputs at t_k
            e_contour = path(q_true_before[0], q_true_before[1])
            metrics.add(alive, {"e_n": cout[2], "e_t": cout[3], "e_contour": e_contour},
                        i_applied_before, k)
            steps[alive] = k + 1
            record_row(k + 1, k)
            if progress is not None and (k + 1) % 1000 == 0:
                progress(k + 1)
    wall = time.perf_counter() - t_wall
    kinds = {c.name: c.kind for c in systems[0].components}
    keys = [f"{FEED}.{s}" for s in REFERENCE_SIGNALS] + [
        f"{name}.{port.name}" for name in ("Contour", "Controller", "Plant")
        for port in spec(kinds[name]).outputs]
    sampled = [True] * 16 + [False] * 12
    done = []
    for r in range(N):
        k = int(steps[r])
        outcome = BatchOutcome(metrics.metrics(r, k), k, k * h, wall / N, error=errors[r])
        raw = None
        if r in recs:
            raw = record(keys, recs[r][: k + 1], sampled, start_time=0.0, step_size=h,
                         mode=order, wall_time=wall / N, error=errors[r])
        done.append((outcome, raw))
    return done


__all__ = ["BatchOutcome", "BatchRun", "MasterError", "run_batch"]
