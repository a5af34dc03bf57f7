"""``contouring fmus``: build, validate and describe the FMI 2.0 co-simulation FMUs."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from fmus.build import DEFAULT_OUT, build_fmus
from fmus.portdoc import port_tables, replace_section
from orchestration.run import build_paper_fmus


@click.group("fmus")
def fmus() -> None:
    """Build, validate and describe the FMUs (XYStage, AccelerationDOB, ...)."""


@fmus.command("build")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUT,
              show_default=True, help="Directory for the .fmu files.")
@click.option("--reference", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Reference table CSV for TrajectoryReference (default: the 150 um circle of "
                   "Experiment 1 at 15 mm/s).")
def build(out_dir: Path, reference: Path | None) -> None:
    """Build the four FMUs into OUT."""
    start = time.perf_counter()
    built = build_paper_fmus(out_dir) if reference is None else build_fmus(out_dir, reference)
    for name, path in built.items():
        click.echo(f"{name:20s} {path}  ({path.stat().st_size / 1024:.0f} kB)")
    click.echo(f"built {len(built)} FMUs in {time.perf_counter() - start:.2f} s")


@fmus.command("validate")
@click.argument("fmu_dir", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUT)
def validate(fmu_dir: Path) -> None:
    """Validate every .fmu in FMU_DIR with fmpy; exit 1 on any problem."""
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
            click.echo(f"ok   {path.name}")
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
