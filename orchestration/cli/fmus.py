"""``contouring fmus``: build, validate and describe the FMI 2.0 and 3.0 co-simulation FMUs."""

from __future__ import annotations

import time
from pathlib import Path

import click

from components.table import TableFormatError
from fmus import DEFAULT_OUTS, FMI_VERSIONS, FMU_NAMES
from fmus.archive import FMUFileError, check_archive, missing_fmus
from fmus.portdoc import port_tables, replace_section
from orchestration.cli.common import user_error
from trajectory.errors import TableError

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
@click.option("--overwrite", is_flag=True,
              help="Replace FMUs in OUT that differ from this build (default: refuse).")
@fmi_version_option
def build(out_dir: Path | None, reference: Path | None, overwrite: bool, fmi_version: int) -> None:
    """Build the FMUs, one per catalogue block (FMI 2.0 or 3.0 co-simulation), into OUT
    (never replacing a different FMU without --overwrite)."""
    from fmus.build import BuildError, build_fmus
    from orchestration.run import build_paper_fmus
    from trajectory.table import ReferenceTable

    start = time.perf_counter()
    out_dir = DEFAULT_OUTS[fmi_version] if out_dir is None else out_dir
    try:
        if reference is not None:  # the table's own checks, sidecar included, first
            ReferenceTable.read_csv(reference)
            built = build_fmus(out_dir, reference, overwrite=overwrite, fmi_version=fmi_version)
        else:
            built = build_paper_fmus(out_dir, overwrite=overwrite, fmi_version=fmi_version)
    except (TableError, TableFormatError, BuildError) as exc:
        raise user_error(exc) from exc
    except OSError as exc:  # name the folder asked for, not a temporary file in it
        raise user_error(exc, writing=f"the FMUs into {out_dir}") from exc
    for name, path in built.items():
        click.echo(f"{name:20s} {path}  ({path.stat().st_size / 1024:.0f} kB)")
    click.echo(f"built {len(built)} FMUs (FMI {fmi_version}.0) in {time.perf_counter() - start:.2f} s")


@fmus.command("validate")
@click.argument("fmu_dir", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUTS[2])
def validate(fmu_dir: Path) -> None:
    """Validate every .fmu in FMU_DIR (FMI 2.0 or 3.0: archive CRC, then fmpy) and that the
    set of four is there; exit 1 on any problem."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    if not fmu_dir.is_dir():
        raise click.ClickException(f"FMU folder {fmu_dir} does not exist; build the FMUs with "
                                   f"`contouring fmus build`")
    paths = sorted(fmu_dir.glob("*.fmu"))
    missing = missing_fmus(fmu_dir)
    if not paths:
        raise click.ClickException(f"no .fmu files in {fmu_dir}")
    bad = 0
    for path in paths:
        try:
            check_archive(path)
            problems = validate_fmu(str(path))
        except FMUFileError as exc:
            problems = [str(exc)]
        except Exception as exc:  # fmpy raises bare Exceptions on what it cannot parse
            problems = [f"fmpy cannot validate it: {exc}"]
        if problems:
            bad += 1
            click.echo(f"FAIL {path.name}")
            for problem in problems:
                click.echo(f"  - {problem}")
        else:
            click.echo(f"ok   {path.name} (FMI {read_model_description(str(path)).fmiVersion})")
    for name in missing:
        click.echo(f"MISSING {name}")
    total = len(paths) + len(missing)
    verdict = (f"{len(paths) - bad} of {total} FMUs valid"
               + (f" ({len(missing)} of the set of {len(FMU_NAMES)} missing)" if missing else ""))
    if bad or missing:
        raise click.ClickException(verdict)
    click.echo(verdict)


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
