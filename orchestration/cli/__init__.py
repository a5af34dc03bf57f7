"""The ``contouring`` command line: a thin layer over the Python API.

Each sub-command lives in its own module of this package (``run``, ``trajectory``, ``fmus``,
``ssp``, ``container``, ``sweep``, ``controllers``; ``common`` holds what they share), is
registered here by name, and is imported only when it runs (or its own ``--help`` is asked
for): ``contouring --help`` imports no sub-command, ``contouring trajectory --help`` only
the trajectory command, so neither waits for numpy, pandas, OpenCV or fmpy.
"""

from __future__ import annotations

import importlib

import click

#: ``name -> (module, attribute, one-line help)`` of each sub-command.  The one-line help
#: is what ``contouring --help`` lists without importing the module; a test checks it is
#: the command's own.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "benchmark": ("orchestration.cli.benchmark", "benchmark_command",
                  "Benchmark every contour block and the per-axis loop, default and tuned "
                  "gains, on the held-out test set; write leaderboard.csv and a report to "
                  "--out."),
    "circle-test": ("orchestration.cli.contours", "circle_test_command",
                    "The ISO 230-4 circular test: the exact circle cw and ccw; F, G (each) and "
                    "G(b)."),
    "controllers": ("orchestration.cli.controllers", "controllers_command",
                    "List the contour controllers (blocks with i_c.x, i_c.y out) and their "
                    "parameters."),
    "export-ssp": ("orchestration.cli.ssp", "export_ssp_command",
                   "Write the paper loop as a self-contained SSP 1.0 archive (the loop of "
                   "Fig. 4)."),
    "fmus": ("orchestration.cli.fmus", "fmus",
             "Build, validate and describe the FMUs (XYStage, AccelerationDOB, ...)."),
    "gains": ("orchestration.cli.gains", "gains_group",
              "Gains files: check one (tuned or your own) under docs/tuning.md's rules."),
    "paper": ("orchestration.cli.run", "paper_command",
              "The paper's experiments (Section 5), with and without the contour controller."),
    "run": ("orchestration.cli.run", "run_command",
            "One closed-loop run of the paper loop against a reference table (Fig. 4), or of "
            "an SSP."),
    "shapes": ("orchestration.cli.contours", "shapes_command",
               "List the standard contours of `trajectory --standard` with their parameters "
               "and units."),
    "sweep": ("orchestration.cli.sweep", "sweep_command",
              "Run the parameter sweep SWEEP_FILE (TOML) on Dask, one FMU co-simulation per "
              "run."),
    "trajectory": ("orchestration.cli.trajectory", "trajectory",
                   "Turn IMAGE, a drawing (.svg, .dxf, .csv of points) or --standard NAME "
                   "into references."),
    "tune": ("orchestration.cli.tune", "tune_command",
             "Tune the gains of a contour block (or Kp, Kv) under docs/tuning.md's constraints."),
}


def load_command(name: str) -> click.Command:
    """Import and return the sub-command ``name`` (``fmus`` with its ``container`` command)."""
    module, attribute, _ = COMMANDS[name]
    command = getattr(importlib.import_module(module), attribute)
    if name == "fmus" and "container" not in command.commands:
        from orchestration.cli.container import container

        command.add_command(container)
    return command


class LazyGroup(click.Group):
    """A group whose sub-commands are imported on first use (see :data:`COMMANDS`)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        return load_command(cmd_name)

    def invoke(self, ctx: click.Context):
        """Run the sub-command with SIGTERM handled as Ctrl-C, and either one, wherever it
        comes (a cluster still starting, an FMU being built), ending in one line and exit
        130 (Ctrl-C) or 143 (SIGTERM), not click's "Aborted!" and exit 1; every Python
        warning printed as one line."""
        from orchestration.cli.common import one_line_warnings
        from orchestration.engines import interrupts

        with interrupts.terminate_as_interrupt(), one_line_warnings():
            try:
                return super().invoke(ctx)
            except KeyboardInterrupt:
                click.echo(f"\nError: {interrupts.message(interrupts.last_signal())}", err=True)
                ctx.exit(interrupts.exit_status())

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list of ``--help`` from :data:`COMMANDS`, importing nothing."""
        limit = formatter.width - 6 - max(len(name) for name in COMMANDS)  # as click does
        rows = [(name, click.Command(name, help=short).get_short_help_str(limit))
                for name, (_, _, short) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="contouring-fmus")
def main() -> None:
    """Precise XY contouring control as FMI 2.0 and 3.0 co-simulation components."""
