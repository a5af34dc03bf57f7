"""``contouring tune``: a contour block's gains (or the per-axis baseline's) under the
constraints of ``docs/tuning.md`` (:mod:`orchestration.tuning.tune`)."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import click

from components.catalogue import for_role
from components.roles import CONTOUR
from orchestration.atomic import partial_path
from orchestration.cli.common import (
    Refused,
    check_files,
    check_workers,
    notes,
    parse_sets,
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
    for item in (spec or ",".join(by_name)).split(","):
        item = item.strip()
        if item in by_name:
            out.append((item, by_name[item].reference()))
        elif item.endswith(CSV_SUFFIX) and Path(item).is_file():
            try:
                out.append((Path(item).stem, ReferenceTable.read_csv(item)))
            except (TrajectoryError, TableFormatError, OSError) as exc:
                raise Refused(f"--train {item}: {user_error(exc).message}") from None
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
    return kept


@click.command("tune")
@click.option("--contour", "contour", required=True,
              type=click.Choice([*for_role(CONTOUR), NO_BLOCK]),
              help="The contour block to tune, or 'none' for the acceleration controller's "
                   "Kp, Kv per axis.")
@click.option("--train", "train", default=None, metavar="SPEC",
              help="Training runs: comma-separated experiment names (circle, freeform) or "
                   "reference CSV files [default: the paper's two experiments].")
@click.option("--budget", type=int, default=2000, show_default=True,
              help="Candidates evaluated in all.")
@click.option("--population", type=int, default=40, show_default=True,
              help="Candidates per generation (one batch).")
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
def tune_command(contour: str, train: str | None, budget: int, population: int, seed: int,
                 reading: str, out: Path, scheduler: str | None, workers: int | None,
                 sets: tuple[str, ...], quiet: bool) -> None:
    """Tune the gains of a contour block (or Kp, Kv) under docs/tuning.md's constraints.

    Writes the gains, the constraints at them and the training metrics to --out (TOML);
    Ctrl-C (or SIGTERM) keeps the best so far in OUT's .partial.toml (exit 130, 143)."""
    from orchestration.experiments import READINGS
    from orchestration.tuning import gains as gains_file
    from orchestration.tuning.tune import Problem, TuneError

    check_files({"--train": _train_files(train)}, {"--out": [out, partial_name(out)]})
    if budget <= 0:
        raise Refused(f"--budget must be a positive number of candidates, got {budget}")
    check_workers(scheduler, workers, "the tune")
    if population < 2:
        raise Refused(f"--population must be at least 2, got {population}")
    if reading not in READINGS:
        raise Refused(f"--reading: unknown reading {reading!r}; known: {', '.join(READINGS)}")
    block = None if contour == gains_file.NO_BLOCK else contour
    try:
        problem = Problem(block, [], base=READINGS[reading].run_parameters(),
                          v_ahead=READINGS[reading].v_ahead, a_ahead=READINGS[reading].a_ahead)
    except TuneError as exc:
        raise Refused(str(exc)) from None
    problem.base = {**problem.base, **_fixed(problem, parse_sets(sets))}
    with notes():
        problem.training = _training(train, problem)
    steps = sum(len(table) for _, table in problem.training)
    if min(population, budget) * steps > MAX_BATCH_STEPS:
        raise Refused(f"--population {population}: a generation would step {min(population, budget)} "
                      f"candidates x {steps} training samples = {min(population, budget) * steps:.3g} "
                      f"candidate-steps at once, more than the {MAX_BATCH_STEPS:.3g} this machine's "
                      f"memory is sized for (80 B each): give a smaller --population or shorter "
                      f"--train references")
    with contextlib.ExitStack() as stack:
        if scheduler is not None or workers is not None:
            from orchestration.sweep import SweepError
            from orchestration.sweep.execution import dask_client

            try:
                problem.client = stack.enter_context(dask_client(scheduler, workers))
            except SweepError as exc:
                raise Refused(str(exc)) from None
        _tune(problem, budget, population, seed, reading, out, quiet)


def _fixed(problem, sets: dict[str, str]) -> dict:
    """``--set`` as typed values of the tuned loop (:meth:`orchestration.system.System.with_parameters`
    converts them, the blocks' own checks refuse a bad one, a far-fetched one is noted); a
    gain the tune searches is refused."""
    from components.parameters import ParameterError
    from orchestration.engines.slaves import check_parameters
    from orchestration.system import SystemDescriptionError, paper_system

    tuned = [k for k in sets if k in problem.names]
    if tuned:
        raise click.BadParameter(f"{', '.join(tuned)} {'is a gain' if len(tuned) == 1 else 'are gains'} "
                                 f"the tune searches; --set fixes the others", param_hint="--set")
    try:
        system = paper_system(True, blocks=problem.blocks).with_parameters(sets)
        with notes():
            check_parameters(system.components)
    except (SystemDescriptionError, ParameterError) as exc:
        raise click.BadParameter(str(exc), param_hint="--set") from None
    values = {c.name: c.parameters for c in system.components}
    return {k: values[k.split(".", 1)[0]][k.split(".", 1)[1]] for k in sets}


def _tune(problem, budget: int, population: int, seed: int, reading: str, out: Path,
          quiet: bool) -> None:
    from orchestration.tuning import gains as gains_file
    from orchestration.tuning.tune import optimize, result_file

    problem.measure_reference_noise()
    from tqdm import tqdm

    generations = max(1, budget // max(2, min(population, budget)))
    bar = tqdm(total=generations, unit="gen", disable=quiet, file=sys.stderr)

    def progress(done, best):
        bar.update(1)
        if best is not None:
            bar.set_postfix_str(f"best {best.objective:.4g} um"
                                f"{'' if best.feasible else ' (infeasible)'}")

    from orchestration.engines.interrupts import exit_status

    try:  # SIGTERM raises KeyboardInterrupt here too (the contouring command's handler)
        outcome = optimize(problem, budget, seed, population, progress)
    finally:
        bar.close()
    extra = {"reading": reading, "train": ",".join(n for n, _ in problem.training),
             "noise_reference_A": problem.noise_reference}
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
    for name, c in result.constraints.items():
        click.echo(f"  {name}: {c.value if isinstance(c.value, str) else f'{c.value:.4g}'} "
                   f"(bound {c.bound:.4g}{'' if c.unit in ('', '1') else ' ' + c.unit})"
                   f"{' active' if c.active else ''}"
                   f"{'' if c.satisfied else ' VIOLATED'}")
    for label, pole in result.unused_states.items():  # docs/tuning.md Changes 4
        click.echo(f"  unused state {label} (nothing reads it; left out of (a)): own pole "
                   f"{pole:.4g}" + (" OUTSIDE the unit circle: it would drift in a real "
                                    "controller's memory" if abs(pole) > 1 else ""))
    if outcome.interrupted:
        sys.exit(exit_status())
