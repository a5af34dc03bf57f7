"""``contouring sweep``: a parameter sweep from a TOML file, on a Dask cluster.

A thin layer over :mod:`orchestration.sweep`: the file is read and every run checked
before a cluster starts; the table printed at the end is in mm/s, mm and um.

Exit status: 0 when every run is ok; 1 for a bad input or when some runs did not
complete (each is listed); 2 for a usage error; 130 when interrupted (Ctrl-C), with the
``--resume`` command that continues the sweep.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from orchestration.cli.common import USER_ERRORS as COMMON_ERRORS
from orchestration.cli.common import check_files, check_workers, notes, user_error
from orchestration.engines.slaves import SlaveError


def user_errors() -> tuple[type[Exception], ...]:
    """The user mistakes of a sweep (imported on first use: :mod:`orchestration.sweep`
    loads pydantic, numpy and pandas, which ``--help`` does without)."""
    from orchestration.run import RunError
    from orchestration.sweep import SweepError

    return (SweepError, RunError, SlaveError, *COMMON_ERRORS)

MAX_PRINTED_ROWS = 60


def _scheduler_address(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    """``--scheduler``: refuse an address Dask cannot parse before anything starts."""
    if value is None:
        return None
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(value)
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except ValueError as exc:
        raise click.BadParameter(f"{value!r} is not a Dask scheduler address such as "
                                 f"tcp://host:8786 ({exc})") from None
    return value


@click.command("sweep")
@click.argument("sweep_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for results.csv (one row per run, written as each finishes), "
                   "sweep.json, table.md and the plots.")
@click.option("--scheduler", default=None, metavar="ADDRESS", callback=_scheduler_address,
              help="Address of a running Dask scheduler (tcp://host:8786); "
                   "default: a LocalCluster on this machine.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of the LocalCluster [default: number of CPUs].")
@click.option("--resume", is_flag=True,
              help="Continue the sweep in --out: skip the runs already recorded.")
@click.option("--fmu-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Directory of your built FMUs: checked, never rebuilt or overwritten "
                   "[default: the FMU cache, ~/.cache/contouring-fmus/fmus, built there if missing "
                   "or stale].")
@click.option("--quiet", is_flag=True, help="No progress bar and no table.")
def sweep_command(sweep_file, out_dir, scheduler, workers, resume, fmu_dir, quiet):
    """Run the parameter sweep SWEEP_FILE (TOML) on Dask, one FMU co-simulation per run."""
    check_workers(scheduler, workers, "the sweep")
    from orchestration.engines.interrupts import exit_status
    from orchestration.engines.slaves import ParameterWarning
    from orchestration.run import RebuildWarning
    from orchestration.sweep import (
        RESULTS_FILE,
        load_sweep,
        read_rows,
        recorded_runs,
        report,
        results_path,
        run_sweep,
        sweep_inputs,
        sweep_outputs,
    )

    try:
        with notes(ParameterWarning, RebuildWarning):
            sweep = load_sweep(sweep_file)
        check_files({"SWEEP_FILE": sweep_file, "[[base]]": sweep_inputs(sweep)},
                    {"--out": sweep_outputs(sweep, out_dir)}, {"--out": out_dir})
        _, done = recorded_runs(sweep, out_dir, resume)
        todo = len(sweep.points) - len(done)
        if not quiet:
            where = f"scheduler {scheduler}" if scheduler else \
                f"a local cluster of {workers or 'one worker per CPU'} worker(s)"
            click.echo(f"sweep {sweep.name!r}: {len(sweep.points)} runs"
                       + (f", {len(sweep.points) - todo} done, {todo} to run" if resume else "")
                       + f" ({sweep.backend} backend) on {where}; results in {out_dir}/")
        try:
            with notes(ParameterWarning, RebuildWarning):
                df = run_sweep(sweep, out_dir, scheduler=scheduler, workers=workers, resume=resume,
                               fmu_dir=fmu_dir, progress=not quiet)
        except KeyboardInterrupt:
            rows = results_path(out_dir)
            recorded = len(read_rows(rows, sweep.columns))
            click.echo(f"\ninterrupted: {recorded} of {len(sweep.points)} runs recorded in "
                       f"{rows}; continue with: contouring sweep {sweep_file} "
                       f"--out {out_dir} --resume", err=True)
            sys.exit(exit_status())
        table, plots = report(sweep, df, out_dir)
    except user_errors() as exc:
        raise user_error(exc) from exc
    bad = df[df["status"] != "ok"]
    if not quiet:
        click.echo("")
        shown = table.head(MAX_PRINTED_ROWS).assign(  # incomplete rows marked, as paper marks them
            status=lambda t: t["status"].where(t["status"] == "ok", t["status"].str.upper()))
        click.echo(shown.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        if len(table) > len(shown):
            click.echo(f"... {len(table) - len(shown)} more rows in {out_dir / RESULTS_FILE}")
        click.echo(f"\nwritten: {out_dir / RESULTS_FILE}, table.md, sweep.json"
                   + "".join(f", {p.name}" for p in plots))
    for _, r in bad.iterrows():
        click.echo(f"run {r['index']} ({r['run_id']}) {r['status']}: {r['error']}", err=True)
    if len(bad):
        counts = ", ".join(f"{n} {status}" for status, n in bad["status"].value_counts().items())
        click.echo(f"{len(bad)} of {len(df)} runs did not complete ({counts}): marked in "
                   f"{RESULTS_FILE} (status), left out of table.md and the plots", err=True)
        sys.exit(1)
