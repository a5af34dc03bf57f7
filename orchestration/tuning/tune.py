"""``contouring tune``: one block's gains by CMA-ES under the constraints of ``docs/tuning.md``.

One generation is one call of the batch backend per training reference (every candidate
at once, :func:`orchestration.engines.batch.run_batch`) and one batch of linearizations
(every candidate x plant corner x path direction,
:func:`orchestration.tuning.linearize.linearize`).  The search is over
:math:`\\log_{10}(g / g_0) \\in [-2, 2]` per tuned gain (``docs/tuning.md``, the search box);
CMA-ES ranks the candidates: every feasible one before every infeasible one, the feasible
by the objective, the infeasible by their summed relative violation (so the search moves
toward and along the bounds).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import itertools
import math
import os
import subprocess
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import UnknownBlockError, spec
from components.common.errors import ContouringError
from components.parameters import describe
from components.roles import AXES, CONTOUR, CONTROLLER, PLANT, RoleError
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.results.metrics import ERROR_SIGNALS, STATS, metric_key
from orchestration.system import NO_BLOCK
from orchestration.tuning import constraints as limits
from orchestration.tuning.gains import NOT_EVALUATED, Constraint, GainsFile, Tune
from orchestration.tuning.linearize import linearize
from trajectory.table import ReferenceTable

#: The units of the parameters tuned in a contour block (``docs/tuning.md``): gains and
#: surface coefficients.
TUNED_UNITS = ("A/m", "A.s/m", "A/m.s", "1/s")
#: The acceleration controller's gains tuned with ``--contour none``.
BASELINE_GAINS = tuple(f"{CONTROLLER}.{g}.{a}" for a in AXES for g in ("Kp", "Kv"))
#: The search box: log10 of the gain over its default.
BOX = (-2.0, 2.0)
#: Candidates per generation (CMA-ES population), unless the budget is smaller.
POPULATION = 40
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


#: The centre of the search box of an integral gain whose default is 0 (``docs/tuning.md``,
#: Changes 3): this times the proportional gain of the same name [1/s].
INTEGRAL_CORNER = 70.0


def _defaults(block: str | None, names: Sequence[str]) -> np.ndarray:
    """The centre of each gain's box: its default; for an integral gain ``Ki...`` whose
    default is 0, :data:`INTEGRAL_CORNER` times the default of ``Kp...``."""
    from components.catalogue import default_parameters

    kinds = {CONTOUR: block, CONTROLLER: "AccelerationDOB"}
    out = []
    for n in names:
        component, flat = n.split(".", 1)
        own = default_parameters(kinds[component])
        value = float(own[flat])
        if value == 0.0:
            proportional = "Kp" + flat[2:] if flat.startswith("Ki") else None
            if proportional not in own or not float(own[proportional]) > 0:
                raise TuneError(f"--contour: {n} defaults to 0 and has no proportional gain to "
                                f"scale its search box from")
            value = INTEGRAL_CORNER * float(own[proportional])
        out.append(value)
    return np.array(out)


def is_linear(block: str | None, parameters: Mapping[str, Any]) -> bool:
    """The loop with ``block`` has a linearization on a straight line (``BlockSpec.linear``)."""
    if block is None:
        return True
    from components.parameters import with_values

    entry = spec(block)
    own = {k.split(".", 1)[1]: v for k, v in parameters.items() if k.startswith(CONTOUR + ".")}
    return entry.is_linear(with_values(entry.defaults(), own))


@dataclass
class Evaluation:
    """One candidate: its gains, objective, constraints (value, bound, unit) and metrics."""

    gains: dict[str, float]
    objective: float
    constraints: dict[str, tuple[float, float, str]]
    training: dict[str, dict[str, float]]
    unused_states: dict[str, float] = field(default_factory=dict)  # docs/tuning.md Changes 4

    @property
    def violation(self) -> float:
        """Sum of the relative violations (0: feasible)."""
        total = 0.0
        for value, bound, _ in self.constraints.values():
            if isinstance(value, float) and math.isnan(value):
                continue  # not evaluated (n/a)
            total += max(0.0, limits.margin(value, bound))
        return total if math.isfinite(self.objective) else math.inf

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0

    def rank_value(self) -> float:
        return self.objective if self.feasible else 1e9 * (1.0 + min(self.violation, 1e6))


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

    def __post_init__(self) -> None:
        self.names = tuned_names(self.block)
        self.defaults = _defaults(self.block, self.names)

    @property
    def blocks(self) -> dict[str, str]:
        return {CONTOUR: NO_BLOCK if self.block is None else self.block}

    def gains(self, x: np.ndarray) -> dict[str, float]:
        return {n: float(d * 10.0 ** xi) for n, d, xi in zip(self.names, self.defaults, x, strict=True)}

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
        runs = [BatchRun(contour=True, parameters={**base, **p}, blocks=blocks)
                for p in parameter_sets]
        pairs = [(name, table, run) for name, table in self.training for run in runs]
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
        """(c)'s reference: Table 1's loop (the sliding-mode controller) on the training runs."""
        outcomes = self.simulate([{}], {CONTOUR: TABLE1_BLOCK})
        self.noise_reference = _noise([o[0] for o in outcomes.values()], self.h)
        return self.noise_reference

    @property
    def h(self) -> float:
        return self.training[0][1].sample_time

    def evaluate(self, X: np.ndarray) -> list[Evaluation]:
        """The candidates ``X`` (rows: log10 gain over default), one generation."""
        return self.evaluate_gains([self.gains(x) for x in X])

    def evaluate_gains(self, gains: Sequence[Mapping[str, float]]) -> list[Evaluation]:
        """The candidates given by their gains (flat parameter keys), one generation.

        One batch holds the candidates' training runs and, for a candidate whose law has no
        linearization, its four corners of (a) (simulated); with a Dask client the
        linearization of the others runs on the cluster while this process runs the
        batch."""
        gains = [dict(g) for g in gains]
        linear = [is_linear(self.block, {**self.base, **g}) for g in gains]
        nonlinear = [j for j, ok in enumerate(linear) if not ok]
        corner_sets = [c for j in nonlinear for c in limits.corners({**self.base, **gains[j]})]
        linear_gains = [g for g, ok in zip(gains, linear, strict=True) if ok]
        series = (*CURRENT, *POSITION) if corner_sets else CURRENT
        # with a cluster, it linearizes while this process runs the batch (measured on the
        # 2-core machine: a batch step costs about the same for 40 runs as for 80, and a
        # batch ran 1.6x slower in a Dask worker than here, so splitting the batch gained
        # nothing; the linearization's larger arrays run there as here)
        on_cluster = self.client is not None and bool(linear_gains)
        future = self.client.submit(linearized_constraints, self.block, dict(self.base),
                                    linear_gains, pure=False) if on_cluster else None
        sims = self.simulate([*gains, *corner_sets], self.blocks, series=series, here=on_cluster)
        robust = self.client.gather(future) if on_cluster else self._linearized(linear_gains)
        evals = []
        for j, g in enumerate(gains):
            outs = [sims[name][j] for name, _ in self.training]
            complete = all(o.complete for o in outs)
            training = {name: _training_metrics(sims[name][j]) for name, _ in self.training}
            objective = float(np.mean([t[OBJECTIVE] for t in training.values()])) if complete \
                else math.inf
            sat = max((t.get("saturated_fraction", math.inf) for t in training.values()),
                      default=math.inf) if complete else math.inf
            noise = _noise(outs, self.h) if complete else math.inf
            evals.append(Evaluation(g, objective, {
                "saturated_fraction": (sat, limits.SATURATED_MAX, "1"),
                "current_noise": (noise, limits.NOISE_RATIO_MAX * self.noise_reference, "A"),
            }, training))
        for e, (constraints, unused) in zip([e for e, ok in zip(evals, linear, strict=True) if ok],
                                            robust, strict=True):
            e.constraints.update(constraints)
            e.unused_states = unused
        for i, j in enumerate(nonlinear):  # (a) by simulation: the corners' position error
            worst = 0.0
            for name, table in self.training:
                for o in sims[name][len(gains) + 4 * i:len(gains) + 4 * i + 4]:
                    worst = max(worst, _position_error(o, table) if o.complete else math.inf)
            evals[j].constraints["sensitivity_peak"] = (math.nan, limits.S_PEAK_MAX, "1")
            evals[j].constraints["corner_position_error"] = (worst, limits.POSITION_ERROR_MAX,
                                                             "m")
        return evals

    def _linearized(self, gains: Sequence[Mapping[str, float]]
                    ) -> list[tuple[dict[str, tuple[float, float, str]], dict[str, float]]]:
        """:func:`linearized_constraints` of this problem's block and base parameters."""
        return linearized_constraints(self.block, self.base, gains)


def linearized_constraints(block: str | None, base: Mapping[str, Any],
                           gains: Sequence[Mapping[str, float]]
                           ) -> list[tuple[dict[str, tuple[float, float, str]], dict[str, float]]]:
    """(a) from the linearization of each candidate (a loop that has one), and the states its
    loop does not use (``docs/tuning.md`` Changes 4) with their poles: every candidate at the
    nominal plant and the four corners, at each path direction (one for the per-axis loop),
    in one batch; the |S| peaks at the nominal plant at once."""
    blocks = {CONTOUR: NO_BLOCK if block is None else block}
    directions = (0.0,) if block is None else limits.DIRECTIONS
    configs = []
    for g in gains:
        p = {**base, **g}
        for plant in (p, *limits.corners(p)):
            configs += [(plant, theta) for theta in directions]
    loops = linearize(configs, blocks=blocks) if configs else []
    per = (1 + 4) * len(directions)
    radius = [max(L.spectral_radius for L in loops[i * per:(i + 1) * per])
              for i in range(len(gains))]
    # the |S| peak at the nominal plant, of a candidate stable there (all at once)
    nominal = [loops[i * per:i * per + len(directions)] for i in range(len(gains))]
    stable = [i for i in range(len(gains)) if all(L.spectral_radius < 1.0 for L in nominal[i])]
    peaks = iter(limits.sensitivity_peaks([L for i in stable for L in nominal[i]]))
    peak = [math.inf] * len(gains)
    for i in stable:
        peak[i] = max(next(peaks) for _ in directions)
    return [({"sensitivity_peak": (peak[i], limits.S_PEAK_MAX, "1"),
              "corner_spectral_radius": (radius[i], 1.0, "1")},
             limits.unused_states(loops[i * per:(i + 1) * per])) for i in range(len(gains))]


def _training_metrics(outcome: Any) -> dict[str, float]:
    keep = [metric_key(s, e) for e in ERROR_SIGNALS for s in STATS if s != "rms"]
    m = {k: float(outcome.metrics.get(k, math.nan)) for k in keep}
    m["saturated_fraction"] = float(outcome.metrics.get("saturated_fraction", math.nan))
    return m


def _noise(outcomes: Sequence[Any], h: float) -> float:
    return limits.current_noise([{a: o.series[c] for a, c in zip(AXES, CURRENT, strict=True)}
                            for o in outcomes], h)


def _position_error(outcome: Any, table: ReferenceTable) -> float:
    """Max over the run of |q_true - q_ref| [m] (row k of the series: after step k)."""
    n = len(outcome.series[POSITION[0]])
    ref = [table.data[f"q_ref.{a}"].to_numpy() for a in AXES]
    k = np.minimum(np.arange(1, n + 1), len(ref[0]) - 1)
    return float(np.max(np.hypot(outcome.series[POSITION[0]] - ref[0][k],
                                 outcome.series[POSITION[1]] - ref[1][k]))) if n else math.inf


# --- the optimizer ----------------------------------------------------------------------

@dataclass
class Outcome:
    best: Evaluation | None
    evaluated: int
    generations: int
    interrupted: bool
    #: The sources the optimization started from (git commit, docs/tuning.md's version).
    source: dict[str, str] = field(default_factory=dict)


def optimize(problem: Problem, budget: int, seed: int, population: int = POPULATION,
             progress: Callable[[int, Evaluation | None], None] | None = None) -> Outcome:
    """CMA-ES (the ``cma`` package) over the log box, ``budget`` candidates in generations
    of ``population``; Ctrl-C (KeyboardInterrupt) stops it with the best so far."""
    import cma

    if budget <= 0:
        raise TuneError(f"--budget must be a positive number of candidates, got {budget}")
    pop = max(2, min(population, budget))
    generations = max(1, budget // pop)
    n = len(problem.names)
    es = cma.CMAEvolutionStrategy(np.zeros(n), 0.5, {
        "bounds": list(BOX), "popsize": pop, "seed": seed + 1, "verbose": -9,
        "maxiter": generations, "CMA_diagonal": False})
    best: Evaluation | None = None
    evaluated = done = 0
    interrupted = False
    source = {"git_commit": _git("rev-parse", "HEAD"), **_tuning_md()}
    try:
        for _ in range(generations):
            X = np.asarray(es.ask())
            evals = problem.evaluate(X)
            es.tell(list(X), [e.rank_value() for e in evals])
            evaluated += len(evals)
            done += 1
            for e in evals:
                if best is None or _better(e, best):
                    best = e
            if progress is not None:
                progress(done, best)
    except KeyboardInterrupt:
        interrupted = True
    return Outcome(best, evaluated, done, interrupted, source)


def _better(a: Evaluation, b: Evaluation) -> bool:
    if a.feasible != b.feasible:
        return a.feasible
    if a.feasible:
        return a.objective < b.objective
    return a.violation < b.violation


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
    status = "interrupted" if outcome.interrupted else ("complete" if best.feasible else "infeasible")
    cons = {}
    for name, (value, bound, unit) in best.constraints.items():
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
        "packages": packages, **dict(extra or {}),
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


__all__ = ["Evaluation", "Outcome", "Problem", "RoleError", "TuneError", "linearized_constraints", "optimize",
           "result_file", "tuned_names"]
