"""``contouring run`` and ``contouring paper``: closed-loop runs from the command line.

Thin layers over :func:`orchestration.run.run` and
:func:`orchestration.experiments.run_paper`; lengths in the printed tables are in um.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from components.reference import MAX_LOOK_AHEAD
from components.roles import CONTOUR
from orchestration.cli.common import USER_ERRORS as COMMON_ERRORS
from orchestration.cli.common import (
    check_files,
    gains_option,
    gains_parameters,
    gains_record,
    loop_choice,
    notes,
    parse_sets,
    played,
    plot_suffix,
    role_options,
    system_option,
    user_error,
)
from orchestration.cli.ssp import engine_option, open_input_option, run_from_ssp, ssp_option
from orchestration.engines.slaves import ParameterWarning, SlaveError
from orchestration.experiments import (
    CONTROLLERS,
    DEFAULT_READING,
    EXPERIMENTS,
    NOMINAL_PLANT,
    PLANTS,
    READINGS,
    REFUSED,
    run_paper,
)
from orchestration.system import EXECUTION_MODES, GAUSS_SEIDEL

if TYPE_CHECKING:
    import pandas as pd

# The run itself (orchestration.run, the master, the results) loads numpy and pandas: the
# commands import it when they run, so their --help starts without it.


def user_errors() -> tuple[type[Exception], ...]:
    """The user mistakes of a run; SlaveError: an FMU directory that is missing or holds
    the other FMI version's FMUs."""
    from orchestration.run import RunError

    return (RunError, SlaveError, *COMMON_ERRORS)


common_options = [
    system_option("--backend", type=click.Choice(["fmi", "direct"]), default="fmi", show_default=True,
                 help="FMUs through fmpy, or the components called directly."),
    system_option("--fmi-version", type=click.Choice(["2", "3"]), default="2", show_default=True,
                  help="With --backend fmi: the FMI 2.0 FMUs or the FMI 3.0 ones (through "
                       "fmpy.fmi3.FMU3Slave)."),
    click.option("--order", type=click.Choice(EXECUTION_MODES), default=GAUSS_SEIDEL,
                 show_default=True, help="Execution mode of the master."),
    gains_option,
    system_option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE",
                 help="Parameter value, e.g. Plant.M.x=0.35 (repeatable)."),
    system_option("--fmu-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
                  help="Directory of your built FMUs, checked and never rebuilt [default: the FMU "
                       "cache, ~/.cache/contouring-fmus/fmus, built there if missing]."),
    click.option("--quiet", is_flag=True, help="No progress bar."),
    system_option("--plant", type=click.Choice(PLANTS), default="calibrated", show_default=True,
                 help="Plant friction: calibrated to the paper's Experiment 1 (the default "
                      "of the plant parameters), or the uncalibrated physical level."),
]


def saturation_warning(res, run_name: str = "") -> None:
    """One line on stderr when the amplifier sat at its current limit during the run."""
    fraction = res.metrics.get("saturated_fraction", 0.0)
    if fraction and fraction == fraction:
        where = f"{run_name}: " if run_name else ""
        click.echo(f"warning: {where}the current is at the amplifier limit (+/-i_max) in "
                   f"{fraction:.1%} of the steps", err=True)


def with_common(func):
    for option in reversed(common_options):
        func = option(func)
    return func


def fmu_backend_name(backend: str, fmi_version: str) -> str:
    """``--backend`` and ``--fmi-version`` as a backend of :func:`orchestration.run.run`."""
    from orchestration.run import FMI_BACKENDS

    if backend != "fmi":
        if fmi_version != "2":
            raise click.UsageError(f"--fmi-version {fmi_version} needs --backend fmi")
        return backend
    return {v: k for k, v in FMI_BACKENDS.items()}[int(fmi_version)]


@click.command("run")
@click.option("--reference", "reference", default=None,
              type=click.Path(dir_okay=False, path_type=Path),
              help="Reference table CSV (from `contouring trajectory`); not with --ssp.")
@ssp_option
@engine_option
@open_input_option
@system_option("--no-contour", is_flag=True,
               help="Acceleration controller only: the contour block stays in the loop with "
                    "its current off (its estimates recorded).")
@role_options
@with_common
@system_option("--v-ahead", type=click.FloatRange(0, MAX_LOOK_AHEAD), default=1, show_default=True,
              help="Velocity reference look-ahead [samples] (Section 3.3).")
@system_option("--a-ahead", type=click.FloatRange(0, MAX_LOOK_AHEAD), default=2, show_default=True,
              help="Acceleration reference look-ahead [samples] (Section 3.3).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the results: CSV (units in the header) and its JSON sidecar, or "
                   "one Parquet file when OUT ends in .parquet.")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              callback=plot_suffix, help="Write a plot of the path and the errors (PNG).")
@click.option("--corner-plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              callback=plot_suffix, help="Write a plot of |e_contour| coloured along the path, "
              "the corners and axis reversals marked (PNG).")
@click.pass_context
def run_command(ctx, reference, ssp, engine, open_inputs, no_contour, picked, backend,
                fmi_version, order, gains, sets, fmu_dir, quiet, plant, v_ahead, a_ahead,
                out, plot, corner_plot):
    """One closed-loop run of the paper loop against a reference table (Fig. 4), or of an SSP."""
    from orchestration.engines.interrupts import exit_status, is_interruption
    from orchestration.results import output_path, partial_path, result_files
    from orchestration.results.metrics import ERROR_SIGNALS, STATS, metric_key
    from orchestration.run import RebuildWarning, run
    from trajectory.table import sidecar_path

    if (reference is None) == (ssp is None):
        raise click.UsageError("give exactly one of --reference and --ssp")
    check_files({"--reference": reference and [reference, sidecar_path(reference)], "--ssp": ssp,
                 "--fmu-dir": fmu_dir and sorted(fmu_dir.glob("*.fmu")), "--gains": gains},
                {"--out": result_files(out), "--plot": plot and [plot, partial_path(plot)],
                 "--corner-plot": corner_plot and [corner_plot, partial_path(corner_plot)]})
    if ssp is not None:
        res = run_from_ssp(ctx, ssp, engine, order, open_inputs)
        backend, order = res.attrs["backend"], res.attrs["execution_mode"]
    elif engine != "master" or open_inputs:
        raise click.UsageError(f"{'--open-input' if open_inputs else f'--engine {engine}'} is for an "
                               f"SSP: give --ssp")
    else:
        backend = fmu_backend_name(backend, fmi_version)
        loop = loop_choice(picked, no_contour)
        try:
            base = NOMINAL_PLANT if plant == "nominal" else {}
            table = played(picked, reference, v_ahead, a_ahead)
            with notes(ParameterWarning, RebuildWarning):
                res = run(reference, **loop, backend=backend,
                          order=order,
                          parameters={**base, **table,
                                      **gains_parameters(gains, picked.get(CONTOUR)),
                                      **parse_sets(sets)}, v_ahead=v_ahead,
                          a_ahead=a_ahead, fmu_dir=fmu_dir, progress=not quiet)
        except user_errors() as exc:
            raise user_error(exc) from exc
        res.attrs.update(gains_record(gains))
    # a file under the name asked for is a complete run; an incomplete one is <name>.partial.*
    written = []
    for asked, write in ((out, res.write), (plot, lambda p: res.plot(p, label=(
            "with contour controller" if not no_contour else "acceleration only"))),
            (corner_plot, lambda p: _corner_plot(res.df, p))):
        if asked is None:
            continue
        path = output_path(asked, res.complete)
        try:
            write(path)
        except OSError as exc:
            raise user_error(exc, writing=path) from exc
        written.append(path)
    if res.complete and out is not None:
        click.echo(f"results: {out}" + ("" if out.suffix.lower() == ".parquet"
                                         else f" (+ {out.name}.json)"))
    if res.complete and plot is not None:
        click.echo(f"plot: {plot}")
    if res.complete and corner_plot is not None:
        click.echo(f"corner plot: {corner_plot}")
    m = res.metrics
    wall, sim = res.attrs["wall_time_s"], res.attrs["simulated_time_s"]
    click.echo(f"{len(res.df)} steps, {sim:.4f} s simulated in {wall:.3f} s wall "
               f"(real-time factor {sim / wall if wall else float('inf'):.1f}), "
               f"backend {backend}, {order}")
    if len(res.df):
        for sig in ERROR_SIGNALS:
            mean, rms, peak = (m[metric_key(stat, sig)] for stat in STATS)
            click.echo(f"  {sig:9s} mean abs {mean:8.4f} um   rms {rms:8.4f} um   "
                       f"max abs {peak:8.4f} um")
        if all(c in res.df for c in ("q_ref.x", "v_ref.x", "e_contour")):
            from orchestration.results.corners import worst_lines

            for line in worst_lines(res.df):
                click.echo(line)
    saturation_warning(res)
    if not res.complete:
        where = (f", partial results in {', '.join(str(p) for p in written)}" if written
                 else "")
        click.echo(f"Error: incomplete at t = {sim:.6f} s{where}\n  {res.error}", err=True)
        sys.exit(exit_status(res.error) if is_interruption(res.error) else 1)


def _corner_plot(df, path: Path) -> None:
    from orchestration.results.corners import plot_corners

    plot_corners(df, path)


def format_summary(summary: pd.DataFrame) -> str:
    """The paper's table with this project's numbers beside it (um)."""
    lines = [
        f"{'experiment':10s} {'controller':22s} {'contour block':26s} {'mean|e_n| um':>13s} {'paper':>7s}"
        f" {'mean|e_t| um':>13s} {'paper':>7s} {'mean|e_c| um':>13s} {'max|e_c| um':>12s}"
        f" {'saturated':>9s}  status",
    ]
    for _, r in summary.iterrows():
        lines.append(
            f"{r.experiment:10s} {r.controller:22s} {r.contour_block:26s} {r.mean_abs_e_n_um:13.3f} "
            f"{r.paper_mean_abs_e_n_um:7.3f} {r.mean_abs_e_t_um:13.3f} "
            f"{r.paper_mean_abs_e_t_um:7.3f} {r.mean_abs_e_contour_um:13.3f} "
            f"{r.max_abs_e_contour_um:12.3f} {r.saturated_fraction:9.1%}"
            f"  {r.status if r.status == 'ok' else r.status.upper()}"
        )
    return "\n".join(lines)


def _list_readings(ctx, _param, value):
    if not value or ctx.resilient_parsing:
        return
    for r in READINGS.values():
        click.echo(f"{r.name}  {r.description}" + ("  [default]" if r.name == DEFAULT_READING
                                                    else ""))
    ctx.exit()


@click.command("paper")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results") / "paper", show_default=True,
              help="Directory for the runs, plots and summary.csv.")
@click.option("--reading", "reading_name", type=click.Choice(list(READINGS)),
              default=DEFAULT_READING, show_default=True,
              help="Reading of what the paper leaves open (each with its own calibration); "
                   "see --list-readings.")
@click.option("--list-readings", is_flag=True, expose_value=False, is_eager=True,
              callback=_list_readings, help="List the readings (name, description) and exit.")
@role_options
@with_common
def paper_command(out_dir, reading_name, picked, backend, fmi_version, order, gains, sets,
                  fmu_dir, quiet, plant):
    """The paper's experiments (Section 5), with and without the contour controller."""
    from orchestration.engines.interrupts import exit_status
    from orchestration.run import RebuildWarning

    backend = fmu_backend_name(backend, fmi_version)
    check_files({"--gains": gains}, {}, {"--out": out_dir})
    n_runs = len(EXPERIMENTS) * len(CONTROLLERS)

    def report(exp, controller, res):
        if not quiet:
            rtf = res.attrs["simulated_time_s"] / max(res.attrs["wall_time_s"], 1e-9)
            click.echo(f"  {exp:9s} {controller:22s} {len(res.df):6d} steps, "
                       f"real-time factor {rtf:5.1f}" + ("" if res.complete else
                                                          f"  INCOMPLETE: {res.error}"))
        saturation_warning(res, f"{exp} {controller}")

    if not quiet:
        click.echo(f"running {n_runs} runs ({backend} backend, {order}, reading {reading_name}, "
                   f"{plant} plant) into {out_dir}/")
    try:
        with notes(ParameterWarning, RebuildWarning):
            summary = run_paper(out_dir, backend=backend, order=order, reading_name=reading_name,
                                plant=plant, parameters={
                                    **gains_parameters(gains, picked.get(CONTOUR),
                                                       baseline_too=True),
                                    **parse_sets(sets)}, fmu_dir=fmu_dir,
                                progress=not quiet, on_run=report, contour=picked.get(CONTOUR),
                                record=gains_record(gains), blocks=picked)
    except user_errors() as exc:
        raise user_error(exc) from exc
    click.echo("")
    click.echo("Mean absolute errors, this project beside the paper (Section 5):")
    click.echo(format_summary(summary))
    for _, r in summary[summary["status"] == REFUSED].iterrows():
        click.echo(f"note: {r.experiment} {r.controller}: refused before the run: {r.error}")
    bad = summary[~summary["complete"]]
    if bad.empty:
        click.echo(f"\nwritten: {summary.attrs['file']}, per-run CSV + JSON, circle.png, freeform.png")
        return
    for _, r in bad.iterrows():
        click.echo(f"{r.experiment} {r.controller}: incomplete: {r.error}", err=True)
    click.echo(f"Error: {len(bad)} of {len(summary)} runs incomplete"
               + (" (interrupted: the series stopped there)" if summary.attrs["interrupted"] else "")
               + f"; their metrics cover only the part they ran; written: {summary.attrs['file']} "
               f"and .partial files in {out_dir}/", err=True)
    sys.exit(exit_status(bad.iloc[-1].error) if summary.attrs["interrupted"] else 1)
