"""``contouring gains``: gains files; ``gains check FILE`` judges one under the current rules
of ``docs/tuning.md`` (:func:`orchestration.tuning.check.check_gains`)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from orchestration.cli.common import Refused

#: Exit status of a check that finds a constraint violated.
INFEASIBLE_STATUS = 1


@click.group("gains")
def gains_group() -> None:
    """Gains files: check one (tuned or your own) under docs/tuning.md's rules."""


@gains_group.command("check")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--contour", "contour", default=None, metavar="NAME",
              help="The block the file must be for ('none': the per-axis loop) [default: "
                   "the file's].")
@click.option("--train", "train", default=None, metavar="SPEC",
              help="Training runs: comma-separated experiment names or reference CSV files "
                   "[default: the file's own, else the paper's experiments].")
def check_command(file: Path, contour: str | None, train: str | None) -> None:
    """Judge the gains FILE under docs/tuning.md's current rules: every constraint's value,
    bound and margin, |S| at the nominal plant and each corner, the objective on the
    training runs. Exit 0 when feasible, 1 when not (the violated constraints named), 2 for
    a file that cannot be read or is for another block than --contour."""
    from orchestration.tuning.check import check_gains, format_table
    from orchestration.tuning.gains import GainsError

    if not file.is_file():
        raise Refused(f"FILE: no gains file {file}")
    try:
        table = check_gains(file, contour=contour,
                            training=[t.strip() for t in train.split(",")] if train else None)
    except GainsError as exc:
        raise Refused(str(exc)) from None
    click.echo(f"{file}: block {table.attrs['block']}, training runs "
               f"{', '.join(table.attrs['training'])}")
    click.echo(format_table(table))
    if not table.attrs["feasible"]:
        sys.exit(INFEASIBLE_STATUS)
