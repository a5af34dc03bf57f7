"""``contouring tune``: one block's gains under the constraints of ``docs/tuning.md``.

One generation is one call of the batch backend per training reference (every candidate
at once, :func:`orchestration.engines.batch.run_batch`) and one batch of linearizations
(every candidate x plant corner x path direction,
:func:`orchestration.tuning.linearize.linearize`).  The search box is the law's box of equal
reach (:mod:`orchestration.tuning.reach`, ``docs/tuning.md`` Changes 6), normalized to
:math:`[0, 1]^n`; the optimizer (IPOP CMA-ES with the start points, Changes 7) is
:mod:`orchestration.tuning.search`.  Candidates are ranked: every feasible one before every
infeasible one, the feasible by the objective, the infeasible by their summed relative
violation (so the search moves toward and along the bounds).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import itertools
import math
import os
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import UnknownBlockError, spec
from components.common.errors import ContouringError
from components.parameters import describe
from components.roles import AXES, CONTOUR, CONTROLLER, PLANT, REFERENCE, RoleError
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.engines.run_description import check_settings
from orchestration.results.metrics import ERROR_SIGNALS, STATS, metric_key
from orchestration.system import NO_BLOCK, played_parameters
from orchestration.tuning import constraints as limits
from orchestration.tuning.gains import NOT_EVALUATED, Constraint, GainsFile, Tune
from orchestration.tuning.reach import search_box
from orchestration.tuning.robust import LinearizationShare, linearized_constraints, timed
from orchestration.tuning.search import Outcome, declared_budget, restarts
from trajectory.table import ReferenceTable

#: The units of the parameters tuned in a contour block (``docs/tuning.md``): gains and
#: surface coefficients.
TUNED_UNITS = ("A/m", "A.s/m", "A/m.s", "1/s")
#: The acceleration controller's gains tuned with ``--contour none``.
BASELINE_GAINS = tuple(f"{CONTROLLER}.{g}.{a}" for a in AXES for g in ("Kp", "Kv"))
#: Candidates per generation of the first CMA-ES run (IPOP doubles it at each restart).
POPULATION = 80
#: The objective.
OBJECTIVE = metric_key("mean_abs", "e_contour")
#: The commanded current, the series constraint (c) reads.
CURRENT = tuple(f"{CONTROLLER}.i.{a}" for a in AXES)
#: The true position, the series the simulated (a.2) reads.
POSITION = tuple(f"{PLANT}.q_true.{a}" for a in AXES)
#: The paper's loop of (c)'s reference: Table 1's gains, the sliding-mode controller.
TABLE1_BLOCK = "SlidingModeContour"


class TuneError(ContouringError, ValueError):
    """A tuning request that cannot be made (unknown block, bad budget); says which input."""


def tuned_names(block: str | None) -> tuple[str, ...]:
    """The flat parameter keys tuned for ``block`` (``None``: the baseline's Kp, Kv)."""
    if block is None:
        return BASELINE_GAINS
    try:
        entry = spec(block)
    except UnknownBlockError as exc:
        raise TuneError(f"--contour: {exc}") from None
    if CONTOUR not in entry.roles:
        raise TuneError(f"--contour: block {block} does not fill the contour role")
    names = tuple(f"{CONTOUR}.{p.name}" for p in describe(entry.defaults())
                  if p.unit in TUNED_UNITS and p.type is float)
    if not names:
        raise TuneError(f"--contour: block {block} has no gain to tune (units {TUNED_UNITS})")
    return names


def catalogue_gains(block: str | None, names: Sequence[str]) -> dict[str, float]:
    """The catalogue defaults of the gains ``names`` (flat keys): Table 1's for the paper's
    blocks and the acceleration controller, ``docs/controllers.md``'s for the others."""
    from components.catalogue import default_parameters

    kinds = {CONTOUR: block, CONTROLLER: "AccelerationDOB"}
    return {n: float(default_parameters(kinds[n.split(".", 1)[0]])[n.split(".", 1)[1]])
            for n in names}


def is_linear(block: str | None, parameters: Mapping[str, Any]) -> bool:
    """The loop with ``block`` has a linearization on a straight line (``BlockSpec.linear``)."""
    if block is None:
        return True
    from components.parameters import with_values

    entry = spec(block)
    own = {k.split(".", 1)[1]: v for k, v in parameters.items() if k.startswith(CONTOUR + ".")}
    return entry.is_linear(with_values(entry.defaults(), own))


#: The violation an infinite margin counts (an unstable plant, a run that stopped).
VIOLATION_CAP = 1e3


@dataclass
class Evaluation:
    """One candidate: its gains, objective, constraints (value, bound, unit) and metrics."""

    gains: dict[str, float]
    objective: float
    constraints: dict[str, tuple[float, float, str]]
    training: dict[str, dict[str, float]]
    unused_states: dict[str, float] = field(default_factory=dict)  # docs/tuning.md Changes 4
    #: (a.1) at each plant (``constraints.PLANTS``: nominal and the four corners,
    #: Changes 9); the constraint ``sensitivity_peak`` is the worst of them.
    peaks: dict[str, float] = field(default_factory=dict)

    @property
    def violation(self) -> float:
        """Sum of the relative violations (0: feasible); an infinite one (an unstable
        plant's |S| peak, a run that did not complete) counts :data:`VIOLATION_CAP`, so
        infeasible candidates still rank by their finite violations (the spectral radius
        past 1) instead of all tying (``docs/tuning.md`` Changes 11)."""
        total = 0.0
        for value, bound, _ in self.constraints.values():
            if isinstance(value, float) and math.isnan(value):
                continue  # not evaluated (n/a)
            total += min(VIOLATION_CAP, max(0.0, limits.margin(value, bound)))
        return total if math.isfinite(self.objective) else total + VIOLATION_CAP

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0

    def rank_value(self) -> float:
        return self.objective if self.feasible else 1e9 * (1.0 + self.violation)


@dataclass
class Problem:
    """What is tuned, on what, under which bounds."""

    block: str | None
    training: Sequence[tuple[str, ReferenceTable]]
    base: Mapping[str, Any] = field(default_factory=dict)
    v_ahead: float = 1.0
    a_ahead: float = 2.0
    noise_reference: float = math.nan  # the Table 1 loop's RMS above 1 kHz [A]
    #: A ``dask.distributed.Client``: each batch split into one chunk per worker thread.
    client: Any = None
    #: Gains held equal to another (a variant, :data:`orchestration.tuning.reach.VARIANTS`):
    #: tied gain -> the free gain it equals.
    ties: Mapping[str, str] = field(default_factory=dict)
    #: Each training run's source: an experiment's name or a reference CSV's full path.
    train_sources: list[str] = field(default_factory=list)
    #: A learning block in the Reference role of every candidate's loop (``--learn``);
    #: :meth:`play` gives it each training reference.
    learn: str | None = None
    #: Training reference name -> the learning block's parameters for it (:meth:`play`).
    played: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    #: With a :attr:`client`: the part of a generation's linearization done here.
    share: LinearizationShare = field(default_factory=LinearizationShare)
    #: The cluster's warm-up task (:meth:`warm_cluster`), held until the first generation.
    warming: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        # the run description's settings, refused as run() and run_batch() refuse them
        check_settings(v_ahead=self.v_ahead, a_ahead=self.a_ahead)
        every = tuned_names(self.block)
        unknown = [n for n in (*self.ties, *self.ties.values()) if n not in every]
        if unknown:
            raise TuneError(f"ties: {', '.join(unknown)} not a tuned gain of "
                            f"{self.block or NO_BLOCK} ({', '.join(every)})")
        self.names = tuple(n for n in every if n not in self.ties)
        self.box = search_box(self.block, self.names, self.ties, self.base)

    @property
    def default_gains(self) -> dict[str, float]:
        """The block's catalogue defaults of every tuned gain (always a start point,
        ``docs/tuning.md`` Changes 8), the tied ones taken from their free gain."""
        own = catalogue_gains(self.block, tuned_names(self.block))
        return {**own, **{t: own[f] for t, f in self.ties.items()}}

    @property
    def blocks(self) -> dict[str, str]:
        learning = {} if self.learn is None else {REFERENCE: self.learn}
        return {**learning, CONTOUR: NO_BLOCK if self.block is None else self.block}

    def play(self) -> None:
        """With :attr:`learn`: what the learning block takes from each training reference,
        the look-ahead and the lap period (:func:`orchestration.system.played_parameters`,
        which refuses a reference it cannot play:
        :class:`~orchestration.system.SystemDescriptionError`); the table itself is the
        run's, handed to the block in memory by the batch (no file written)."""
        self.played = {}
        if self.learn is None:
            return
        for name, table in self.training:
            self.played[name] = played_parameters({REFERENCE: self.learn}, table, None,
                                                  self.v_ahead, self.a_ahead)

    def gains(self, u: np.ndarray) -> dict[str, float]:
        """The gains at ``u`` in the normalized box ``[0, 1]^n`` (the tied ones included)."""
        return self.box.gains(u)

    def simulate(self, parameter_sets: Sequence[Mapping[str, Any]], blocks: Mapping[str, str],
                 series: Sequence[str] = CURRENT, here: bool = False) -> dict[str, list[Any]]:
        """Every parameter set on every training reference: the outcomes per reference.

        One batch holds every (parameter set, reference) pair, the references padded and
        masked (:func:`~orchestration.engines.batch.run_batch`): a batch step costs about
        the same for 40 runs as for 80, so the training references share the steps of
        the longest instead of each being stepped in turn.  With a Dask client (and not
        ``here``) the batch is split in one chunk per worker.
        """
        options = {"v_ahead": self.v_ahead, "a_ahead": self.a_ahead, "series": tuple(series)}
        base = self.base if blocks == self.blocks else {  # the tuned block's own (--set) left out
            k: v for k, v in self.base.items() if not k.startswith(CONTOUR + ".")}
        learning = REFERENCE in blocks  # the learning block plays each reference: its own values
        pairs = [(name, table, BatchRun(contour=True, blocks=blocks, parameters={
                    **base, **(self.played[name] if learning else {}), **p}))
                 for name, table in self.training for p in parameter_sets]
        tables = [table for _, table, _ in pairs]
        every = [run for _, _, run in pairs]
        if self.client is None or here:
            flat = run_batch(tables, every, **options)
        else:  # the runs of a batch are independent: chunks give the same outcomes, in order
            n = max(1, min(len(every), len(self.client.nthreads())))
            bounds = np.linspace(0, len(every), n + 1).astype(int)
            futures = [self.client.submit(run_batch, tables[a:b], every[a:b], pure=False,
                                          **options) for a, b in itertools.pairwise(bounds)]
            flat = [o for chunk in self.client.gather(futures) for o in chunk]
        out: dict[str, list[Any]] = {name: [] for name, _ in self.training}
        for (name, _, _), outcome in zip(pairs, flat, strict=True):
            out[name].append(outcome)
        return out

    def measure_reference_noise(self) -> float:
        """(c)'s reference: Table 1's loop (the sliding-mode controller) on the training runs,
        in this process (one run per reference: a cluster would add only its start-up)."""
        outcomes = self.simulate([{}], {CONTOUR: TABLE1_BLOCK}, here=True)
        self.noise_reference = _noise([o[0] for o in outcomes.values()], self.h)
        return self.noise_reference

    def warm_cluster(self) -> None:
        """Start the :attr:`client`'s workers on this problem's linearization (Table 1's
        gains: the imports, the core loaded, the first loops made) while this process
        measures the reference noise, so that the first generation does not wait for a
        worker's start-up (some 0.8 s measured on the 2-core machine).  Nothing is read
        from it; the task is kept until the first generation is evaluated."""
        if self.client is not None and self.learn is None and is_linear(self.block, self.base):
            self.warming = self.client.submit(linearized_constraints, self.block,
                                              dict(self.base), [{}], pure=False)

    @property
    def h(self) -> float:
        return self.training[0][1].sample_time

    def evaluate(self, X: np.ndarray) -> list[Evaluation]:
        """The candidates ``X`` (rows: coordinates in the normalized box), one generation."""
        return self.evaluate_gains([self.gains(x) for x in X])

    def evaluate_gains(self, gains: Sequence[Mapping[str, float]]) -> list[Evaluation]:
        """The candidates given by their gains (flat parameter keys), one generation.

        One batch holds the candidates' training runs and, for a candidate whose law has no
        linearization, its four corners of (a) (simulated); with a Dask client the
        linearization of the others runs on the cluster while this process runs the
        batch, and this process takes :attr:`share` of it after the batch."""
        gains = [dict(g) for g in gains]
        # a loop with a learning block has no linearization (it learns over the laps): its
        # (a) is simulated at the four corners, each learning on its own plant
        linear = [self.learn is None and is_linear(self.block, {**self.base, **g})
                  for g in gains]
        nonlinear = [j for j, ok in enumerate(linear) if not ok]
        corner_sets = [c for j in nonlinear for c in limits.corners({**self.base, **gains[j]})]
        linear_gains = [g for g, ok in zip(gains, linear, strict=True) if ok]
        series = (*CURRENT, *POSITION) if corner_sets else CURRENT
        # with a cluster, it linearizes while this process runs the batch, then this
        # process linearizes its share (LinearizationShare; measured on the 2-core machine:
        # a batch step costs about the same for 40 runs as for 80, so the batch is not split)
        on_cluster = self.client is not None and bool(linear_gains)
        n_here = self.share.split(len(linear_gains)) if on_cluster else len(linear_gains)
        cut = len(linear_gains) - n_here
        there, mine = linear_gains[:cut], linear_gains[cut:]
        future = self.client.submit(timed, linearized_constraints, self.block, dict(self.base),
                                    there, pure=False) if there else None
        start = time.perf_counter()
        sims = self.simulate([*gains, *corner_sets], self.blocks, series=series, here=on_cluster)
        outcomes = [[sims[name][j] for name, _ in self.training] for j in range(len(gains))]
        complete = [all(o.complete for o in outs) for outs in outcomes]
        # the batch's own figures while the cluster linearizes (a cost of this end, as the batch)
        noises = iter(_noises([outs for outs, ok in zip(outcomes, complete, strict=True) if ok],
                              self.h))
        batch_s = time.perf_counter() - start
        robust_here = self._linearized(mine)
        here_s = time.perf_counter() - start - batch_s
        waited = time.perf_counter()
        robust_there, there_s = self.client.gather(future) if there else ([], 0.0)
        waited = time.perf_counter() - waited
        robust = [*robust_there, *robust_here]
        self.warming = None
        if on_cluster:
            # waited for the cluster: its share took, seen from here, all this end's time and
            # the wait (its own measure leaves out the task's transfer and scheduling)
            there_s = max(there_s, batch_s + here_s + waited) if waited > 0.01 else there_s
            self.share.learn(len(linear_gains), n_here, batch_s, here_s, there_s)
        evals = []
        for j, g in enumerate(gains):
            training = {name: _training_metrics(sims[name][j]) for name, _ in self.training}
            objective = float(np.mean([t[OBJECTIVE] for t in training.values()])) \
                if complete[j] else math.inf
            sat = max((t.get("saturated_fraction", math.inf) for t in training.values()),
                      default=math.inf) if complete[j] else math.inf
            noise = next(noises) if complete[j] else math.inf
            evals.append(Evaluation(g, objective, {
                "saturated_fraction": (sat, limits.SATURATED_MAX, "1"),
                "current_noise": (noise, limits.NOISE_RATIO_MAX * self.noise_reference, "A"),
            }, training))
        for e, (constraints, unused, peaks) in zip(
                [e for e, ok in zip(evals, linear, strict=True) if ok], robust, strict=True):
            e.constraints.update(constraints)
            e.unused_states = unused
            e.peaks = peaks
        for i, j in enumerate(nonlinear):  # (a) by simulation: the corners' position error
            worst = 0.0
            for name, table in self.training:
                for o in sims[name][len(gains) + 4 * i:len(gains) + 4 * i + 4]:
                    worst = max(worst, _position_error(o, table) if o.complete else math.inf)
            evals[j].constraints["sensitivity_peak"] = (math.nan, limits.S_PEAK_MAX, "1")
            evals[j].constraints["corner_position_error"] = (worst, limits.POSITION_ERROR_MAX,
                                                             "m")
        return evals

    def _linearized(self, gains: Sequence[Mapping[str, float]]) -> list[tuple[Any, ...]]:
        """:func:`linearized_constraints` of this problem's block and base parameters."""
        return linearized_constraints(self.block, self.base, gains)


def _training_metrics(outcome: Any) -> dict[str, float]:
    keep = [metric_key(s, e) for e in ERROR_SIGNALS for s in STATS if s != "rms"]
    m = {k: float(outcome.metrics.get(k, math.nan)) for k in keep}
    m["saturated_fraction"] = float(outcome.metrics.get("saturated_fraction", math.nan))
    return m


def _noise(outcomes: Sequence[Any], h: float) -> float:
    return _noises([outcomes], h)[0]


def _noises(candidates: Sequence[Sequence[Any]], h: float) -> list[float]:
    """(c)'s current noise of each candidate's training outcomes, all at once."""
    return limits.current_noises([[{a: o.series[c] for a, c in zip(AXES, CURRENT, strict=True)}
                                   for o in outcomes] for outcomes in candidates], h)


def _position_error(outcome: Any, table: ReferenceTable) -> float:
    """Max over the run of |q_true - q_ref| [m] (row k of the series: after step k)."""
    n = len(outcome.series[POSITION[0]])
    ref = [table.data[f"q_ref.{a}"].to_numpy() for a in AXES]
    k = np.minimum(np.arange(1, n + 1), len(ref[0]) - 1)
    return float(np.max(np.hypot(outcome.series[POSITION[0]] - ref[0][k],
                                 outcome.series[POSITION[1]] - ref[1][k]))) if n else math.inf


# --- the optimizer ----------------------------------------------------------------------

def optimize(problem: Problem, budget: int | None, seed: int, population: int = POPULATION,
             progress: Callable[[int, Evaluation | None], None] | None = None,
             starts: Mapping[str, Mapping[str, float]] | None = None) -> Outcome:
    """The start points (the defaults and ``starts``: label -> gains), then IPOP CMA-ES in
    the law's box (:func:`orchestration.tuning.search.restarts`), ``budget`` candidates in
    all (``None``: the declared budget, :func:`~orchestration.tuning.search.declared_budget`);
    ``progress(evaluated, best)`` after each generation; Ctrl-C (KeyboardInterrupt) stops
    it with the best so far."""
    budget = declared_budget(len(problem.names)) if budget is None else budget
    if budget <= 0:
        raise TuneError(f"--budget must be a positive number of candidates, got {budget}")
    source = {"git_commit": _git("rev-parse", "HEAD"), **_tuning_md()}
    return restarts(problem, budget, seed, max(2, population), starts, progress, source)


# --- the file ---------------------------------------------------------------------------

def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _tuning_md() -> dict[str, str]:
    root = Path(__file__).resolve().parents[2]
    doc = root / "docs" / "tuning.md"
    digest = hashlib.sha256(doc.read_bytes()).hexdigest()[:16] if doc.exists() else "unknown"
    return {"sha256": digest, "commit": _git("log", "-1", "--format=%H", "--", str(doc))}


def _date() -> str:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    when = (_dt.datetime.fromtimestamp(int(epoch), _dt.UTC) if epoch
            else _dt.datetime.now(_dt.UTC)).replace(microsecond=0)
    return when.isoformat()


def result_file(problem: Problem, outcome: Outcome, seed: int, budget: int, population: int,
                extra: Mapping[str, Any] | None = None) -> GainsFile:
    """The gains file of an optimization's best candidate."""
    best = outcome.best
    if best is None:
        raise TuneError("no candidate was evaluated")
    # the best start point is a candidate (Changes 8): the best is never worse than it
    status = "interrupted" if outcome.interrupted else ("complete" if best.feasible else "infeasible")
    cons = {}
    every = {**best.constraints, **{f"sensitivity_peak.{plant}": (v, limits.S_PEAK_MAX, "1")
                                    for plant, v in best.peaks.items()}}
    for name, (value, bound, unit) in every.items():
        evaluated = not (isinstance(value, float) and math.isnan(value))
        cons[name] = Constraint(value=float(value) if evaluated else NOT_EVALUATED, bound=float(bound),
                                unit=unit, satisfied=(not evaluated) or limits.margin(value, bound) <= 0,
                                active=evaluated and limits.active(value, bound))
    packages = {p: metadata.version(p) for p in ("cma", "numpy", "scipy", "control")
                if _installed(p)}
    provenance = {
        "seed": seed, "budget": budget, "population": population,
        "generations": outcome.generations, "evaluated": outcome.evaluated,
        "optimizer": "cma (CMA-ES)", "optimizer_version": packages.get("cma", "unknown"),
        "git_commit": outcome.source.get("git_commit", "unknown"), "date": _date(),
        "tuning_md": outcome.source.get("sha256", "unknown"),
        "tuning_md_commit": outcome.source.get("commit", "unknown"),
        "contouring_fmus": metadata.version("contouring-fmus") if _installed("contouring-fmus")
        else "unknown",
        "packages": packages,
        "search": "IPOP CMA-ES from the start points (docs/tuning.md Changes 7)",
        "box": {c.gain: [c.log_low, c.log_high] for c in problem.box.coordinates},
        "ties": dict(problem.ties),
        "starts": {label: (e.objective if e.feasible else math.inf)
                   for label, e in outcome.starts},
        "runs": [f"population {r.population} from {r.start}: {r.generations} generations, "
                 f"{r.evaluated} candidates, best {r.best:.6g}; stopped: {r.stopped}"
                 for r in outcome.runs],
        **dict(extra or {}),
    }
    return GainsFile(
        tune=Tune(status=status, block=problem.block or NO_BLOCK, objective=OBJECTIVE,
                  objective_value=best.objective),
        gains=best.gains, constraints=cons, training=best.training,
        unused_states=best.unused_states, provenance=provenance)


def _installed(name: str) -> bool:
    try:
        metadata.version(name)
        return True
    except metadata.PackageNotFoundError:
        return False


__all__ = ["Evaluation", "Outcome", "Problem", "RoleError", "TuneError", "optimize",
           "result_file", "tuned_names"]
