"""``contouring benchmark``: the leaderboard of every contour block and the per-axis loop,
default and tuned gains, on the held-out test set (:mod:`orchestration.benchmark`).

The rows are written to ``leaderboard.partial.csv`` as each batch finishes; Ctrl-C or
SIGTERM leave that file (every finished row) and nothing under a final name, and end in
one line with exit 130 or 143 (the ``contouring`` group); a finished run writes the final
files and removes the partial ones.  Rows a run refused (a gains value the block refuses)
are counted in the summary line and make the exit status 1, as errors do.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from orchestration.cli.common import Refused, check_files

#: Exit status of a benchmark whose rows include an error or a refused run.
FAILED_STATUS = 1
#: --quick: two contours, one feed, the calibrated stage only, the paper's shapes.
QUICK = {"shapes": ("circle", "rounded-square"), "feeds": (30.0,)}
#: The default feeds [mm/s] as --help shows them (orchestration.benchmark.FEEDS_MM_S).
DEFAULT_FEEDS = "5,15,30"


def _command(quick, gains_dir, shapes, feeds, size_mm, no_paper, no_range, learn=(),
             learn_trials=20) -> str:
    """The command line that made the run, without --out and --quiet (for the report)."""
    words = ["contouring benchmark"]
    words += ["--quick"] if quick else []
    words += [f"--gains-dir {gains_dir}"] if gains_dir is not None else []
    words += [f"--shapes {shapes}"] if shapes else []
    words += [f"--feeds-mm-s {feeds}"] if feeds else []
    words += [f"--size-mm {size_mm:g}"] if size_mm != 10.0 else []
    words += ["--no-paper"] if no_paper else []
    words += ["--no-range"] if no_range and not quick else []
    words += [f"--learn {','.join(learn)}"] if learn else []
    words += [f"--learn-trials {learn_trials}"] if learn and learn_trials != 20 else []
    return " ".join(words)


def _learn_blocks(learn: str) -> tuple[str, ...]:
    """``--learn``'s blocks: a comma-separated list, ``all`` or ``none``."""
    from orchestration.benchmark.learning import LEARN_BLOCKS

    if learn == "none":
        return ()
    if learn == "all":
        return LEARN_BLOCKS
    names = tuple(n.strip() for n in learn.split(","))
    unknown = [n for n in names if n not in LEARN_BLOCKS]
    if unknown:
        raise Refused(f"--learn: unknown {', '.join(unknown)}; known: {', '.join(LEARN_BLOCKS)}, "
                      "all, none (RepetitiveControl learns over laps; the test set is one lap "
                      "each)")
    return names


@click.command("benchmark")
@click.option("--quick", is_flag=True,
              help="A reduced set: the circle and the rounded square at 30 mm/s and the paper's "
                   "shapes, on the calibrated stage only, no range rows (under 2 minutes).")
@click.option("--gains-dir", type=click.Path(path_type=Path), default=None,
              help="The tuned gains TOMLs (contouring tune --out), one per block; a block "
                   "without one is listed as not tuned; <Block>-tied.toml adds a special case "
                   "[default: the project's tuned gains, found from the package].")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="The directory of leaderboard.csv, its units sidecar, report.md and img/.")
@click.option("--shapes", default=None, metavar="LIST",
              help="Comma-separated standard contours (contouring shapes) [default: circle, "
                   "rounded-square, diamond, star, figure-eight, ellipse].")
@click.option("--feeds-mm-s", default=None, metavar="LIST",
              help=f"Comma-separated feeds [mm/s] [default: {DEFAULT_FEEDS}].")
@click.option("--size-mm", type=float, default=10.0, show_default=True,
              help="Largest extent of the standard contours [mm] (the travel is +-12.5 mm).")
@click.option("--no-paper", is_flag=True, help="Leave the paper's two shapes out.")
@click.option("--no-range", is_flag=True,
              help="Leave out the range rows (1-24 mm, 4-50 mm/s, thin and pointed features, "
                   "shapes through the image path; the calibrated stage).")
@click.option("--learn", default="none", show_default=True, metavar="LIST|all|none",
              help="Learning entries too: IterativeLearning, CrossCoupledILC (comma-separated) "
                   "over every tuned entry, on the standard contours at the fastest feed and the "
                   "paper's experiments (their corners: learned there, and the nominal signal "
                   "replayed); learning.csv and learning.md beside the leaderboard, which they "
                   "do not change.")
@click.option("--learn-trials", type=click.IntRange(1, 100), default=20, show_default=True,
              help="With --learn: learning trials per row (after 1, 5 and 20 reported).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def benchmark_command(quick: bool, gains_dir: Path | None, out: Path, shapes: str | None,
                      feeds_mm_s: str | None, size_mm: float, no_paper: bool, no_range: bool,
                      learn: str, learn_trials: int, quiet: bool) -> None:
    """Benchmark every contour block and the per-axis loop, default and tuned gains, on the held-out test set; write leaderboard.csv and a report to --out."""  # noqa: E501 (one line: --help's listing is this line)
    from orchestration import benchmark as bm
    from orchestration.experiments import READINGS
    from trajectory.standard import SHAPES

    blocks = bm.benchmarked_blocks()
    learn_blocks = _learn_blocks(learn)
    directory = bm.default_gains_dir() if gains_dir is None else gains_dir
    try:
        if gains_dir is None and not directory.is_dir():
            click.echo(f"note: no tuned gains at {directory}: every block is benchmarked as "
                       "not tuned", err=True)
            tuned, special = {}, {}
        else:
            tuned = bm.read_gains_dir(directory, blocks)
            special = bm.read_special(directory)
            if not tuned and not special:  # a mistyped folder would cost the whole run
                click.echo(f"note: no gains files (contouring tune --out) in --gains-dir "
                           f"{directory}: every block is benchmarked as not tuned", err=True)
    except bm.BenchmarkError as exc:
        raise Refused(str(exc).replace("gains directory", "--gains-dir", 1)) from None
    shape_list = tuple(s.strip() for s in shapes.split(",")) if shapes else \
        (QUICK["shapes"] if quick else bm.STANDARD_SHAPES)
    unknown = [s for s in shape_list if s.split(":", 1)[0] not in SHAPES]
    if unknown:
        raise Refused(f"--shapes: unknown {', '.join(unknown)}; known: {', '.join(SHAPES)}")
    try:
        feeds = tuple(float(f) for f in feeds_mm_s.split(",")) if feeds_mm_s else \
            (QUICK["feeds"] if quick else bm.FEEDS_MM_S)
    except ValueError:
        raise Refused(f"--feeds-mm-s: comma-separated numbers expected, got {feeds_mm_s!r}") \
            from None
    if not all(f > 0 for f in feeds):
        raise Refused(f"--feeds-mm-s: positive feeds expected, got {feeds_mm_s}")
    if not 0 < size_mm <= 25.0:
        raise Refused(f"--size-mm: a size in (0, 25] mm expected (the travel), got {size_mm}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Refused(f"--out {out}: cannot create it ({exc.strerror})") from None
    from orchestration.benchmark import learning as bl
    from orchestration.results import partial_path

    finals = [out / n for n in (bm.LEADERBOARD, bm.UNITS_FILE)]
    if learn_blocks:
        finals += [out / n for n in (bl.LEARNING, bl.LEARNING_UNITS)]
    check_files({"--gains-dir": sorted(directory.glob("*.toml")) if directory.is_dir() else []},
                {"--out": [*finals, *map(partial_path, finals), out / bm.REPORT,
                           *([out / bl.LEARNING_REPORT] if learn_blocks else []),
                           *(out / "img" / f for f in bm.FIGURES)]},
                {"--out": out})
    plants = (bm.CALIBRATED,) if quick else bm.PLANT_VARIANTS
    reading = READINGS["literal"]  # the training's (contouring tune --reading default)
    command = _command(quick, gains_dir, shapes, feeds_mm_s, size_mm, no_paper, no_range,
                       learn_blocks, learn_trials)
    todo = bm.entries(tuned, blocks, special)
    base = reading.run_parameters()
    t0 = time.perf_counter()
    rows: list[dict] = []
    try:
        cases = bm.standard_cases(shape_list, feeds, size_mm, plants) \
            + ([] if no_paper else bm.paper_cases(plants)) \
            + ([] if quick or no_range else bm.range_cases())
        _run(bm, todo, cases, base, reading, rows, out, quiet)
        costs = {(e.controller, e.gains): bm.step_cost(e, base, cases) for e in todo}
        df = bm.with_costs(bm.frame(rows), costs)
        peaks = bm.corner_peaks(todo, base)
        wall = time.perf_counter() - t0
        paths = bm.write(df, out, {**tuned}, wall, bm.describe(cases), command, peaks)
    except KeyboardInterrupt:
        df = bm.frame(rows)
        paths = bm.write_rows(df, out, partial=True)
        click.echo(f"interrupted: {len(df)} finished rows in {time.perf_counter() - t0:.1f} s; "
                   f"wrote {', '.join(str(p) for p in paths)}", err=True)
        raise
    if learn_blocks:
        paths += _learning(bl, learn_blocks, todo,
                           shape_list, feeds, size_mm, plants, no_paper, quick, base, df, out,
                           command, learn_trials, quiet)
    errors = int(df["status"].astype(str).str.startswith("error").sum())
    refused = len(bm.refused_rows(df))
    click.echo(f"{len(df)} rows in {wall:.1f} s ({errors} with errors, {refused} refused); "
               f"wrote {', '.join(str(p) for p in paths)}")
    if refused:
        bad = bm.refused_rows(df).iloc[0]
        click.echo(f"refused: {bad['controller']} {bad['gains']} on {bad['contour']}: "
                   f"{bad['status'].removeprefix('refused: ')}", err=True)
    if errors or refused:
        sys.exit(FAILED_STATUS)


def _run(bm, todo, cases, base, reading, rows, out, quiet) -> None:
    """Every batch (cases of like length), shortest first; after each, the rows so far to
    ``leaderboard.partial.csv``."""
    from tqdm import tqdm

    groups = bm.length_groups(cases, sum(e.parameters is not None for e in todo))
    total = sum(max(len(c.table) for c in g) for g in groups)
    bar = tqdm(total=total, unit="step", unit_scale=True, disable=quiet, file=sys.stderr)
    try:
        for g in groups:
            runs = sum(len(c.plants) for c in g) * sum(e.parameters is not None for e in todo)
            bar.set_postfix_str(f"{len(g)} references, {runs} runs")
            done = [0]

            def progress(k, done=done):
                bar.update(k - done[0])
                done[0] = k

            rows += bm.evaluate(todo, g, base, reading.v_ahead, reading.a_ahead, progress)
            bar.update(max(len(c.table) for c in g) - done[0])
            bm.write_rows(bm.frame(rows), out, partial=True)
    finally:
        bar.close()


def _learning(bl, learn_blocks, todo, shape_list, feeds, size_mm, plants, no_paper, quick, base,
              leaderboard, out, command, trials, quiet) -> list[Path]:
    """The learning rows (:mod:`orchestration.benchmark.learning`) after the leaderboard,
    written to their own files; Ctrl-C keeps the finished rows as ``learning.partial.csv``."""
    from orchestration import benchmark as bm

    cases = bl.learning_cases(bm.standard_cases(shape_list, feeds, size_mm, plants),
                              [] if no_paper else bm.paper_cases(plants), corners=not quick)
    todo_l = bl.learning_entries(todo, learn_blocks)
    rows: list[dict] = []
    t0 = time.perf_counter()

    def progress(what: str) -> None:
        if not quiet:
            click.echo(f"learning: {what}", err=True)

    try:
        for le in todo_l:
            rows += bl.evaluate_learning([le], cases, base, trials, progress)
            bl.write_learning(bl.frame(rows, leaderboard), out, partial=True)
    except KeyboardInterrupt:
        paths = bl.write_learning(bl.frame(rows, leaderboard), out, partial=True)
        click.echo(f"interrupted: {len(rows)} finished learning rows; wrote "
                   f"{', '.join(str(p) for p in paths)}", err=True)
        raise
    df = bl.frame(rows, leaderboard)
    paths = bl.write_learning(df, out, partial=False, command=command,
                              wall_s=time.perf_counter() - t0)
    from orchestration.results import partial_path

    for name in (bl.LEARNING, bl.LEARNING_UNITS):
        partial_path(out / name).unlink(missing_ok=True)
    click.echo(f"{len(df)} learning rows in {time.perf_counter() - t0:.1f} s", err=True)
    return paths
