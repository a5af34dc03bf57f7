"""Reference tables from G-code programs: the program's path, planned segment by segment.

:func:`generate_program` hands a :class:`trajectory.gcode.Program` to the corner planner
(:func:`trajectory.corners.program_reference`: each segment at its own F word within the
axis acceleration and jerk, every corner stopped at or blended within its tolerance, the
dwells at rest, sampled exactly: arcs are arcs, no chord error). The path keeps the
program's coordinates (it is not centred: the part is where the program puts it).
"""

from __future__ import annotations

from dataclasses import replace

from trajectory.defaults import DEFAULT_SAMPLE_TIME
from trajectory.errors import check_count, check_positive
from trajectory.exact import PathGeneration
from trajectory.gcode import Program


def repeated(program: Program, laps: int) -> Program:
    """A closed program driven ``laps`` times (at rest between laps: the junction from its
    end to its start is a stop)."""
    check_count("laps", laps, 1)
    if laps == 1:
        return program
    if not program.path.closed:
        from trajectory.errors import TrajectoryParameterError

        raise TrajectoryParameterError(
            f"{program.source}: the program ends away from its start, so it runs once; "
            f"laps must be 1, got {laps}", parameter="laps",
            requirement=f"must be 1 for a program that ends away from its start, got {laps}")
    n = len(program.path.segments)
    dwells = {k + lap * n: v for lap in range(laps) for k, v in program.dwells.items()}
    return replace(program, path=replace(program.path, segments=program.path.segments * laps),
                   feeds=program.feeds * laps, rapid=program.rapid * laps,
                   junctions=program.junctions * laps, dwells=dwells,
                   lines=program.lines * laps)


def generate_program(program: Program, *, axis_accel: tuple[float, float],
                     axis_jerk: tuple[float, float], laps: int = 1,
                     sample_time: float = DEFAULT_SAMPLE_TIME) -> PathGeneration:
    """The reference table of ``program`` (module docstring), ``laps`` times if it is closed;
    its sidecar records the program (:meth:`~trajectory.gcode.Program.metadata`: file,
    SHA-256, units, corners, dwells).

    Parameters
    ----------
    program : Program
        From :func:`trajectory.gcode.read_gcode`.
    axis_accel, axis_jerk : tuple of float
        :math:`A_x, A_y` [m/s2], :math:`J_x, J_y` [m/s3] of the planner.
    laps : int
        Runs of a closed program.
    sample_time : float
        :math:`T_s` [s].
    """
    from trajectory.corners import program_reference

    check_positive("sample_time", sample_time, "s")
    driven = repeated(program, laps)
    gen = program_reference(driven.path, driven.feeds, driven.junctions, driven.dwells,
                            axis_accel=tuple(axis_accel), axis_jerk=tuple(axis_jerk),
                            sample_time=sample_time, closed=driven.path.closed,
                            source=program.source)
    gen.table.metadata["program"] = {**program.metadata(), "laps": laps}
    gen.table.metadata["path"]["kind"] = ("G-code program: exact lines and arcs in the "
                                          "program's coordinates, corners as planned")
    return gen
