"""``contouring fmus``: build, validate and describe the FMI 2.0 and 3.0 co-simulation FMUs."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from fmus.build import DEFAULT_OUTS, FMI_VERSIONS, build_fmus
from fmus.portdoc import port_tables, replace_section
from orchestration.run import build_paper_fmus

#: ``--fmi-version 2|3`` (2 the default), as an int.
fmi_version_option = click.option(
    "--fmi-version", type=click.Choice([str(v) for v in FMI_VERSIONS]), default="2", show_default=True,
    callback=lambda ctx, param, value: int(value), help="FMI version of the FMUs.")


@click.group("fmus")
def fmus() -> None:
    """Build, validate and describe the FMUs (XYStage, AccelerationDOB, ...)."""


@fmus.command("build")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Directory for the .fmu files [default: build/fmus, FMI 3.0: build/fmus3].")
@click.option("--reference", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Reference table CSV for TrajectoryReference (default: the 150 um circle of "
                   "Experiment 1 at 15 mm/s).")
@fmi_version_option
def build(out_dir: Path | None, reference: Path | None, fmi_version: int) -> None:
    """Build the four FMUs (FMI 2.0 or 3.0 co-simulation) into OUT."""
    start = time.perf_counter()
    out_dir = DEFAULT_OUTS[fmi_version] if out_dir is None else out_dir
    built = (build_paper_fmus(out_dir, fmi_version=fmi_version) if reference is None
             else build_fmus(out_dir, reference, fmi_version=fmi_version))
    for name, path in built.items():
        click.echo(f"{name:20s} {path}  ({path.stat().st_size / 1024:.0f} kB)")
    click.echo(f"built {len(built)} FMUs (FMI {fmi_version}.0) in {time.perf_counter() - start:.2f} s")


@fmus.command("validate")
@click.argument("fmu_dir", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUTS[2])
def validate(fmu_dir: Path) -> None:
    """Validate every .fmu in FMU_DIR (FMI 2.0 or 3.0) with fmpy; exit 1 on any problem."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    paths = sorted(fmu_dir.glob("*.fmu"))
    if not paths:
        click.echo(f"no .fmu files in {fmu_dir}", err=True)
        sys.exit(1)
    bad = 0
    for path in paths:
        problems = validate_fmu(str(path))
        if problems:
            bad += 1
            click.echo(f"FAIL {path.name}")
            for problem in problems:
                click.echo(f"  - {problem}")
        else:
            click.echo(f"ok   {path.name} (FMI {read_model_description(str(path)).fmiVersion})")
    click.echo(f"{len(paths) - bad} of {len(paths)} FMUs valid")
    if bad:
        sys.exit(1)


@fmus.command("ports")
@click.option("--write", "document", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None, help="Rewrite the generated section of this Markdown file instead of printing.")
def ports(document: Path | None) -> None:
    """Print the port table of each FMU (Markdown, from the block catalogue)."""
    tables = port_tables()
    if document is None:
        click.echo(tables, nl=False)
        return
    document.write_text(replace_section(document.read_text(encoding="utf-8"), tables), encoding="utf-8")
    click.echo(f"updated the port tables in {document}")
