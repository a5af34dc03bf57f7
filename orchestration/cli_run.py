"""``contouring run`` and ``contouring paper``: closed-loop runs from the command line.

Thin layers over :func:`orchestration.run.run` and
:func:`orchestration.experiments.run_paper`; lengths in the printed tables are in um.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click
import pandas as pd

from orchestration.cli_common import USER_ERRORS as COMMON_ERRORS
from orchestration.cli_common import parse_sets
from orchestration.cli_ssp import engine_option, run_from_ssp, ssp_option
from orchestration.experiments import CONTROLLERS, EXPERIMENTS, run_paper
from orchestration.run import FMI_BACKENDS, RunError, run
from orchestration.slaves import SlaveError
from orchestration.system import EXECUTION_MODES

#: SlaveError: an FMU directory that is missing or holds the other FMI version's FMUs.
USER_ERRORS = (RunError, SlaveError, *COMMON_ERRORS)


common_options = [
    click.option("--backend", type=click.Choice(["fmi", "direct"]), default="fmi", show_default=True,
                 help="FMUs through fmpy, or the components called directly."),
    click.option("--fmi-version", type=click.Choice(["2", "3"]), default="2", show_default=True,
                 help="With --backend fmi: the FMI 2.0 FMUs (build/fmus) or the FMI 3.0 ones "
                      "(build/fmus3, through fmpy.fmi3.FMU3Slave)."),
    click.option("--order", type=click.Choice(EXECUTION_MODES), default="gauss-seidel",
                 show_default=True, help="Execution mode of the master."),
    click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE",
                 help="Parameter value, e.g. Plant.M.x=0.35 (repeatable)."),
    click.option("--fmu-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
                 help="Directory of the built FMUs [default: build/fmus, built if missing]."),
    click.option("--quiet", is_flag=True, help="No progress bar."),
]


def with_common(func):
    for option in reversed(common_options):
        func = option(func)
    return func


def fmu_backend_name(backend: str, fmi_version: str) -> str:
    """``--backend`` and ``--fmi-version`` as a backend of :func:`orchestration.run.run`."""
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
@click.option("--no-contour", is_flag=True, help="Acceleration controller only.")
@with_common
@click.option("--v-ahead", type=click.FloatRange(min=0), default=1, show_default=True,
              help="Velocity reference look-ahead [samples] (Section 3.3).")
@click.option("--a-ahead", type=click.FloatRange(min=0), default=2, show_default=True,
              help="Acceleration reference look-ahead [samples] (Section 3.3).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the results CSV (units in the header) and its JSON sidecar.")
@click.option("--plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write a plot of the path and the errors (PNG).")
@click.pass_context
def run_command(ctx, reference, ssp, engine, no_contour, backend, fmi_version, order, sets, fmu_dir,
                quiet, v_ahead, a_ahead, out, plot):
    """One closed-loop run of the paper loop against a reference table (Fig. 4), or of an SSP."""
    if (reference is None) == (ssp is None):
        raise click.UsageError("give exactly one of --reference and --ssp")
    if ssp is not None:
        res = run_from_ssp(ctx, ssp, engine, order)
        backend, order = res.attrs["backend"], res.attrs["execution_mode"]
    elif engine != "master":
        raise click.UsageError(f"--engine {engine} runs an SSP: give --ssp")
    else:
        backend = fmu_backend_name(backend, fmi_version)
        try:
            res = run(reference, contour=not no_contour, backend=backend, order=order,
                      parameters=parse_sets(sets), v_ahead=v_ahead, a_ahead=a_ahead,
                      fmu_dir=fmu_dir, progress=not quiet)
        except USER_ERRORS as exc:
            raise click.ClickException(str(exc)) from exc
    if out is not None:
        res.to_csv(out)
        click.echo(f"results: {out} (+ {out.name}.json)")
    if plot is not None:
        res.plot(plot, label="with contour controller" if not no_contour else "acceleration only")
        click.echo(f"plot: {plot}")
    m = res.metrics
    wall, sim = res.attrs["wall_time_s"], res.attrs["simulated_time_s"]
    click.echo(f"{len(res.df)} steps, {sim:.4f} s simulated in {wall:.3f} s wall "
               f"(real-time factor {sim / wall if wall else float('inf'):.1f}), "
               f"backend {backend}, {order}")
    for sig in ("e_n", "e_t", "e_contour"):
        click.echo(f"  {sig:9s} mean abs {m[f'mean_abs_{sig}_um']:8.4f} um   "
                   f"rms {m[f'rms_{sig}_um']:8.4f} um   max abs {m[f'max_abs_{sig}_um']:8.4f} um")
    if not res.complete:
        click.echo(f"run incomplete: {res.error}", err=True)
        sys.exit(1)


def format_summary(summary: pd.DataFrame) -> str:
    """The paper's table with this project's numbers beside it (um)."""
    lines = [
        f"{'experiment':10s} {'controller':22s} {'mean|e_n| um':>13s} {'paper':>7s}"
        f" {'mean|e_t| um':>13s} {'paper':>7s} {'mean|e_c| um':>13s} {'max|e_c| um':>12s}",
    ]
    for _, r in summary.iterrows():
        lines.append(
            f"{r.experiment:10s} {r.controller:22s} {r.mean_abs_e_n_um:13.3f} "
            f"{r.paper_mean_abs_e_n_um:7.3f} {r.mean_abs_e_t_um:13.3f} "
            f"{r.paper_mean_abs_e_t_um:7.3f} {r.mean_abs_e_contour_um:13.3f} "
            f"{r.max_abs_e_contour_um:12.3f}"
        )
    return "\n".join(lines)


@click.command("paper")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results") / "paper", show_default=True,
              help="Directory for the runs, plots and summary.csv.")
@click.option("--feedback", type=click.Choice(["parallel", "cascaded"]), default="parallel",
              show_default=True, help="Reading of Eq. 21 (each with its own calibration).")
@with_common
def paper_command(out_dir, feedback, backend, fmi_version, order, sets, fmu_dir, quiet):
    """The paper's experiments (Section 5), with and without the contour controller."""
    backend = fmu_backend_name(backend, fmi_version)
    n_runs = len(EXPERIMENTS) * len(CONTROLLERS)

    def report(exp, controller, res):
        if not quiet:
            rtf = res.attrs["simulated_time_s"] / max(res.attrs["wall_time_s"], 1e-9)
            click.echo(f"  {exp:9s} {controller:22s} {len(res.df):6d} steps, "
                       f"real-time factor {rtf:5.1f}" + ("" if res.complete else
                                                          f"  INCOMPLETE: {res.error}"))

    if not quiet:
        click.echo(f"running {n_runs} runs ({backend} backend, {order}, {feedback} Eq. 21) "
                   f"into {out_dir}/")
    try:
        summary = run_paper(out_dir, backend=backend, order=order, feedback=feedback,
                            parameters=parse_sets(sets), fmu_dir=fmu_dir, progress=not quiet,
                            on_run=report)
    except USER_ERRORS as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo("")
    click.echo("Mean absolute errors, this project beside the paper (Section 5):")
    click.echo(format_summary(summary))
    click.echo(f"\nwritten: {out_dir}/summary.csv, per-run CSV + JSON, circle.png, freeform.png")
    if not summary["complete"].all():
        sys.exit(1)
