"""``contouring export-ssp`` and the ``--ssp`` / ``--engine`` path of ``contouring run``.

Thin layers over :func:`orchestration.interop.ssp_write.export_ssp` and
:func:`orchestration.interop.ssp_run.run_ssp`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from components.roles import CONTOUR, REFERENCE, role
from orchestration.cli.common import (
    SYSTEM_OPTIONS,
    check_files,
    gains_option_for,
    gains_parameters,
    loop_choice,
    notes,
    parse_sets,
    role_options,
    user_error,
)
from orchestration.cli.common import USER_ERRORS as COMMON_ERRORS
from orchestration.system import ENGINES, JACOBI, NO_BLOCK, PAPER_BLOCKS, NotPeriodicError

if TYPE_CHECKING:
    from orchestration.results import Results


def user_errors() -> tuple[type[Exception], ...]:
    """The user mistakes of an export or an SSP run (imported when one is caught: the
    interop modules load numpy, pandas and fmpy, which ``--help`` does without)."""
    from orchestration.interop import InteropError

    return (InteropError, *COMMON_ERRORS, ValueError)


def loop_options(out_help: str):
    """The options that declare the exported loop: --reference, --out, --no-contour,
    the roles' options (--contour, --learn), --gains, --set."""
    options = [
        click.option("--reference", required=True, type=click.Path(dir_okay=False, path_type=Path),
                     help="Reference table CSV (from `contouring trajectory`); the "
                          "TrajectoryReference FMU carries it."),
        click.option("--out", required=True, type=click.Path(dir_okay=False, path_type=Path),
                     help=out_help),
        click.option("--no-contour", is_flag=True,
                     help="Contour controller disabled (kept in the loop with enabled = false)."),
        role_options,
        gains_option_for("its gains are the exported values of the contour role's block "
                         "(or of the acceleration controller's Kp, Kv for a none file), "
                         "before any --set; refused when made for another block than "
                         "--contour's."),
        click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE",
                     help="Parameter value, e.g. Plant.M.x=0.35 or Reference.v_ahead=0 (repeatable)."),
    ]

    def decorate(func):
        for option in reversed(options):
            func = option(func)
        return func

    return decorate


def export_loop(export, what: str, reference: Path, out: Path, no_contour: bool,
                picked: dict[str, str], gains: Path | None, sets: tuple[str, ...],
                **options) -> None:
    """Run ``export(reference, out, contour=..., blocks=..., parameters=..., **options)`` for
    the CLI and say what was written (``what``: "SSP", "container FMU"); the parameters are
    the ``--gains`` file's, then ``--set``; user errors in one line.

    The archive's Reference role plays the table its FMU carries: TrajectoryReference, or
    the block picked for the role (``--learn RepetitiveControl``, its lap period from the
    table's record)."""
    from orchestration.engines.slaves import ParameterWarning
    from orchestration.run import RebuildWarning
    from trajectory.table import sidecar_path

    check_files({"--reference": [reference, sidecar_path(reference)], "--gains": gains},
                {"--out": out})
    choice = loop_choice(picked, no_contour)
    try:
        with notes(ParameterWarning, RebuildWarning):
            parameters = {**gains_parameters(gains, picked.get(CONTOUR)), **parse_sets(sets)}
            path = export(reference, out, **choice, parameters=parameters, **options)
    except NotPeriodicError as exc:  # the block picked for the Reference role: as `run` says it
        raise click.UsageError(f"--{role(REFERENCE).pick.flag} {picked[REFERENCE]}: "
                               f"{exc}") from None
    except user_errors() as exc:
        raise user_error(exc) from exc
    blocks = choice["blocks"] or {}
    state = ("no contour controller" if blocks.get(CONTOUR) == NO_BLOCK else
             f"contour controller {blocks.get(CONTOUR, PAPER_BLOCKS[CONTOUR])} "
             f"{'off' if no_contour else 'on'}")
    click.echo(f"{what}: {path} ({path.stat().st_size / 1024:.0f} kB), {state}")


@click.command("export-ssp")
@loop_options("The SSP archive to write (.ssp).")
@click.option("--native", is_flag=True, help="Pack native FMUs (C, built with the system C "
              "compiler; no Python needed by the host) instead of the pythonfmu ones.")
def export_ssp_command(reference: Path, out: Path, no_contour: bool, picked: dict[str, str],
                       gains: Path | None, sets: tuple[str, ...], native: bool) -> None:
    """Write the paper loop as a self-contained SSP 1.0 archive (the loop of Fig. 4).

    The archive holds SystemStructure.ssd (validated against the SSP 1.0 schema) and the
    FMUs of the loop; libcosim, fmpy and the project's master (`contouring run --ssp`) run it.
    """
    from orchestration.interop.ssp_write import export_ssp

    export_loop(export_ssp, "SSP", reference, out, no_contour, picked, gains, sets,
                native=native)


def run_from_ssp(ctx: click.Context, ssp: Path, engine: str, order: str,
                 open_inputs: tuple[str, ...] = ()) -> Results:
    """``contouring run --ssp``: refuse the options an SSP declares itself, then run it."""
    given = [name for name in SYSTEM_OPTIONS
             if ctx.get_parameter_source(name) not in (None, click.core.ParameterSource.DEFAULT)]
    if given:
        opts = {p.name: p.opts[0] for p in ctx.command.params}
        flags = ", ".join(opts[n] for n in given)
        raise click.UsageError(f"{flags} cannot be combined with --ssp: the SSP declares the "
                               f"system and its parameters (export it again with them)")
    explicit = ctx.get_parameter_source("order") is not click.core.ParameterSource.DEFAULT
    if engine == "libcosim" and explicit and order != JACOBI:
        raise click.UsageError("--engine libcosim runs libcosim's fixed-step (Jacobi) algorithm; "
                               "--order gauss-seidel is available with --engine master only")
    from orchestration.interop.ssp_run import run_ssp

    try:
        return run_ssp(ssp, engine=engine, order=None if engine == "libcosim" else order,
                       open_inputs=open_inputs)
    except user_errors() as exc:
        raise user_error(exc) from exc


engine_option = click.option(
    "--engine", type=click.Choice(ENGINES), default="master", show_default=True,
    help="With --ssp: the project's master, or libcosim (pip install 'contouring-fmus[libcosim]').")
open_input_option = click.option(
    "--open-input", "open_inputs", multiple=True, metavar="COMPONENT.INPUT",
    help="With --ssp: leave this input unconnected on purpose (it holds 0); any other input "
         "the SSP leaves unconnected is refused (repeatable).")
ssp_option = click.option(
    "--ssp", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="Run this SSP archive (from `contouring export-ssp`) instead of --reference.")
