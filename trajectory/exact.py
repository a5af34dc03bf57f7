"""Reference tables from exact paths (standard contours, CAD drawings), sampled exactly.

Unlike the image pipeline (EFD fit, then the time-based spline of Eq. 17), a path with a
known arc-length parametrisation is sampled directly: at :math:`t_k = kT_s` the feed
profile gives :math:`s, \\dot s, \\ddot s` and the table holds
:math:`\\mathbf{q}^{ref} = \\mathbf{r}(s)`, :math:`\\mathbf{v}^{ref} = \\mathbf{T}\\dot s`,
:math:`\\mathbf{a}^{ref} = \\mathbf{T}\\ddot s + \\kappa\\mathbf{N}\\dot s^2`
(:func:`trajectory.path.path_kinematics`): v_ref and a_ref are the analytic ones, to
round-off, with no spline between.

Feed profiles: ``constant`` (:func:`trajectory.feed.plan_feed`: ruckig, the feed with
jerk-limited start and stop, as for images) or ``limited``
(:func:`trajectory.limited.plan_limited`: toppra, per-axis acceleration and jerk).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from trajectory.defaults import (
    DEFAULT_FEED,
    DEFAULT_MAX_ACCEL,
    DEFAULT_MAX_JERK,
    DEFAULT_SAMPLE_TIME,
    DIRECTIONS,
    FEED_PROFILES,
)
from trajectory.errors import (
    TrajectoryParameterError,
    check_choice,
    check_count,
    check_positive,
)
from trajectory.path import Path, PathSamples, path_kinematics
from trajectory.table import ReferenceTable


@dataclass(frozen=True)
class PathParameters:
    """Parameters of a reference from an exact path (SI units; checked on creation).

    ``size`` [m] scales the path to that largest extent (None: as drawn); the path is then
    centred at the origin (its bounding box), as an image's EFD curve is;
    ``axis_accel``/``axis_jerk`` [m/s2, m/s3] (x, y) are used by ``feed_profile =
    "limited"``, ``max_accel``/``max_jerk`` by ``"constant"``; ``corner_tolerance`` [m]
    blends every corner of the limited feed within it (None: it stops at every corner,
    :mod:`trajectory.corners`).
    """

    size: float | None = None
    feed: float = DEFAULT_FEED
    direction: str = "ccw"
    laps: int = 1
    sample_time: float = DEFAULT_SAMPLE_TIME
    feed_profile: str = "constant"
    max_accel: float = DEFAULT_MAX_ACCEL
    max_jerk: float = DEFAULT_MAX_JERK
    axis_accel: tuple[float, float] | None = None
    axis_jerk: tuple[float, float] | None = None
    corner_tolerance: float | None = None

    def __post_init__(self) -> None:
        if self.size is not None:
            check_positive("size", self.size, "m")
        check_positive("feed", self.feed, "m/s")
        check_choice("direction", self.direction, DIRECTIONS)
        check_count("laps", self.laps, 1)
        check_positive("sample_time", self.sample_time, "s")
        check_choice("feed_profile", self.feed_profile, FEED_PROFILES)
        check_positive("max_accel", self.max_accel, "m/s2")
        check_positive("max_jerk", self.max_jerk, "m/s3")
        if self.feed_profile == "limited" and (self.axis_accel is None or self.axis_jerk is None):
            raise TrajectoryParameterError("the limited feed needs axis_accel and axis_jerk (x, y)",
                                           parameter="axis_accel", requirement="must be given")
        if self.corner_tolerance is not None:
            check_positive("corner_tolerance", self.corner_tolerance, "m")
        for name in ("axis_accel", "axis_jerk"):
            value = getattr(self, name)
            if value is not None:
                unit = "m/s2" if name == "axis_accel" else "m/s3"
                for axis, v in zip("xy", value, strict=True):
                    check_positive(f"{name}.{axis}", v, unit)


@dataclass(frozen=True)
class PathGeneration:
    """What :func:`generate_path` made: the path as driven, the profile, samples and table."""

    parameters: PathParameters | dict
    path: Path
    profile: object
    sampled: PathSamples
    table: ReferenceTable

    @property
    def speed_error(self) -> float:
        value = self.table.metadata["summary"]["cruise_speed_error_rel"]
        return float("nan") if value is None else float(value)


def orientation(path: Path) -> float:
    """Signed area of the path's polygon [m^2]: > 0 counter-clockwise."""
    p = path.polyline()
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def driven(path: Path, direction: str) -> Path:
    """``path`` turned so it runs ``direction``; a path enclosing no net area (the
    figure-eight) and an open path run as defined for ``ccw`` and reversed for ``cw``."""
    if not path.closed:
        return path if direction == "ccw" else path.reversed()
    area = orientation(path)
    if abs(area) <= 1e-9 * path.length**2:
        return path if direction == "ccw" else path.reversed()
    return path if (area > 0) == (direction == "ccw") else path.reversed()


def nominal_circle(path: Path) -> dict | None:
    """Centre and radius [m] of a path that is one full circle (for ISO 230-4), else None.

    One full :class:`~trajectory.path.Arc` (a standard circle, a DXF CIRCLE, a G-code full
    circle) or several arcs about one centre with one radius, turning the same way through
    :math:`2\\pi` together (an SVG ``<circle>``: two half arcs), to 1e-9 of the radius.
    """
    from trajectory.path import Arc

    arcs = path.segments
    if not arcs or not all(isinstance(a, Arc) for a in arcs):
        return None
    first = arcs[0]
    tol = 1e-9 * first.radius
    same = all(abs(a.radius - first.radius) <= tol and
               math.hypot(a.center[0] - first.center[0], a.center[1] - first.center[1]) <= tol
               and (a.sweep > 0) == (first.sweep > 0) for a in arcs)
    if not same or abs(abs(sum(a.sweep for a in arcs)) - 2 * np.pi) > 1e-12:
        return None
    centre = path.scale * np.asarray(path.matrix).reshape(2, 2) @ np.asarray(first.center, float)
    centre = centre + np.asarray(path.offset)
    return {"centre_m": [float(c) for c in centre], "radius_m": float(first.radius * path.scale)}


def generate_path(path: Path, **parameters: object) -> PathGeneration:
    """Sample ``path`` at the feed (module docstring) into a :class:`ReferenceTable`.

    Parameters
    ----------
    path : Path
        In metres (checked by its reader when it comes from a drawing).
    **parameters
        Fields of :class:`PathParameters`.
    """
    from trajectory.pipeline import check_duration

    try:
        params = PathParameters(**parameters)  # type: ignore[arg-type]
    except TypeError as exc:
        raise TrajectoryParameterError(f"unknown trajectory parameter: {exc}") from None
    if not path.closed and params.laps != 1:
        raise TrajectoryParameterError(
            f"{path.source or 'the path'} is open: it runs once, from rest at one end to rest "
            f"at the other; laps must be 1, got {params.laps}", parameter="laps",
            requirement=f"must be 1 for an open path, got {params.laps}")
    drawn_extent = path.extent()
    if params.size is not None:
        path = path.scaled(params.size / drawn_extent)
    path = driven(path.centred(), params.direction)
    total = params.laps * path.length
    if params.feed_profile == "limited":
        from trajectory.corners import blend_path, junctions
        from trajectory.limited import plan_limited

        if params.corner_tolerance is not None:
            every = {int(i): params.corner_tolerance for i in junctions(path)["index"]}
            path = blend_path(path, every, [params.feed] * len(path.segments))[0]
        profile = plan_limited(path, params.laps, params.feed, params.axis_accel,
                               params.axis_jerk, params.sample_time)
        check_duration(profile, params.feed, params.sample_time)
    else:
        from trajectory.feed import plan_feed

        profile = plan_feed(total, params.feed, max_accel=params.max_accel,
                            max_jerk=params.max_jerk)
        check_duration(profile, params.feed, params.sample_time, params.max_accel,
                       params.max_jerk)
    out = asdict(params)
    out["units"] = {"size": "m", "feed": "m/s", "sample_time": "s", "max_accel": "m/s2",
                    "max_jerk": "m/s3", "axis_accel": "m/s2", "axis_jerk": "m/s3",
                    "corner_tolerance": "m"}
    gen = sample_path(path, profile, params.sample_time, out, params.feed_profile,
                      laps=params.laps, drawn_extent=drawn_extent)
    return replace(gen, parameters=params)


def sample_path(path: Path, profile, sample_time: float, parameters: dict, feed_profile: str,
                laps: int = 1, drawn_extent: float | None = None) -> PathGeneration:
    """Sample ``profile`` along ``path`` at :math:`kT_s` exactly (module docstring) into
    a :class:`PathGeneration` whose table's metadata holds ``parameters``."""
    from trajectory.pipeline import table_frame
    from trajectory.spline import sample_times

    total = laps * path.length
    t = sample_times(profile.duration, sample_time)
    s, s_dot, s_ddot = profile.sample(t)
    s = np.clip(s, 0.0, total)
    q, v, a = path_kinematics(path, s, s_dot, s_ddot)
    v[[0, -1]] = 0.0
    sampled = PathSamples(t=t, s=s, q=q, v=v, a=a)
    frame, summary = table_frame(sampled, profile)
    lo, hi = path.bounds()
    metadata = {
        "source": path.source,
        "parameters": parameters,
        "path": {
            "kind": "exact (arc-length parametrised lines, arcs and curves)",
            "segments": len(path.segments),
            "closed": path.closed,
            "length_m": path.length,
            "drawn_extent_m": path.extent() if drawn_extent is None else drawn_extent,
            "bounds_m": [lo.tolist(), hi.tolist()],
            "self_intersecting_by_design": path.self_intersecting,
        },
        "feed": {"profile": feed_profile, **profile.summary()},
        "sampling": "exact: q = r(s), v = T s_dot, a = T s_ddot + kappa N s_dot^2 at t = k Ts "
                    "(no spline; arcs have no chord error)",
        "summary": summary,
    }
    circle = nominal_circle(path)
    if circle is not None:
        metadata["circle"] = circle
    return PathGeneration(parameters, path, profile, sampled, ReferenceTable(frame, metadata))
