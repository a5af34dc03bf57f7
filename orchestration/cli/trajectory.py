"""``contouring trajectory``: image of a closed shape, standard contour or CAD drawing ->
10 kHz reference table (Section 3; :mod:`trajectory.exact` for exact paths).

Lengths and speeds are given and printed in mm, um and mm/s (labelled); the table itself is
in SI units. A user mistake ends in a click error message, never a traceback.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import click

from orchestration.cli.common import FLAGS, check_files, flagged, plot_suffix, user_error
from trajectory import defaults
from trajectory.errors import TrajectoryError, TrajectoryParameterError, TrajectoryWarning

#: Options that only mean something for an image.
IMAGE_ONLY = ("um_per_px", "harmonics", "method", "polarity", "threshold", "blur_px")


def axis_pair(ctx: click.Context, param: click.Parameter, value: str | None):
    """``"A"`` or ``"AX,AY"`` -> ``(AX, AY)`` (positive numbers), or None."""
    if value is None:
        return None
    parts = [p.strip() for p in str(value).split(",")]
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    if len(numbers) not in (1, 2) or not all(math.isfinite(n) and n > 0 for n in numbers):
        raise click.BadParameter(f"expected a positive number or X,Y, got {value!r}")
    return (numbers[0], numbers[-1])


@click.command("trajectory")
@click.argument("image", type=click.Path(path_type=Path), required=False)
@click.option("--standard", "standard", default=None, metavar="NAME[:key=value,...]",
              help="A standard contour instead of IMAGE (see `contouring shapes`).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Reference table CSV to write (its JSON sidecar goes to OUT.json).")
@click.option("--size-mm", type=float, default=None,
              help="Largest extent of the shape [mm] (sets the pixel scale).")
@click.option("--um-per-px", type=float, default=None, help="Pixel size [um/px].")
@click.option("--harmonics", type=int, default=defaults.DEFAULT_HARMONICS, show_default=True,
              help="Number of EFD harmonics n (Eq. 16).")
@click.option("--feed-mm-s", type=float, default=defaults.DEFAULT_FEED * 1e3, show_default=True,
              help="Tangential feed [mm/s].")
@click.option("--method", type=click.Choice(defaults.METHODS), default="contour",
              show_default=True, help="Boundary tracer: OpenCV contours or the paper's "
              "optical-flow tracking window.")
@click.option("--direction", type=click.Choice(defaults.DIRECTIONS), default="ccw",
              show_default=True, help="Sense of traversal as the image is seen.")
@click.option("--laps", type=int, default=1, show_default=True, help="Number of laps.")
@click.option("--shape", "polarity", type=click.Choice(defaults.POLARITIES),
              default="auto", show_default=True,
              help="Which pixels are the shape (auto: the border is background).")
@click.option("--threshold", type=float, default=None,
              help="Grey level 0-255 of the binary threshold [default: Otsu].")
@click.option("--blur-px", type=float, default=1.0, show_default=True,
              help="Gaussian smoothing sigma [px].")
@click.option("--sample-time-s", type=float, default=defaults.DEFAULT_SAMPLE_TIME, show_default=True,
              help="Sampling period Ts [s].")
@click.option("--max-accel", type=float, default=defaults.DEFAULT_MAX_ACCEL, show_default=True,
              help="Tangential acceleration limit of the start/stop ramps [m/s2].")
@click.option("--max-jerk", type=float, default=defaults.DEFAULT_MAX_JERK, show_default=True,
              help="Tangential jerk limit of the start/stop ramps [m/s3].")
@click.option("--feed-profile", type=click.Choice(defaults.FEED_PROFILES), default="constant",
              show_default=True, help="constant: the feed with ramps at --max-accel/--max-jerk "
              "(the paper's); limited: slower where an axis would exceed --axis-accel or "
              "--axis-jerk (standard contours and drawings).")
@click.option("--axis-accel", callback=axis_pair, default=None, metavar="A|AX,AY",
              help="Axis acceleration limits of the limited feed [m/s2] [default: half of "
              "Kt*i_max/M: 21.5,7.17].")
@click.option("--axis-jerk", callback=axis_pair, default=None, metavar="J|JX,JY",
              help="Axis jerk limits of the limited feed [m/s3] [default: 21500,7170: the "
              "default --axis-accel times the DOB gain g = 1000 rad/s; it does not follow a "
              "--axis-accel given].")
@click.option("--corner-tolerance-mm", type=float, default=None,
              help="Round every corner of the limited feed within this distance [mm] of the "
              "programmed corner (G64 P) [default: stop at every corner, G61].")
@click.option("--rapids", type=click.Choice(defaults.RAPIDS), default="keep", show_default=True,
              help="G-code: keep the G0 moves (at 50 mm/s) or skip those before the first and "
              "after the last feed move.")
@click.option("--open", "open_path", is_flag=True,
              help="A drawing (.svg, .dxf) whose path is open: driven once from one end to the "
              "other, at rest at both.")
@click.option("--plot", "plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              callback=plot_suffix, help="Also save a figure (image, boundary points, EFD curve, speed).")
@click.pass_context
def trajectory(ctx: click.Context, image: Path | None, standard: str | None, out: Path,
               size_mm: float | None, um_per_px: float | None,
               harmonics: int, feed_mm_s: float, method: str, direction: str, laps: int,
               polarity: str, threshold: float | None, blur_px: float, sample_time_s: float,
               max_accel: float, max_jerk: float, feed_profile: str,
               axis_accel: tuple[float, float] | None, axis_jerk: tuple[float, float] | None,
               corner_tolerance_mm: float | None, rapids: str, open_path: bool,
               plot: Path | None) -> None:
    """Turn IMAGE, a drawing (.svg, .dxf, .csv), a G-code program or --standard NAME into references.

    IMAGE is a picture of a closed shape (EFD fit, Eq. 16, and time-based spline, Eq. 17);
    a drawing or a standard contour is sampled exactly (docs/contours.md); a program is
    planned segment by segment at its F words, its corners stopped at (G61) or blended
    (G64 P). The references are position, velocity and acceleration at Ts, in SI units.
    """
    if (image is None) == (standard is None):
        raise click.UsageError("give IMAGE (a picture, .svg, .dxf, .csv or a G-code program) or "
                               "--standard NAME, not both")
    program = image is not None and image.suffix.lower() in defaults.GCODE_SUFFIXES
    for flag, name, applies in (("--rapids", "rapids", program),
                                ("--open", "open_path", image is not None and
                                 image.suffix.lower() in (".svg", ".dxf"))):
        if not applies and ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE:
            raise click.UsageError(f"{flag} applies to "
                                   f"{'G-code programs' if name == 'rapids' else '.svg and .dxf drawings'}"
                                   " only")
    if program:
        from orchestration.cli.gcode import program_table

        given = [name for name in IMAGE_ONLY
                 if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]
        if given:
            raise click.UsageError(f"--{given[0].replace('_', '-')} applies to images only")
        program_table(ctx, image, out, rapids=rapids, laps=laps, sample_time_s=sample_time_s,
                      axis_accel=axis_accel, axis_jerk=axis_jerk, plot=plot)
        return
    if standard is not None or image.suffix.lower() in defaults.DRAWING_SUFFIXES:
        given = [name for name in IMAGE_ONLY
                 if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]
        if given:
            raise click.UsageError(f"--{given[0].replace('_', '-')} applies to images only")
        direction_given = ctx.get_parameter_source("direction") == click.core.ParameterSource.COMMANDLINE
        limited_only = [flag for flag, value in (("--axis-accel", axis_accel),
                                                 ("--axis-jerk", axis_jerk),
                                                 ("--corner-tolerance-mm", corner_tolerance_mm))
                        if value is not None]
        if feed_profile == "constant" and limited_only:
            raise click.UsageError(f"{' and '.join(limited_only)} limit(s) only the limited feed; "
                                   "add --feed-profile limited (the constant feed uses "
                                   "--max-accel and --max-jerk)")
        _exact(image, standard, out, size_mm, feed_mm_s, direction if direction_given else None,
               laps, sample_time_s, max_accel, max_jerk, feed_profile, axis_accel, axis_jerk,
               plot, corner_tolerance_mm, open_path)
        return
    if feed_profile != "constant" or corner_tolerance_mm is not None:
        raise click.BadParameter("the limited feed needs an exact path (--standard, .svg, .dxf, "
                                 ".csv); an image's EFD curve takes the constant feed",
                                 param_hint="--feed-profile")
    from trajectory.pipeline import generate  # OpenCV, scipy, ruckig: not for --help
    from trajectory.table import sidecar_path

    check_files({"IMAGE": image}, {"--out": [out, sidecar_path(out)], "--plot": plot})

    if (size_mm is None) == (um_per_px is None):
        raise click.UsageError("give exactly one of --size-mm and --um-per-px")
    for name, value in (("--size-mm", size_mm), ("--um-per-px", um_per_px),
                        ("--feed-mm-s", feed_mm_s), ("--sample-time-s", sample_time_s)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise click.BadParameter(f"must be a positive number, got {value}", param_hint=name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrajectoryWarning)
        try:
            gen = generate(
                image,
                size=None if size_mm is None else size_mm * 1e-3,
                pixel_size=None if um_per_px is None else um_per_px * 1e-6,
                feed=feed_mm_s * 1e-3,
                harmonics=harmonics,
                method=method,
                direction=direction,
                laps=laps,
                polarity=polarity,
                threshold=threshold,
                blur_sigma_px=blur_px,
                sample_time=sample_time_s,
                max_accel=max_accel,
                max_jerk=max_jerk,
            )
        except TrajectoryParameterError as exc:
            if exc.parameter in FLAGS and exc.requirement:  # a usage error: exit 2
                raise click.BadParameter(exc.requirement, param_hint=FLAGS[exc.parameter]) from exc
            raise click.ClickException(flagged(exc)) from exc
        except TrajectoryError as exc:
            raise click.ClickException(flagged(exc)) from exc
    for warning in caught:
        if issubclass(warning.category, TrajectoryWarning):
            click.echo(f"note: {warning.message}", err=True)
    try:
        gen.table.to_csv(out)
    except OSError as exc:
        raise user_error(exc, writing=out) from exc
    except TrajectoryError as exc:
        raise click.ClickException(f"cannot write {out}: {exc}") from exc
    table, err = gen.table, gen.error_px
    click.echo(f"wrote {out} and {out}.json")
    click.echo(f"path length      {table.path_length * 1e3:.6g} mm ({laps} lap(s))")
    click.echo(f"duration         {table.duration:.6g} s")
    click.echo(f"samples          {len(table)} at Ts = {table.sample_time:g} s")
    click.echo(f"reconstruction   max {err['max']:.4g} px = {err['max'] * gen.pixel_size * 1e6:.4g}"
               f" um, rms {err['rms']:.4g} px = {err['rms'] * gen.pixel_size * 1e6:.4g} um"
               f" (n = {harmonics}, {len(gen.boundary.points)} points, "
               f"{gen.pixel_size * 1e6:.4g} um/px)")
    if math.isfinite(gen.speed_error):
        click.echo(f"speed error      max {gen.speed_error * 100:.3g} % of "
                   f"{feed_mm_s:g} mm/s while cruising")
    if plot is not None:
        from trajectory.plot import plot_generation

        try:
            plot_generation(gen, plot)
        except OSError as exc:
            raise user_error(exc, writing=plot) from exc
        except ValueError as exc:
            raise click.ClickException(f"cannot write plot {plot}: {exc}") from exc
        click.echo(f"plot             {plot}")


def _exact(image: Path | None, standard: str | None, out: Path, size_mm: float | None,
           feed_mm_s: float, direction: str | None, laps: int, sample_time_s: float,
           max_accel: float, max_jerk: float, feed_profile: str,
           axis_accel: tuple[float, float] | None, axis_jerk: tuple[float, float] | None,
           plot: Path | None, corner_tolerance_mm: float | None = None,
           open_path: bool = False) -> None:
    """A standard contour or a drawing, sampled exactly (:mod:`trajectory.exact`)."""
    table, gen = exact_reference(image, standard, size_mm=size_mm, feed_mm_s=feed_mm_s,
                                 direction=direction, laps=laps, sample_time_s=sample_time_s,
                                 max_accel=max_accel, max_jerk=max_jerk,
                                 feed_profile=feed_profile, axis_accel=axis_accel,
                                 axis_jerk=axis_jerk, corner_tolerance_mm=corner_tolerance_mm,
                                 open_path=open_path, progress=True)
    try:
        table.to_csv(out)
    except OSError as exc:
        raise user_error(exc, writing=out) from exc
    click.echo(f"wrote {out} and {out}.json")
    click.echo(f"source           {gen.path.source}")
    click.echo(f"path length      {table.path_length * 1e3:.6g} mm ({laps} lap(s)"
               f"{'' if gen.path.closed else ', open'}), largest extent "
               f"{gen.path.extent() * 1e3:.6g} mm")
    click.echo(f"duration         {table.duration:.6g} s")
    click.echo(f"samples          {len(table)} at Ts = {table.sample_time:g} s")
    click.echo(f"feed profile     {feed_profile}, peak |a| "
               f"{table.metadata['summary']['max_accel_m_s2']:.4g} m/s2 (every sample-to-sample "
               "change of v_ref counted)")
    binds = table.metadata["feed"].get("binds")
    if binds is not None:
        share = binds["time_share"]
        click.echo(f"what binds       of the time: feed {share['feed']:.0%}, axis acceleration "
                   f"{share['acceleration']:.0%}, axis jerk {share['jerk']:.0%}, starting and "
                   f"stopping {share['stop']:.0%} ({table.metadata['feed']['stops']} stop(s) at "
                   "corners or dwells)")
    else:
        from trajectory.corners import junctions

        corners = int((junctions(gen.path)["angle"] > 1e-6).sum())
        if corners:
            click.echo(f"note: the constant feed drives through {corners} corner(s) at the feed: "
                       "v_ref jumps there; --feed-profile limited stops or blends them",
                       err=True)
    save_reference_plot(table, plot)


def save_reference_plot(table, plot: Path | None) -> None:
    """The reference's figure (:func:`trajectory.plot.plot_reference`) when ``--plot`` asks."""
    if plot is not None:
        from trajectory.plot import plot_reference

        try:
            plot_reference(table, plot)
        except OSError as exc:
            raise user_error(exc, writing=plot) from exc
        click.echo(f"plot             {plot}")


def exact_reference(image: Path | None, standard: str | None, *, size_mm: float | None,
                    feed_mm_s: float, direction: str | None = None, laps: int = 1,
                    sample_time_s: float = defaults.DEFAULT_SAMPLE_TIME,
                    max_accel: float = defaults.DEFAULT_MAX_ACCEL,
                    max_jerk: float = defaults.DEFAULT_MAX_JERK,
                    feed_profile: str = "constant",
                    axis_accel: tuple[float, float] | None = None,
                    axis_jerk: tuple[float, float] | None = None,
                    corner_tolerance_mm: float | None = None, open_path: bool = False,
                    progress: bool = False):
    """The table of a standard contour or a drawing, user errors as click errors (exit 2
    for a bad input: it names the input).

    ``direction`` None: the spec's (the circle's ``direction``) or ``ccw``; a spec's
    direction and a different ``direction`` given are refused. ``size_mm`` wins over the
    drawing's own units when given.
    """
    from orchestration.limits import stage_limits
    from trajectory.cad import read_path
    from trajectory.exact import generate_path
    from trajectory.standard import standard_path

    for name, value in (("--size-mm", size_mm), ("--feed-mm-s", feed_mm_s),
                        ("--sample-time-s", sample_time_s),
                        ("--corner-tolerance-mm", corner_tolerance_mm)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise click.BadParameter(f"must be a positive number, got {value}", param_hint=name)
    accel, jerk = stage_limits()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrajectoryWarning)
        try:
            if standard is not None:
                path, spec_direction = standard_path(standard)
                if direction is not None and spec_direction not in (None, direction):
                    raise click.BadParameter(
                        f"--direction {direction} contradicts direction={spec_direction} of "
                        f"--standard {standard}", param_hint="--direction")
                direction = direction or spec_direction
            else:
                path = read_path(image, open_path=open_path)
            gen = generate_path(path, progress=progress, size=None if size_mm is None else size_mm * 1e-3,
                                feed=feed_mm_s * 1e-3, direction=direction or "ccw", laps=laps,
                                sample_time=sample_time_s, feed_profile=feed_profile,
                                max_accel=max_accel, max_jerk=max_jerk,
                                axis_accel=axis_accel or accel, axis_jerk=axis_jerk or jerk,
                                corner_tolerance=None if corner_tolerance_mm is None
                                else corner_tolerance_mm * 1e-3)
        except TrajectoryParameterError as exc:
            if exc.parameter in FLAGS and exc.requirement:
                raise click.BadParameter(exc.requirement, param_hint=FLAGS[exc.parameter]) from exc
            raise click.UsageError(flagged(exc)) from exc
        except TrajectoryError as exc:  # a drawing that is open, crosses itself, unreadable
            hint = str(image) if image is not None else f"--standard {standard}"
            raise click.BadParameter(flagged(exc), param_hint=hint) from exc
    for warning in caught:
        if issubclass(warning.category, TrajectoryWarning):
            click.echo(f"note: {flagged(warning.message)}", err=True)
    return gen.table, gen
