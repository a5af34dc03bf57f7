"""``contouring fmus``: build, validate and describe the FMI 2.0 and 3.0 co-simulation FMUs."""

from __future__ import annotations

import time
from pathlib import Path

import click

from components.catalogue import for_role
from components.roles import CONTOUR
from components.table import TableFormatError
from fmus import DEFAULT_OUTS, FMI_VERSIONS, FMU_NAMES, NATIVE_OUTS
from fmus.archive import FMUFileError, check_archive, missing_fmus
from fmus.portdoc import port_tables, replace_section
from orchestration.cli.common import check_files, gains_option_for, gains_parameters, notes, user_error
from orchestration.system import NO_BLOCK, SystemDescriptionError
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
              help="Directory for the .fmu files [default: the FMU cache, "
                   "~/.cache/contouring-fmus/fmus, FMI 3.0: fmus3; --native: native-fmus, "
                   "native-fmus3].")
@click.option("--native", is_flag=True,
              help="Native FMUs: the blocks' C laws behind a C FMI layer, built with the system C "
                   "compiler (sources/ included); they run in any FMI host, no Python needed.")
@click.option("--reference", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Reference table CSV for TrajectoryReference (default: the 150 um circle of "
                   "Experiment 1 at 15 mm/s).")
@click.option("--overwrite", is_flag=True,
              help="Replace FMUs in OUT that differ from this build (default: refuse).")
@fmi_version_option
@gains_option_for("its gains become the start values of the tuned block's FMU (a block = "
                  "\"none\" file: AccelerationDOB's Kp, Kv), the other FMUs unchanged; refused "
                  "when made for another block than --contour's. Needs --out (the FMU cache "
                  "holds the defaults).")
@click.option("--contour", "contour_block", type=click.Choice([*for_role(CONTOUR), NO_BLOCK]),
              default=None, help=f"The block of the contour role the --gains file must be for "
                                 f"(default: the paper's sliding-mode controller; {NO_BLOCK}: the "
                                 f"acceleration controller alone). Only with --gains.")
def build(out_dir: Path | None, native: bool, reference: Path | None, overwrite: bool,
          fmi_version: int, gains: Path | None, contour_block: str | None) -> None:
    """Build the FMUs, one per catalogue block (FMI 2.0 or 3.0 co-simulation), into OUT
    (never replacing a different FMU without --overwrite); with --gains, the tuned block's
    FMU starts at the tuned gains; with --native, native (C) FMUs of the same blocks."""
    from fmus.build import BuildError, build_fmus
    from orchestration.run import build_paper_fmus
    from trajectory.table import ReferenceTable, sidecar_path

    start = time.perf_counter()
    names = FMU_NAMES
    if native:
        from fmus.native.build import build_native_fmus as build_fmus
        from fmus.native.build import native_blocks

        names = native_blocks()
    defaults = NATIVE_OUTS if native else DEFAULT_OUTS
    if gains is None and contour_block is not None:
        raise click.UsageError("--contour names the block the --gains file is for: give --gains too")
    if gains is not None and out_dir is None:
        raise click.UsageError(f"--gains needs --out: the FMU cache ({defaults[fmi_version]}) "
                               f"holds the FMUs of the default values")
    out_dir = defaults[fmi_version] if out_dir is None else out_dir
    check_files({"--reference": reference and [reference, sidecar_path(reference)], "--gains": gains},
                {"--out": [out_dir / f"{name}.fmu" for name in names]}, {"--out": out_dir})
    tuned = _gains_start_values(gains, contour_block)
    try:
        if reference is not None:  # the table's own checks, sidecar included, first
            ReferenceTable.read_csv(reference)
            built = build_fmus(out_dir, reference, overwrite=overwrite, fmi_version=fmi_version,
                               **tuned)
        else:
            built = build_paper_fmus(out_dir, overwrite=overwrite, fmi_version=fmi_version,
                                     native=native, **tuned)
    except (TableError, TableFormatError, BuildError) as exc:
        raise user_error(exc) from exc
    except OSError as exc:  # name the folder asked for, not a temporary file in it
        raise user_error(exc, writing=f"the FMUs into {out_dir}") from exc
    for name, path in built.items():
        note = f"  start values from {gains}" if name in tuned.get("start_values", {}) else ""
        click.echo(f"{name:20s} {path}  ({path.stat().st_size / 1024:.0f} kB){note}")
    kind = "native " if native else ""
    click.echo(f"built {len(built)} {kind}FMUs (FMI {fmi_version}.0) in {time.perf_counter() - start:.2f} s")
    left = [n for n in FMU_NAMES if n not in names]
    if left:
        click.echo(f"no C law yet (fmus/native/core) for {', '.join(left)}: no native FMU of them")


def _gains_start_values(gains: Path | None, contour_block: str | None) -> dict:
    """``start_values`` and ``origin`` of :func:`fmus.build.build_fmus` for ``--gains``
    (none without it): the values :func:`~orchestration.cli.common.gains_parameters` gives
    ``run --gains``, refused alike for a file of another block than ``--contour``'s."""
    if gains is None:
        return {}
    from orchestration.engines.cache import start_values
    from orchestration.engines.slaves import ParameterWarning
    from orchestration.tuning.gains import origin

    with notes(ParameterWarning):
        parameters = gains_parameters(gains, contour_block, uses="the FMUs are built for")
    try:
        values = start_values(parameters, None if contour_block is None else {CONTOUR: contour_block})
    except SystemDescriptionError as exc:
        raise user_error(exc) from exc
    return {"start_values": values, "origin": origin(gains)}


@fmus.command("validate")
@click.argument("fmu_dir", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUTS[2])
def validate(fmu_dir: Path) -> None:
    """Validate every .fmu in FMU_DIR (FMI 2.0 or 3.0: archive CRC, fmpy, then its model
    description against its slave: start values, parameters, GUID) and that the set of four
    is there; exit 1 on any problem."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from orchestration.engines.fmu_check import fmu_problems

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
            if not problems:  # the description against the slave inside (start values, GUID)
                problems = fmu_problems(path)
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


@fmus.command("cross-check")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for the FMI Cross-Check layout (fmus/<version>/cs/<platform>/...).")
@fmi_version_option
def cross_check(out_dir: Path, fmi_version: int) -> None:
    """Write the native FMUs in the FMI Cross-Check layout: each FMU with its reference
    result (fmpy's run of it), options, inputs and README."""
    import tempfile

    from fmus.description import BuildError, _project_version
    from fmus.native.crosscheck import write_cross_check
    from orchestration.run import build_paper_fmus

    check_files({}, {}, {"--out": out_dir})
    try:
        with tempfile.TemporaryDirectory(prefix="contouring-cross-check-") as tmp:
            built = build_paper_fmus(Path(tmp), fmi_version=fmi_version, native=True)
            folders = write_cross_check(out_dir, built, fmi_version, _project_version())
    except BuildError as exc:
        raise user_error(exc) from exc
    except OSError as exc:
        raise user_error(exc, writing=f"the cross-check layout into {out_dir}") from exc
    for folder in folders:
        click.echo(str(folder))
    click.echo(f"wrote {len(folders)} native FMUs (FMI {fmi_version}.0) in the Cross-Check layout")
