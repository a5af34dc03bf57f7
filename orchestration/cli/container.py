"""``contouring fmus container``: the whole loop as one co-simulation FMU (fmpy container)."""

from __future__ import annotations

from pathlib import Path

import click

from orchestration.cli.fmus import fmi_version_option
from orchestration.cli.ssp import export_loop, loop_options


@click.command("container")
@loop_options("The container FMU to write (.fmu).")
@fmi_version_option
@click.option("--native", is_flag=True, help="Nest the native FMUs (C; no Python needed by the "
              "host) instead of the pythonfmu ones.")
def container(reference: Path, out: Path, no_contour: bool, picked: dict[str, str],
              gains: Path | None, sets: tuple[str, ...], fmi_version: int, native: bool) -> None:
    """Pack the FMUs and the connections of Fig. 4 into ONE co-simulation FMU.

    fmpy's container FMU: Jacobi steps of 1e-4 s; every output and parameter of the
    nested FMUs is exposed as <Component>.<name>.  Run it with `fmpy simulate`.
    --fmi-version 3: an FMI 3.0 container of the FMI 3.0 FMUs.
    """
    from orchestration.engines.container import export_container

    export_loop(export_container, f"container FMU (FMI {fmi_version}.0)", reference, out, no_contour,
                picked, gains, sets, fmi_version=fmi_version, native=native)
