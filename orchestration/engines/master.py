"""The master algorithm: fixed-step co-simulation of a declared system.

Read top to bottom, one run is

1. **setup** -- the stepping plan (:func:`orchestration.engines.plan.step_plan`, computed
   once: the order and one flat signal vector, the reference signals first, then each
   slave's outputs contiguously, then a constant zero for open inputs); instantiate one
   slave per component (direct or FMU backend) and apply the parameters;
2. **initialize** -- every slave leaves initialization; its initial outputs are read;
3. **do_step** ``k = 0 .. n-1`` at ``t = t0 + k h`` (an integer step counter, never
   ``t += h``), by the plan's one loop (:func:`orchestration.engines.plan.step_loop`, which
   the batch and the linearization run too, each slave's calls bound once as a
   :class:`~orchestration.engines.plan.Turn`): the reference row ``k`` is written into the
   signal vector, then

   - *Gauss-Seidel*: each slave in the declared order reads its inputs from the signal
     vector as it is now (so a controller's output reaches the plant in the same step:
     the paper's zero-delay loop), steps, and writes its outputs;
   - *Jacobi*: all slaves read their inputs first (the previous step's outputs), then all
     step, then all write (as libcosim's fixed-step algorithm does);

   and the observers (:class:`Recorder` and any the caller adds, apart from the stepping:
   :class:`~orchestration.engines.plan.Observer`) see the signal vector; when every slave
   is a block of the compiled core the same plan is stepped by ``core_loop`` in C
   (:mod:`orchestration.engines.native_loop`), the observers shown its rows;
4. **terminate**.

Recorded rows are aligned in time: row ``k`` holds, for time ``t_k``, the reference, the
plant's outputs at ``t_k`` (its state *before* the step) and each sampled controller's
output computed at ``t_k`` and held over the step.

A slave that fails (an FMU error status, a NaN, the stage leaving its travel) stops the
run; everything recorded until then is returned with ``complete = False`` and the error.
"""

from __future__ import annotations

import contextlib
import math
import operator
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD
from components.common.errors import ContouringError
from components.parameters import ParameterError
from orchestration.engines import interrupts
from orchestration.engines.plan import Observer, StepPlan, Turn, step_loop, step_plan
from orchestration.engines.slaves import (
    DirectSlave,
    NativeSlave,
    Slave,
    SlaveError,
    block_maker,
    check_parameters,
    direct_core,
)
from orchestration.system import (
    EXECUTION_MODES,
    GAUSS_SEIDEL,
    REFERENCE_SIGNALS,
    System,
    SystemDescriptionError,
)

SlaveFactory = Callable[[str, str], Slave]


class MasterError(ContouringError, ValueError):
    """The run cannot start: bad step, mode, reference or system."""


@dataclass
class RawResult:
    """What the master recorded, time first (as fmpy's results are).

    ``columns`` names each column of ``values`` (``t`` first); ``sources`` maps a column
    to the ``"<Component>.<port>"`` or ``"feed.<signal>"`` it came from; ``guids``
    the GUID of each component's FMU (none for the direct backend); ``start_values`` the
    block parameters each component's FMU starts at, as its model description declares
    them (:func:`orchestration.engines.fmu_slave.start_parameters`; none for the direct
    backend, whose blocks start at the catalogue's defaults): what a parameter the run does
    not set runs with.  Plain metadata, no live slave outlives the run.
    """

    columns: list[str]
    sources: dict[str, str]
    values: np.ndarray
    complete: bool
    error: str | None
    wall_time: float
    mode: str
    step_size: float
    guids: dict[str, str] = field(default_factory=dict)
    start_values: dict[str, dict[str, Any]] = field(default_factory=dict)


def _nan_message(slave: Slave, y: Sequence[float], t: float) -> str:
    bad = [n for n, v in zip(slave.output_names, y, strict=True) if v != v]
    return (f"{slave.name} ({slave.kind}) at t = {t:.6f} s: output "
            f"{', '.join(f'{slave.name}.{n}' for n in bad)} is NaN")


def _collector(slave: Slave, sig: list[float], a: int, b: int) -> Callable[[float], None]:
    """The slave's ``collect(t)`` (:class:`~orchestration.engines.plan.Turn`): its outputs
    into ``sig[a:b]``, a NaN among them a :class:`SlaveError` naming them."""
    get_outputs = slave.get_outputs

    def collect(t: float) -> None:
        y = get_outputs()
        total = sum(y)  # NaN propagates: one test instead of one per output
        if total != total:
            raise SlaveError(_nan_message(slave, y, t))
        sig[a:b] = y

    return collect


def direct_factory(name: str, kind: str) -> Slave:
    """The direct backend: the block of the compiled core (:class:`NativeSlave`, when it is
    built and ``CONTOURING_CORE`` is not ``python``: :func:`~orchestration.engines.slaves.
    direct_core`), else the ``components`` block called in-process (:class:`DirectSlave`);
    bit for bit the same."""
    from fmus.native.core import TABLE_BLOCKS, say_python_blocks

    core = direct_core()
    if core is not None and kind in core.blocks:
        return NativeSlave(name, kind, core.blocks[kind])
    if core is not None and kind not in TABLE_BLOCKS:  # a table block: its FMU's C
        say_python_blocks("direct", [kind])
    return DirectSlave(name, kind, block_maker(kind))


def simulate(
    system: System,
    reference: Mapping[str, Sequence[float]],
    *,
    step_size: float = SAMPLE_PERIOD,
    mode: str = GAUSS_SEIDEL,
    start_time: float = 0.0,
    n_steps: int | None = None,
    slave_factory: SlaveFactory = direct_factory,
    progress: Callable[[int], None] | None = None,
    checked: bool = False,
    observers: Sequence[Observer] = (),
) -> RawResult:
    """Run ``system`` against ``reference`` (arrays per signal, one sample per step).

    Parameters
    ----------
    system : System
    reference : mapping
        ``{"q_ref.x": array, ...}`` with every signal the connections read, all of one
        length ``n`` (the number of steps), already shifted for any look-ahead; empty
        when a component of the system plays the reference.
    n_steps : int, optional
        Number of steps; required when ``reference`` is empty.
    step_size : float
        Fixed communication step [s].
    mode : {"gauss-seidel", "jacobi"}
    slave_factory : callable
        ``(name, kind) -> Slave``: the backend.
    progress : callable, optional
        Called with the number of steps done, every 1000 steps.
    checked : bool
        The caller has already run :func:`~orchestration.engines.slaves.check_parameters`
        on exactly these components (:func:`orchestration.run.run` does, before any FMU is
        looked for), so the master does not check them again.
    observers : sequence of Observer
        Observers of the loop beside the master's own :class:`Recorder`
        (:class:`orchestration.engines.plan.Observer`): each sees the signal vector after
        initialization and after each step.
    """
    if not (isinstance(step_size, float | int) and math.isfinite(step_size) and step_size > 0):
        raise MasterError(f"step_size must be a positive number of seconds, got {step_size!r}")
    if mode not in EXECUTION_MODES:
        raise MasterError(f"mode must be one of {list(EXECUTION_MODES)}, got {mode!r}")
    ref_names = [s for s in REFERENCE_SIGNALS if s in reference]
    lengths = {len(reference[s]) for s in ref_names}
    if n_steps is not None:
        lengths.add(n_steps)
    if len(lengths) != 1:
        raise MasterError(
            f"reference signals and n_steps must give one common length, got {sorted(lengths)}"
        )
    n = lengths.pop()
    if not isinstance(n, int) or n < 1:
        raise MasterError(f"the run needs at least one step, got {n!r}")

    if not checked:  # the blocks' own checks, the same for every backend, before any slave exists
        try:
            check_parameters(system.components)
        except ParameterError as exc:
            raise MasterError(str(exc)) from exc

    # 1. setup: slaves and the signal layout, from the stepping plan (computed once)
    try:
        plan_ = step_plan(system, mode, ref_names)
    except SystemDescriptionError as exc:
        raise MasterError(str(exc)) from exc
    try:  # a missing or unreadable FMU: the run cannot start
        slaves = {c.name: slave_factory(c.name, c.kind) for c in system.components}
        # what a parameter the run does not set runs with: an FMU's start values
        starts = {name: s.start_values() for name, s in slaves.items() if hasattr(s, "start_values")}
    except SlaveError as exc:
        raise MasterError(str(exc)) from exc
    n_sig = plan_.size
    plan = []
    for step in plan_.steps:
        s = slaves[step.name]
        a, b = step.outputs
        if tuple(f"{step.name}.{n}" for n in s.output_names) != plan_.signals[a:b] \
                or len(s.input_names) != len(step.inputs):
            raise MasterError(f"{step.name} ({step.kind}): the slave's ports "
                              f"{list(s.input_names)} -> {list(s.output_names)} are not its "
                              f"block's; rebuild its FMU")
        idx = list(step.inputs)
        if len(idx) > 1:
            getter = operator.itemgetter(*idx)
        elif idx:
            getter = lambda v, i=idx[0]: (v[i],)  # noqa: E731 - itemgetter of one is no tuple
        else:
            getter = lambda v: ()  # noqa: E731 - a source (no inputs)
        plan.append((s, getter, a, b))

    ref_array = (np.column_stack([np.asarray(reference[s], dtype=float) for s in ref_names])
                 if ref_names else None)
    ref_rows = ref_array.tolist() if ref_array is not None else [[]] * n
    n_ref = len(ref_names)
    sig = [0.0] * n_sig
    recorder = Recorder(plan_, n)
    watchers = [recorder, *observers]
    error: str | None = None
    t_wall = time.perf_counter()
    h = float(step_size)
    deferred = contextlib.ExitStack()  # Ctrl-C waits for the end of a step, until the finally
    stop = deferred.enter_context(interrupts.deferred())  # Ctrl-C and SIGTERM alike
    try:
        for c in system.components:
            slaves[c.name].setup(c.parameters, start_time, h)
        # 2. initialize
        for s, _, a, b in plan:
            s.initialize()
            sig[a:b] = s.get_outputs()
        for watcher in watchers:
            watcher.observe(0, sig)
        # 3. do_step
        native = [s for s, _, _, _ in plan if isinstance(s, NativeSlave)]
        if n_ref and len(native) == len(plan):  # every block on the core: the loop in C
            from orchestration.engines.native_loop import simulate_native

            k_done, error, interrupted = simulate_native(
                native[0].block.core, plan_, native, ref_array, n, start_time, h, recorder,
                progress, stop, observers)
            signum = stop() if interrupted else 0
        else:  # the plan's loop (plan.step_loop), each slave's turn bound once
            def feed(k: int) -> None:
                sig[0:n_ref] = ref_rows[k]

            turns = [Turn(getter, s.set_inputs, s.do_step, _collector(s, sig, a, b))
                     for s, getter, a, b in plan]
            k_done, signum = step_loop(turns, plan_.jacobi, n, h, feed=feed, signals=sig,
                                       observers=watchers, t0=start_time, progress=progress,
                                       stop=stop)
        if signum:
            error = f"{interrupts.message(signum)} at t = {start_time + k_done * h:.6f} s"
    except SlaveError as exc:
        error = str(exc)
    finally:
        for s in slaves.values():
            with contextlib.suppress(Exception):  # a failing terminate must not hide the result
                s.terminate()
        deferred.close()
    wall = time.perf_counter() - t_wall

    raw = recorder.result(start_time=start_time, step_size=h, mode=mode, wall_time=wall,
                          error=error)
    raw.guids = {name: s.guid for name, s in slaves.items() if getattr(s, "guid", None)}
    raw.start_values = starts
    return raw


class Recorder:
    """The master's observer, apart from the stepping (libcosim's observers, fmpy's
    ``Recorder``): it keeps the signal vector after initialization and after each step, and
    gives the :class:`RawResult` aligned in time by :func:`record` (row ``k`` at ``t_k``,
    continuous outputs taken before the step)."""

    def __init__(self, plan: StepPlan, n_steps: int) -> None:
        self.plan = plan
        self.rec = np.empty((n_steps + 1, plan.size))
        self.rows = 0

    def observe(self, steps: int, sig: Sequence[float]) -> None:
        """Record the signal vector after ``steps`` steps (0: after initialization)."""
        self.rec[steps] = sig
        self.rows = steps + 1

    def result(self, **kwargs) -> RawResult:
        """What was observed, as :func:`record` gives it (``kwargs``: its keywords)."""
        keys = list(self.plan.signals)
        return record(keys, self.rec[: self.rows, : len(keys)], list(self.plan.sampled),
                      **kwargs)


def column_names(keys: list[str]) -> list[str]:
    """Result column of each ``"<Component>.<port>"``: the bare port if unique, else the key.

    One rule for the master and every other engine, so all name columns alike.
    """
    bare = [k.partition(".")[2] for k in keys]
    return [b if bare.count(b) == 1 else k for k, b in zip(keys, bare, strict=True)]


def record(keys: list[str], rec: np.ndarray, sampled: list[bool], *, start_time: float,
           step_size: float, mode: str, wall_time: float, error: str | None) -> RawResult:
    """A :class:`RawResult` from an engine's record, aligned in time (see the module doc).

    The master's observer and the other engines (libcosim, the container FMU) all end
    here, so their results are aligned, cut and named by one rule.

    Parameters
    ----------
    keys : list of str
        ``"<Component>.<port>"`` of each column of ``rec``.
    rec : ndarray, shape (k + 1, len(keys))
        Row 0 after initialization, row ``j + 1`` after step ``j``.
    sampled : list of bool
        Per column: a sampled block's output (row ``k`` takes the value after step ``k``,
        computed at ``t_k``) or a continuous one (row ``k`` takes the value at ``t_k``,
        before the step).
    """
    k_done = len(rec) - 1
    cols = np.flatnonzero(sampled)
    aligned = rec[:-1].copy()
    aligned[:, cols] = rec[1:, cols]
    t = start_time + np.arange(k_done) * step_size
    if error is None and k_done and not np.isfinite(aligned).all():
        bad_row, bad_col = np.argwhere(~np.isfinite(aligned))[0]
        error = f"{keys[bad_col]} is not finite at t = {t[bad_row]:.6f} s"
        aligned, t = aligned[:bad_row], t[:bad_row]
    names = column_names(keys)
    return RawResult(
        columns=["t", *names],
        sources={"t": "time", **dict(zip(names, keys, strict=True))},
        values=np.column_stack([t, aligned]) if len(t) else np.empty((0, len(keys) + 1)),
        complete=error is None, error=error, wall_time=wall_time, mode=mode, step_size=step_size,
    )
