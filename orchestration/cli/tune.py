"""``contouring tune``: a contour block's gains (or the per-axis baseline's) under the
constraints of ``docs/tuning.md`` (:mod:`orchestration.tuning.tune`)."""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path

import click

from components.catalogue import for_role
from components.common.atomic import partial_path
from components.roles import CONTOUR, PICKED, REFERENCE
from orchestration.cli.common import (
    Refused,
    check_files,
    check_workers,
    checked_sets,
    notes,
    parse_sets,
    role_options_for,
    user_error,
)
from orchestration.system import NO_BLOCK

#: What a training item of ``--train`` may be besides an experiment's name.
CSV_SUFFIX = ".csv"
#: The most candidate-steps of one generation's batch (``--population`` x the steps of
#: every training reference): measured 80 B a candidate-step (max RSS 314 MB at 40, 404 MB
#: at 160 candidates on the paper's two experiments, 9385 steps), so about 4 GB here.
MAX_BATCH_STEPS = 50_000_000


def partial_name(out: Path) -> Path:
    """Where an interrupted tune writes its best so far: ``g.toml`` -> ``g.partial.toml``."""
    return partial_path(out)


def _train_files(spec: str | None) -> list[Path]:
    """The reference CSVs ``--train`` names, each with its sidecar (the output check's
    inputs)."""
    from trajectory.table import sidecar_path

    files = [Path(i.strip()) for i in (spec or "").split(",") if i.strip().endswith(CSV_SUFFIX)]
    return [p for f in files for p in (f, sidecar_path(f))]


def _training(spec: str | None, problem) -> list:
    """The training runs of ``--train`` (experiment names or reference CSVs).

    Default: the paper's experiments whose path the block accepts (its catalogue entry's
    pre-run check, ``docs/tuning.md`` Changes 5: the circle-only PolarContour trains on the
    circle alone), with a note naming what was left out; a path given with ``--train`` that
    the block refuses is refused here, before any candidate runs."""
    from components.table import TableFormatError
    from orchestration.experiments import EXPERIMENTS, path_refusal
    from orchestration.system import build_system
    from trajectory.errors import TrajectoryError
    from trajectory.table import ReferenceTable

    by_name = {e.name: e for e in EXPERIMENTS}
    out = []
    sources: dict[str, str] = {}  # each run by its full path or experiment name (issue 30)
    for item in (spec or ",".join(by_name)).split(","):
        item = item.strip()
        if item in by_name:
            out.append((item, by_name[item].reference()))
            sources[item] = f"experiment {item} (orchestration.experiments.EXPERIMENTS)"
        elif item.endswith(CSV_SUFFIX) and Path(item).is_file():
            try:
                out.append((Path(item).stem, ReferenceTable.read_csv(item)))
            except (TrajectoryError, TableFormatError, OSError) as exc:
                raise Refused(f"--train {item}: {user_error(exc).message}") from None
            sources[Path(item).stem] = str(Path(item).resolve())
        else:
            raise Refused(f"--train: {item!r} is neither an experiment ({', '.join(by_name)}) "
                          f"nor a reference CSV file")
    kept = []
    for name, table in out:
        why = path_refusal(table, build_system(table, True, dict(problem.base),
                                               blocks=problem.blocks))
        if why is None:
            kept.append((name, table))
        elif spec is not None:
            raise Refused(f"--train: {problem.block} refuses the training run {name}: {why}")
        else:
            click.echo(f"note: {problem.block} refuses the training run {name} ({why}); it is "
                       f"tuned on the others (docs/tuning.md, Changes 5)", err=True)
    if not kept:
        raise Refused(f"--train: {problem.block} refuses every default training run: give "
                      f"references it accepts with --train")
    problem.train_sources = [sources[name] for name, _ in kept]
    return kept


@click.command("tune")
@click.option("--contour", "contour", required=True,
              type=click.Choice([*for_role(CONTOUR), NO_BLOCK]),
              help="The contour block to tune, or 'none' for the acceleration controller's "
                   "Kp, Kv per axis.")
@click.option("--train", "train", default=None, metavar="SPEC",
              help="Training runs: comma-separated experiment names (circle, freeform) or "
                   "reference CSV files [default: the paper's two experiments].")
@click.option("--budget", type=int, default=None,
              help="Candidates evaluated in all, the start points included [default: the "
                   "declared budget, 400 per free gain (docs/tuning.md Changes 7, 11)].")
@click.option("--population", type=int, default=80, show_default=True,
              help="Candidates per generation of the first CMA-ES run (IPOP doubles it at "
                   "each restart).")
@click.option("--tied", is_flag=True,
              help="SlidingModeContour with k1 = k2 and C11 = C22 (2 free gains: the "
                   "per-axis PD special case, docs/tuning.md Changes 6).")
@click.option("--start", "start_files", multiple=True, metavar="FILE",
              type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="A gains file of a law this one contains (its optimum mapped exactly "
                   "into this law's gains is a start point; repeatable).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--reading", default="literal", show_default=True,
              help="The reading of the paper's ambiguities (contouring paper --reading).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="The gains file (TOML) to write.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="A Dask scheduler (tcp://host:8786) that linearizes each generation while "
                   "this process runs its batch [default: this process].")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of a local Dask cluster that linearizes each "
                   "generation while this process runs its batch (--workers 1 uses the "
                   "second core) [default: both in this process, one after the other].")
@click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE",
              help="A parameter of every candidate's loop that is not tuned, e.g. "
                   "Contour.R=0.005 for PolarContour's circle (repeatable).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
# the other roles' options (--learn): the block in every candidate's loop, not tuned
@role_options_for(tuple(r for r in PICKED if r.name != CONTOUR))
def tune_command(contour: str, train: str | None, budget: int | None, population: int,
                 tied: bool, start_files: tuple[Path, ...], seed: int, reading: str, out: Path,
                 scheduler: str | None, workers: int | None, sets: tuple[str, ...],
                 quiet: bool, picked: dict[str, str]) -> None:
    """Tune the gains of a contour block (or Kp, Kv) under docs/tuning.md's constraints.

    Writes the gains, the constraints at them and the training metrics to --out (TOML);
    Ctrl-C (or SIGTERM) keeps the best so far in OUT's .partial.toml (exit 130, 143)."""
    from orchestration.experiments import READINGS
    from orchestration.tuning import gains as gains_file
    from orchestration.tuning.tune import Problem, TuneError

    check_files({"--train": _train_files(train), "--start": list(start_files)},
                {"--out": [out, partial_name(out)]})
    if budget is not None and budget <= 0:
        raise Refused(f"--budget must be a positive number of candidates, got {budget}")
    check_workers(scheduler, workers, "the tune")
    if population < 2:
        raise Refused(f"--population must be at least 2, got {population}")
    if reading not in READINGS:
        raise Refused(f"--reading: unknown reading {reading!r}; known: {', '.join(READINGS)}")
    from orchestration.tuning.reach import VARIANTS, ContainmentError, equivalent

    block = None if contour == gains_file.NO_BLOCK else contour
    if tied and block != VARIANTS["SlidingModeContour-tied"][0]:
        raise Refused(f"--tied: only for SlidingModeContour, got --contour {contour}")
    ties = VARIANTS["SlidingModeContour-tied"][1] if tied else {}
    learn = picked.get(REFERENCE, NO_BLOCK)
    try:
        problem = Problem(block, [], base=READINGS[reading].run_parameters(),
                          v_ahead=READINGS[reading].v_ahead, a_ahead=READINGS[reading].a_ahead,
                          ties=ties, learn=None if learn == NO_BLOCK else learn)
    except TuneError as exc:
        raise Refused(str(exc)) from None
    problem.base = {**problem.base, **_fixed(problem, parse_sets(sets))}
    starts = {}
    for path in start_files:  # the contained laws' optima (docs/tuning.md Changes 7)
        try:
            other = gains_file.read(path)
            source = None if other.tune.block == gains_file.NO_BLOCK else other.tune.block
            starts[f"{path.name} ({other.tune.block})"] = equivalent(
                source, other.gains, block, problem.base)
        except (gains_file.GainsError, ContainmentError) as exc:
            raise Refused(f"--start {path}: {exc}") from None
    with notes():
        problem.training = _training(train, problem)
    steps = sum(len(table) for _, table in problem.training)
    generation = population if budget is None else min(population, budget)
    if generation * steps > MAX_BATCH_STEPS:
        raise Refused(f"--population {population}: a generation would step {generation} "
                      f"candidates x {steps} training samples = {generation * steps:.3g} "
                      f"candidate-steps at once, more than the {MAX_BATCH_STEPS:.3g} this machine's "
                      f"memory is sized for (80 B each): give a smaller --population or shorter "
                      f"--train references")
    with contextlib.ExitStack() as stack:
        if problem.learn is not None:  # the learning block plays each training reference
            from orchestration.system import SystemDescriptionError

            try:
                problem.play()
            except SystemDescriptionError as exc:
                raise Refused(f"--learn {problem.learn}: {exc}") from None
        if scheduler is not None or workers is not None:
            from concurrent.futures import ThreadPoolExecutor

            from orchestration.sweep import SweepError
            from orchestration.sweep.execution import dask_client

            # the reference run here while the cluster starts (this thread waits on the
            # workers' start-up, a second); then the worker warms while the run finishes
            with ThreadPoolExecutor(1) as pool:
                reference = pool.submit(problem.measure_reference_noise)
                try:
                    problem.client = stack.enter_context(dask_client(scheduler, workers))
                except SweepError as exc:
                    raise Refused(str(exc)) from None
                problem.warm_cluster()
                reference.result()
        _tune(problem, budget, population, seed, reading, out, quiet, starts)


def _fixed(problem, sets: dict[str, str]) -> dict:
    """``--set`` as typed values of the tuned loop (:meth:`orchestration.system.System.with_parameters`
    converts them, the blocks' own checks refuse a bad one, a far-fetched one is noted); a
    gain the tune searches is refused."""
    tuned = [k for k in sets if k in problem.names]
    if tuned:
        raise click.BadParameter(f"{', '.join(tuned)} {'is a gain' if len(tuned) == 1 else 'are gains'} "
                                 f"the tune searches; --set fixes the others", param_hint="--set")
    system = checked_sets(sets, problem.blocks)
    values = {c.name: c.parameters for c in system.components}
    return {k: values[k.split(".", 1)[0]][k.split(".", 1)[1]] for k in sets}


def _tune(problem, budget: int | None, population: int, seed: int, reading: str, out: Path,
          quiet: bool, starts: dict | None = None) -> None:
    from orchestration.tuning import gains as gains_file
    from orchestration.tuning.search import declared_budget
    from orchestration.tuning.tune import optimize, result_file

    if math.isnan(problem.noise_reference):  # else measured while the cluster started
        problem.measure_reference_noise()
    from tqdm import tqdm

    budget = declared_budget(len(problem.names)) if budget is None else budget
    bar = tqdm(total=budget, unit="cand", disable=quiet, file=sys.stderr)

    def progress(done, best):
        bar.update(done - bar.n)
        if best is not None:
            bar.set_postfix_str(f"best {best.objective:.4g} um"
                                f"{'' if best.feasible else ' (infeasible)'}")

    from orchestration.engines.interrupts import exit_status

    try:  # SIGTERM raises KeyboardInterrupt here too (the contouring command's handler)
        outcome = optimize(problem, budget, seed, population, progress, starts)
    finally:
        bar.close()
    extra = {"reading": reading, "train": ",".join(n for n, _ in problem.training),
             "train_sources": list(problem.train_sources),
             "noise_reference_A": problem.noise_reference,
             **({} if problem.learn is None else {"learn": problem.learn})}
    if outcome.best is None:
        click.echo("interrupted before any candidate was evaluated: nothing written", err=True)
        sys.exit(exit_status())
    result = result_file(problem, outcome, seed, budget, population, extra)
    target = partial_name(out) if outcome.interrupted else out
    try:
        gains_file.write(result, target)
    except OSError as exc:
        raise Refused(f"cannot write {target}: {exc.strerror}") from None
    click.echo(f"{result.tune.status}: {result.tune.objective} = "
               f"{result.tune.objective_value:.4g} um after {outcome.evaluated} candidates; "
               f"wrote {target}")
    from orchestration.tuning.check import evaluation_table, format_table

    # the table of `contouring gains check` (one function serves both)
    click.echo(format_table(evaluation_table(outcome.best, problem.block)))
    for label, e in outcome.starts:  # docs/tuning.md Changes 8: never worse than these
        click.echo(f"  start point {label}: " + (f"{e.objective:.4g} um" if e.feasible
                                                 else "infeasible"))
    for label, pole in result.unused_states.items():  # docs/tuning.md Changes 4
        click.echo(f"  unused state {label} (nothing reads it; left out of (a)): own pole "
                   f"{pole:.4g}" + (" OUTSIDE the unit circle: it would drift in a real "
                                    "controller's memory" if abs(pole) > 1 else ""))
    if outcome.interrupted:
        sys.exit(exit_status())
