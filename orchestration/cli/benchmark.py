"""``contouring benchmark``: the leaderboard of every contour block and the per-axis loop,
default and tuned gains, on the held-out test set (:mod:`orchestration.benchmark`)."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import click

from orchestration.cli.common import Refused, check_files

#: Exit status of a benchmark cut short (``leaderboard.partial.csv`` written).
INTERRUPTED_STATUS = 130
#: Exit status of a benchmark whose rows include an error (a run that failed).
FAILED_STATUS = 1
#: --quick: two contours, one feed, the nominal plant, the paper's shapes.
QUICK = {"shapes": ("circle", "rounded-square"), "feeds": (30.0,), "variants": ("nominal",)}


def _sigterm(signum, frame):  # pragma: no cover - exercised through KeyboardInterrupt
    raise KeyboardInterrupt


@click.command("benchmark")
@click.option("--quick", is_flag=True,
              help="A reduced set: the circle and the rounded square at 30 mm/s, the paper's "
                   "shapes, the nominal plant (under 2 minutes).")
@click.option("--gains-dir", type=click.Path(path_type=Path),
              default=Path(__file__).resolve().parents[1] / "data" / "gains",
              show_default="the shipped gains, orchestration/data/gains",
              help="The tuned gains TOMLs (contouring tune --out), one per block; a block "
                   "without one is listed as not tuned.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="The directory of leaderboard.csv, its units sidecar, report.md and img/.")
@click.option("--shapes", default=None, metavar="LIST",
              help="Comma-separated standard contours [default: all of contouring shapes].")
@click.option("--feeds-mm-s", default=None, metavar="LIST",
              help="Comma-separated feeds [mm/s] [default: 5,15,30].")
@click.option("--size-mm", type=float, default=10.0, show_default=True,
              help="Largest extent of the standard contours [mm] (the travel is +-12.5 mm).")
@click.option("--no-paper", is_flag=True, help="Leave the paper's two shapes out.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def benchmark_command(quick: bool, gains_dir: Path, out: Path, shapes: str | None,
                      feeds_mm_s: str | None, size_mm: float, no_paper: bool,
                      quiet: bool) -> None:
    """Benchmark every contour block and the per-axis loop, default and tuned gains, on the held-out test set; write leaderboard.csv and a report to --out."""  # noqa: E501 (one line: --help's listing is this line)
    from orchestration import benchmark as bm
    from orchestration.experiments import READINGS
    from trajectory.standard import SHAPES

    blocks = bm.benchmarked_blocks()
    check_files({"--gains-dir": sorted(gains_dir.glob("*.toml")) if gains_dir.is_dir() else []},
                {"--out": [out / n for n in ("leaderboard.csv", "leaderboard.partial.csv",
                                             "leaderboard.units.csv", "report.md")]},
                {"--out": out})  # before any work (docs/reliability.md)
    default_dir = click.get_current_context().get_parameter_source("gains_dir") \
        == click.core.ParameterSource.DEFAULT
    try:
        if default_dir and not gains_dir.exists():
            click.echo(f"note: no {gains_dir}/: every block is benchmarked as not tuned", err=True)
            tuned = {}
        else:
            tuned = bm.read_gains_dir(gains_dir, blocks)
    except bm.BenchmarkError as exc:
        raise Refused(str(exc)) from None
    shape_list = tuple(s.strip() for s in shapes.split(",")) if shapes else \
        (QUICK["shapes"] if quick else tuple(SHAPES))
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
    variants = QUICK["variants"] if quick else bm.PLANT_VARIANTS
    reading = READINGS["literal"]  # the training's (contouring tune --reading default)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Refused(f"--out {out}: cannot create it ({exc.strerror})") from None
    if not 0 < size_mm <= 25.0:
        raise Refused(f"--size-mm: a size in (0, 25] mm expected (the travel), got {size_mm}")
    cases = bm.standard_cases(shape_list, feeds, size_mm) + ([] if no_paper else bm.paper_cases())
    todo = bm.entries(tuned, blocks)
    from tqdm import tqdm

    groups = bm.feed_groups(cases)
    base = reading.run_parameters()
    costs = {(e.controller, e.gains): bm.step_cost(e, base, cases) for e in todo}
    total = sum(max(len(c.table) for c in g) for g in groups)
    bar = tqdm(total=total, unit="step", unit_scale=True, disable=quiet, file=sys.stderr)
    rows: list[dict] = []
    interrupted = False
    previous = signal.signal(signal.SIGTERM, _sigterm)
    t0 = time.perf_counter()
    try:
        for g in groups:
            bar.set_postfix_str(f"{len(g)} references x {len(variants)} plants x "
                                f"{sum(e.parameters is not None for e in todo)} controllers")
            done = [0]

            def progress(k, done=done):
                bar.update(k - done[0])
                done[0] = k

            rows += bm.evaluate(todo, g, base, reading.v_ahead, reading.a_ahead, variants,
                                progress, costs)
            bar.update(max(len(c.table) for c in g) - done[0])
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
    wall = time.perf_counter() - t0
    df = bm.frame(rows)
    paths = bm.write(df, out, interrupted, tuned, wall, size_mm)
    errors = int(df["status"].str.startswith("error").sum())
    click.echo(f"{'interrupted: ' if interrupted else ''}{len(df)} rows in {wall:.1f} s "
               f"({errors} with errors); wrote {', '.join(str(p) for p in paths)}")
    if interrupted:
        sys.exit(INTERRUPTED_STATUS)
    if errors:
        sys.exit(FAILED_STATUS)
