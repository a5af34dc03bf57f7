"""The ``contouring`` command line: a thin layer over the Python API.

Each sub-command lives in its own module of this package (``run``, ``trajectory``, ``fmus``,
``ssp``, ``container``, ``sweep``; ``common`` holds what they share) and is registered here,
so a newcomer finds the command next to nothing else.
"""

from __future__ import annotations

import click

from orchestration.cli.container import container
from orchestration.cli.fmus import fmus
from orchestration.cli.run import paper_command, run_command
from orchestration.cli.ssp import export_ssp_command
from orchestration.cli.sweep import sweep_command
from orchestration.cli.trajectory import trajectory


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="contouring-fmus")
def main() -> None:
    """Precise XY contouring control as FMI 2.0 and 3.0 co-simulation components."""


main.add_command(trajectory)
main.add_command(run_command)
main.add_command(paper_command)
main.add_command(fmus)
main.add_command(export_ssp_command)
fmus.add_command(container)
main.add_command(sweep_command)
