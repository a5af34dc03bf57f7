"""``contouring trajectory part.ngc``: a G-code part program -> 10 kHz reference table, and
``contouring shapes --gcode NAME``: a standard contour written as a program.

The program is read by :func:`trajectory.gcode.read_gcode` and planned by
:func:`trajectory.program.generate_program` (each segment at its F word within the axis
limits, corners stopped at or blended as the program says); the sidecar records the
program's file and SHA-256. A user mistake ends in one line, never a traceback.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import click

from orchestration.cli.common import FLAGS, check_files, flagged, user_error
from trajectory.errors import TrajectoryError, TrajectoryParameterError, TrajectoryWarning

#: Options of ``trajectory`` that a program sets itself (its F words, units, corners).
NOT_FOR_PROGRAMS = ("size_mm", "feed_mm_s", "direction", "feed_profile", "max_accel",
                    "max_jerk", "corner_tolerance_mm")
#: The words of a planner's message for a program: its feed is the F words, its size its
#: own (--feed-mm-s and --size-mm do not apply).
PROGRAM_WORDS = {"feed": "feed (F)", "size": "size"}


def _notes(caught) -> None:
    for warning in caught:
        if issubclass(warning.category, TrajectoryWarning):
            click.echo(f"note: {warning.message}", err=True)


def program_table(ctx: click.Context, program_file: Path, out: Path, *, rapids: str, laps: int,
                  sample_time_s: float, axis_accel: tuple[float, float] | None,
                  axis_jerk: tuple[float, float] | None, plot: Path | None) -> None:
    """The ``trajectory`` command for a G-code program (module docstring)."""
    given = [name for name in NOT_FOR_PROGRAMS
             if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]
    if given:
        raise click.UsageError(f"--{given[0].replace('_', '-')} does not apply to a G-code "
                               "program: its F words, units and G61/G64 say it")
    from orchestration.limits import stage_limits
    from trajectory.gcode import read_gcode
    from trajectory.program import generate_program
    from trajectory.table import sidecar_path

    check_files({"PROGRAM": program_file}, {"--out": [out, sidecar_path(out)], "--plot": plot})
    if not (math.isfinite(sample_time_s) and sample_time_s > 0):
        raise click.BadParameter(f"must be a positive number, got {sample_time_s}",
                                 param_hint="--sample-time-s")
    accel, jerk = stage_limits()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrajectoryWarning)
        try:
            program = read_gcode(program_file, rapids=rapids)
            gen = generate_program(program, axis_accel=axis_accel or accel,
                                   axis_jerk=axis_jerk or jerk, laps=laps,
                                   sample_time=sample_time_s)
        except TrajectoryParameterError as exc:
            if exc.parameter in FLAGS and exc.requirement:
                raise click.BadParameter(exc.requirement, param_hint=FLAGS[exc.parameter]) from exc
            raise click.ClickException(flagged(exc, PROGRAM_WORDS)) from exc
        except TrajectoryError as exc:  # the program: one line with its line number
            raise click.ClickException(flagged(exc, PROGRAM_WORDS)) from exc
    _notes(caught)
    table = gen.table
    _note_travel(program.path)
    try:
        table.to_csv(out)
    except OSError as exc:
        raise user_error(exc, writing=out) from exc
    feeds = sorted({f * 1e3 for f, r in zip(program.feeds, program.rapid, strict=True) if not r})
    corners = program.metadata()["corners"]
    click.echo(f"wrote {out} and {out}.json")
    click.echo(f"program          {program_file} (sha256 {program.sha256[:12]}...), "
               f"{len(program.path.segments)} segments ({sum(program.rapid)} rapid), "
               f"{'closed' if program.path.closed else 'open'}")
    click.echo(f"path length      {program.path.length * 1e3:.6g} mm ({laps} lap(s))")
    click.echo(f"feeds            {', '.join(f'{f:.6g}' for f in feeds) or '-'} mm/s; corners: "
               f"{corners['stop']} stop, {corners['blend']} blend")
    click.echo(f"duration         {table.duration:.6g} s")
    click.echo(f"samples          {len(table)} at Ts = {table.sample_time:g} s")
    from orchestration.cli.trajectory import save_reference_plot

    save_reference_plot(table, plot)


def _note_travel(path) -> None:
    """A note when the program's part lies beyond the default stage's travel (the run
    would refuse it): the program's coordinates are kept, not centred."""
    from components.stage import StageParams

    stage = StageParams()
    lo, hi = path.bounds()
    for i, axis in enumerate("xy"):
        travel = getattr(stage, axis).travel
        if lo[i] < -travel or hi[i] > travel:
            click.echo(f"note: the program's {axis} spans {lo[i] * 1e3:.4g} .. {hi[i] * 1e3:.4g} "
                       f"mm, beyond the stage's travel +/-{travel * 1e3:.4g} mm (Plant.travel."
                       f"{axis}); the program's coordinates are kept, so a run refuses it: "
                       "move the part's origin in the program", err=True)


def write_shape_gcode(spec: str, out: Path, feed_mm_s: float, blend_mm: float | None) -> None:
    """``shapes --gcode SPEC --out FILE``: the standard contour as a program."""
    from components.common.atomic import atomic_output
    from trajectory.gcode_write import gcode_text
    from trajectory.standard import standard_path

    check_files({}, {"--out": out})
    for flag, value in (("--feed-mm-s", feed_mm_s), ("--blend-mm", blend_mm)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise click.BadParameter(f"must be a positive number, got {value}", param_hint=flag)
    try:
        path, direction = standard_path(spec)
        if direction == "cw":
            path = path.reversed()
        text = gcode_text(path, feed_mm_s * 1e-3, blend=None if blend_mm is None else
                          blend_mm * 1e-3, name=spec)
    except TrajectoryParameterError as exc:
        raise click.BadParameter(exc.requirement or str(exc), param_hint="--gcode") from exc
    except TrajectoryError as exc:
        raise click.BadParameter(str(exc), param_hint="--gcode") from exc
    try:
        with atomic_output(out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise user_error(exc, writing=out) from exc
    click.echo(f"wrote {out} ({spec}, {path.length * 1e3:.6g} mm, {feed_mm_s:g} mm/s, "
               f"{'G61 exact stop' if blend_mm is None else f'G64 P{blend_mm:g} mm'})")
