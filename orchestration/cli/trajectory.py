"""``contouring trajectory``: image of a closed shape -> 10 kHz reference table (Section 3).

Lengths and speeds are given and printed in mm, um and mm/s (labelled); the table itself is
in SI units. A user mistake ends in a click error message, never a traceback.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import click

from orchestration.cli.common import FLAGS, check_files, flagged, plot_suffix, user_error
from trajectory.defaults import (
    DEFAULT_FEED,
    DEFAULT_HARMONICS,
    DEFAULT_MAX_ACCEL,
    DEFAULT_MAX_JERK,
    DEFAULT_SAMPLE_TIME,
    DIRECTIONS,
    METHODS,
    POLARITIES,
)
from trajectory.errors import TrajectoryError, TrajectoryParameterError, TrajectoryWarning


@click.command("trajectory")
@click.argument("image", type=click.Path(path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Reference table CSV to write (its JSON sidecar goes to OUT.json).")
@click.option("--size-mm", type=float, default=None,
              help="Largest extent of the shape [mm] (sets the pixel scale).")
@click.option("--um-per-px", type=float, default=None, help="Pixel size [um/px].")
@click.option("--harmonics", type=int, default=DEFAULT_HARMONICS, show_default=True,
              help="Number of EFD harmonics n (Eq. 16).")
@click.option("--feed-mm-s", type=float, default=DEFAULT_FEED * 1e3, show_default=True,
              help="Tangential feed [mm/s].")
@click.option("--method", type=click.Choice(METHODS), default="contour",
              show_default=True, help="Boundary tracer: OpenCV contours or the paper's "
              "optical-flow tracking window.")
@click.option("--direction", type=click.Choice(DIRECTIONS), default="ccw",
              show_default=True, help="Sense of traversal as the image is seen.")
@click.option("--laps", type=int, default=1, show_default=True, help="Number of laps.")
@click.option("--shape", "polarity", type=click.Choice(POLARITIES),
              default="auto", show_default=True,
              help="Which pixels are the shape (auto: the border is background).")
@click.option("--threshold", type=float, default=None,
              help="Grey level 0-255 of the binary threshold [default: Otsu].")
@click.option("--blur-px", type=float, default=1.0, show_default=True,
              help="Gaussian smoothing sigma [px].")
@click.option("--sample-time-s", type=float, default=DEFAULT_SAMPLE_TIME, show_default=True,
              help="Sampling period Ts [s].")
@click.option("--max-accel", type=float, default=DEFAULT_MAX_ACCEL, show_default=True,
              help="Tangential acceleration limit of the start/stop ramps [m/s2].")
@click.option("--max-jerk", type=float, default=DEFAULT_MAX_JERK, show_default=True,
              help="Tangential jerk limit of the start/stop ramps [m/s3].")
@click.option("--plot", "plot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              callback=plot_suffix, help="Also save a figure (image, boundary points, EFD curve, speed).")
def trajectory(image: Path, out: Path, size_mm: float | None, um_per_px: float | None,
               harmonics: int, feed_mm_s: float, method: str, direction: str, laps: int,
               polarity: str, threshold: float | None, blur_px: float, sample_time_s: float,
               max_accel: float, max_jerk: float, plot: Path | None) -> None:
    """Turn IMAGE (a closed shape) into position, velocity and acceleration references."""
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
