"""``contouring fmus container``: the whole loop as one co-simulation FMU (fmpy container)."""

from __future__ import annotations

from pathlib import Path

import click

from orchestration.cli.ssp import export_loop, loop_options
from orchestration.engines.container import export_container


@click.command("container")
@loop_options("The container FMU to write (.fmu).")
def container(reference: Path, out: Path, no_contour: bool, sets: tuple[str, ...]) -> None:
    """Pack the four FMUs and the connections of Fig. 4 into ONE co-simulation FMU.

    fmpy's container FMU: Jacobi steps of 1e-4 s; every output and parameter of the
    nested FMUs is exposed as <Component>.<name>.  Run it with `fmpy simulate`.
    """
    export_loop(export_container, "container FMU", reference, out, no_contour, sets)
