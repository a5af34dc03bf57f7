"""Image to reference table in one call: parameters in, trajectory object out.

:func:`generate` runs Section 3 end to end, as ruckig turns an input parameter set into a
trajectory:

1. acquisition of the ordered boundary points (Section 3.1, :mod:`trajectory.acquisition`);
2. least-squares EFD fit with n harmonics (Eq. 16, :mod:`trajectory.efd`), scaled from
   pixels to metres (``pixel_size`` or target ``size``) and centred at the origin;
3. the jerk-limited constant-feed profile over ``laps`` perimeters
   (:mod:`trajectory.feed`);
4. the time-based spline approximation at :math:`T_s` (Eq. 17, :mod:`trajectory.spline`);
5. the :class:`~trajectory.table.ReferenceTable` with every parameter in its metadata.

All inputs are checked before the image is read; every check raises a
:class:`~trajectory.errors.TrajectoryError` naming the input.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from trajectory.acquisition import Boundary, acquire_boundary
from trajectory.defaults import (
    DEFAULT_FEED,
    DEFAULT_HARMONICS,
    DEFAULT_MAX_ACCEL,
    DEFAULT_MAX_JERK,
    DEFAULT_SAMPLE_TIME,
    DIRECTIONS,
    MAX_SAMPLES,
    METHODS,
    POLARITIES,
)
from trajectory.efd import ArcLength, EllipticFourier, fit_efd, reconstruction_error
from trajectory.errors import (
    TrajectoryParameterError,
    TrajectoryWarning,
    check_choice,
    check_count,
    check_grey_level,
    check_positive,
)
from trajectory.feed import FeedProfile, plan_feed
from trajectory.spline import SampledReference, time_based_spline
from trajectory.table import COLUMNS, PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable


@dataclass(frozen=True)
class ReferenceParameters:
    """Every parameter of the trajectory generation (SI units; checked on creation).

    Attributes
    ----------
    size : float or None
        Largest extent of the shape (bounding box of the EFD curve), m. Exactly one of
        ``size`` and ``pixel_size`` is given.
    pixel_size : float or None
        Length of one pixel, m/px.
    feed : float
        Tangential feed, m/s.
    harmonics : int
        Number of EFD harmonics n (Eq. 16).
    method, direction, polarity, threshold, blur_sigma_px
        Acquisition, see :func:`trajectory.acquisition.acquire_boundary`.
    laps : int
        Number of times the closed curve is driven round.
    sample_time : float
        :math:`T_s`, s.
    max_accel, max_jerk : float
        Ramp limits of the tangential motion, m/s2 and m/s3.
    center : bool
        Put the curve's centre (a0, c0) at the origin; otherwise the origin is the
        bottom-left corner of the image.
    """

    size: float | None = None
    pixel_size: float | None = None
    feed: float = DEFAULT_FEED
    harmonics: int = DEFAULT_HARMONICS
    method: str = "contour"
    direction: str = "ccw"
    laps: int = 1
    sample_time: float = DEFAULT_SAMPLE_TIME
    max_accel: float = DEFAULT_MAX_ACCEL
    max_jerk: float = DEFAULT_MAX_JERK
    polarity: str = "auto"
    threshold: float | None = None
    blur_sigma_px: float = 1.0
    center: bool = True

    def __post_init__(self) -> None:
        if (self.size is None) == (self.pixel_size is None):
            raise TrajectoryParameterError(
                "give exactly one pixel scale: size (largest extent of the shape, m) or "
                f"pixel_size (m per pixel); got size={self.size!r}, "
                f"pixel_size={self.pixel_size!r}"
            )
        if self.size is not None:
            check_positive("size", self.size, "m")
        if self.pixel_size is not None:
            check_positive("pixel_size", self.pixel_size, "m/px")
        check_positive("feed", self.feed, "m/s")
        check_count("harmonics", self.harmonics, 1)
        check_choice("method", self.method, METHODS)
        check_choice("direction", self.direction, DIRECTIONS)
        check_choice("polarity", self.polarity, POLARITIES)
        check_count("laps", self.laps, 1)
        check_positive("sample_time", self.sample_time, "s")
        check_positive("max_accel", self.max_accel, "m/s2")
        check_positive("max_jerk", self.max_jerk, "m/s3")
        check_positive("blur_sigma_px", self.blur_sigma_px, "pixels")
        check_grey_level("threshold", self.threshold)

    def to_dict(self) -> dict:
        """JSON-ready parameters, with their units."""
        out = asdict(self)
        out["units"] = {"size": "m", "pixel_size": "m/px", "feed": "m/s", "sample_time": "s",
                        "max_accel": "m/s2", "max_jerk": "m/s3", "threshold": "grey level",
                        "blur_sigma_px": "px"}
        return out


@dataclass(frozen=True)
class Generation:
    """Everything :func:`generate` computed, for inspection and plotting.

    Attributes
    ----------
    parameters : ReferenceParameters
    boundary : Boundary
        Acquired points, pixels (and the grey image, also as :attr:`image`).
    efd_px, efd : EllipticFourier
        The fitted curve in pixels and in metres.
    pixel_size : float
        Scale used, m/px.
    error_px : dict
        Reconstruction error ``{"max", "rms"}``, px (times ``pixel_size`` for metres).
    profile : FeedProfile
    sampled : SampledReference
    table : ReferenceTable
    """

    parameters: ReferenceParameters
    boundary: Boundary
    efd_px: EllipticFourier
    efd: EllipticFourier
    pixel_size: float
    error_px: dict
    profile: FeedProfile
    sampled: SampledReference
    table: ReferenceTable

    @property
    def image(self) -> np.ndarray:
        """The grey image the boundary was acquired from."""
        return self.boundary.image

    @property
    def speed_error(self) -> float:
        """Largest relative deviation of :math:`|v_{ref}|` from the feed while cruising."""
        value = self.table.metadata["summary"]["cruise_speed_error_rel"]
        return float("nan") if value is None else float(value)


def generate(image: str | Path | np.ndarray, **parameters: object) -> Generation:
    """Turn a picture of a closed shape into reference trajectories (Section 3).

    Parameters
    ----------
    image : str, pathlib.Path or numpy.ndarray
        The picture.
    **parameters
        Fields of :class:`ReferenceParameters` (SI units), e.g.
        ``size=0.3e-3, feed=0.015``.

    Returns
    -------
    Generation

    Raises
    ------
    TrajectoryError
        Bad parameter, unreadable image, no usable shape.

    Warns
    -----
    TrajectoryWarning
        Several shapes (largest taken), or a path too short to reach the feed.
    """
    try:
        params = ReferenceParameters(**parameters)  # type: ignore[arg-type]
    except TypeError as exc:
        raise TrajectoryParameterError(f"unknown trajectory parameter: {exc}") from None
    boundary = acquire_boundary(
        image,
        method=params.method,
        direction=params.direction,
        polarity=params.polarity,
        threshold=params.threshold,
        blur_sigma_px=params.blur_sigma_px,
    )
    efd_px = fit_efd(boundary.points, params.harmonics)
    error_px = reconstruction_error(efd_px, boundary.points)
    if params.pixel_size is not None:
        pixel_size = float(params.pixel_size)
    else:
        pixel_size = float(params.size) / max(efd_px.extent())
    height = boundary.image_shape[0]
    origin = None if params.center else (-0.5, height - 0.5)
    efd = efd_px.scaled(pixel_size, flip_y=True, origin=origin, unit="m")
    arc = ArcLength(efd)
    profile = plan_feed(arc.length * params.laps, params.feed,
                        max_accel=params.max_accel, max_jerk=params.max_jerk)
    check_duration(profile, params.feed, params.sample_time, params.max_accel, params.max_jerk)
    sampled = time_based_spline(efd, arc, profile, params.sample_time)
    frame, summary = table_frame(sampled, profile)
    metadata = {
        "source_image": boundary.source,
        "parameters": params.to_dict(),
        "acquisition": boundary.summary(),
        "efd": {
            "equation": "paper Eq. 16, least squares, parameter = normalised arc length",
            "pixel": efd_px.to_dict(),
            "scaled": efd.to_dict(),
            "pixel_size_m": pixel_size,
            "frame": "x right, y up (image y flipped); origin "
                     + ("at the curve centre (a0, c0)" if params.center
                        else "at the image's bottom-left corner"),
            "reconstruction_error_px": error_px,
            "reconstruction_error_m": {k: v * pixel_size for k, v in error_px.items()},
            "perimeter_m": arc.length,
        },
        "feed": profile.summary(),
        "spline": {
            "equation": "paper Eq. 17, scipy CubicSpline in time, clamped (zero end velocity)",
            "sample_time_s": params.sample_time,
            "laps": params.laps,
        },
        "look_ahead": {
            "applied": False,
            "paper_v_ahead": PAPER_V_AHEAD,
            "paper_a_ahead": PAPER_A_AHEAD,
            "note": "apply with ReferenceTable.shifted(v_ahead, a_ahead) when feeding the "
                    "controllers (Section 3.3)",
        },
        "summary": summary,
    }
    table = ReferenceTable(frame, metadata)
    return Generation(params, boundary, efd_px, efd, pixel_size, error_px, profile,
                      sampled, table)


def check_duration(profile, feed: float, sample_time: float, max_accel: float | None = None,
                   max_jerk: float | None = None) -> None:
    """Refuse a profile with more than :data:`MAX_SAMPLES` samples; warn if it never cruises.

    ``profile`` is a :class:`~trajectory.feed.FeedProfile` or
    :class:`~trajectory.limited.LimitedProfile`.
    """
    samples = profile.duration / sample_time + 1
    if not samples <= MAX_SAMPLES:
        raise TrajectoryParameterError(
            f"the reference would have {samples:.3g} samples ({profile.duration:.4g} s for "
            f"{profile.length * 1e3:.4g} mm at {feed * 1e3:.4g} mm/s, Ts = "
            f"{sample_time:g} s), more than the limit of {MAX_SAMPLES:,}: raise "
            f"feed or sample_time, or lower size or laps",
            parameters=("feed", "sample_time", "size", "laps"))
    if not profile.reaches_feed:
        limits = (f" with accel {max_accel} m/s2 and jerk {max_jerk} m/s3"
                  if max_accel is not None else " within the axis limits")
        warnings.warn(
            f"the path ({profile.length * 1e3:.4g} mm) is too short to reach the feed "
            f"{feed * 1e3:g} mm/s{limits}; the reference never cruises",
            TrajectoryWarning,
            stacklevel=3,
        )


def table_frame(sampled, profile) -> tuple[pd.DataFrame, dict]:
    """The table's DataFrame from the samples (``t, s, q, v, a``) and the metadata summary
    (sample count, duration, length, the cruise speed error, the peaks)."""
    frame = pd.DataFrame(
        np.column_stack([sampled.t, sampled.s, sampled.q, sampled.v, sampled.a]),
        columns=list(COLUMNS),
    )
    speed = np.hypot(sampled.v[:, 0], sampled.v[:, 1])
    cruise = profile.cruising(sampled.t)
    speed_error = (float(np.max(np.abs(speed[cruise] - profile.feed)) / profile.feed)
                   if cruise.any() else None)
    return frame, {
        "n_samples": len(frame),
        "duration_s": float(sampled.t[-1]),
        "path_length_m": float(sampled.s[-1]),
        "cruise_speed_error_rel": speed_error,
        "max_speed_m_s": float(speed.max()),
        "max_accel_m_s2": float(np.hypot(sampled.a[:, 0], sampled.a[:, 1]).max()),
    }


def generate_reference(image: str | Path | np.ndarray, **parameters: object) -> ReferenceTable:
    """Like :func:`generate`, returning only the :class:`ReferenceTable`."""
    return generate(image, **parameters).table
