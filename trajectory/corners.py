"""Corners of a toolpath: stop at them or blend them within a stated tolerance.

A junction between two segments whose unit tangents differ (a tangent discontinuity) is a
*corner*. The feed there cannot be anything but zero unless the path is changed: the
velocity vector :math:`\\mathbf{T}\\dot s` would jump. The planner therefore either
stops at the corner (``CornerPolicy("stop")``, G61 exact stop, the default) or replaces
the corner by a blend that leaves the programmed path at most ``tolerance`` metres
away (``CornerPolicy("blend", tolerance)``, G64 P<tolerance>).

Interface shared with :mod:`trajectory.gcode`
--------------------------------------------
``CornerPolicy(mode, tolerance=None)``
    One per junction between segment i and i+1 of a program.
``plan_program(path, feeds, junctions, dwells, *, axis_accel, axis_jerk, sample_time,
closed) -> (path_blended, profile)``
    ``feeds`` [m/s] per segment of ``path`` (each segment's own speed limit),
    ``junctions`` one :class:`CornerPolicy` per junction (``len(path.segments) - 1``
    for an open path, ``len(path.segments)`` for a closed one: the last joins the end to
    the start), ``dwells`` junction index -> seconds at rest there. Returns the path as
    driven (corners blended where asked) and its arc-length profile (the interface of
    :class:`trajectory.feed.FeedProfile`: ``length, feed, duration, sample(t),
    summary(), reaches_feed, cruising(t)``), to be sampled exactly by
    :func:`trajectory.path.path_kinematics`; :func:`program_reference` does that into a
    :class:`~trajectory.table.ReferenceTable`.

The corner rule (every path, whatever its source: a G-code program, a sharp SVG or DXF
polygon, a standard contour): a junction whose tangent turns by more than
:data:`CORNER_ANGLE` is a corner, and the limited feed comes to rest there unless its
policy is ``"blend"``. A curve that turns within less than a sample (a thin ellipse's
vertex) is slowed by the jerk's speed limits of :mod:`trajectory.limited` instead.

The blend: a circular fillet
----------------------------
Two lines meeting at the corner P with unit tangents :math:`\\mathbf{T}_1` (in) and
:math:`\\mathbf{T}_2` (out) turn by :math:`\\theta = \\angle(\\mathbf{T}_1, \\mathbf{T}_2)`;
the interior angle is :math:`\\pi - \\theta`. A circle of radius r tangent to both lies on
the inner bisector :math:`\\mathbf{u} = (\\mathbf{T}_2 - \\mathbf{T}_1)/|\\mathbf{T}_2 -
\\mathbf{T}_1|`; its centre C is r from each line, so
:math:`|CP| \\sin((\\pi - \\theta)/2) = r`, i.e.

.. math::

    |CP| = \\frac{r}{\\cos(\\theta/2)}, \\qquad
    \\ell_t = \\sqrt{|CP|^2 - r^2} = r\\tan\\frac{\\theta}{2},

with the tangent points :math:`\\ell_t` from P along each line. The fillet's point
nearest P is on CP, so the deviation of the blend from the programmed corner is

.. math::

    \\delta = |CP| - r = r\\left(\\frac{1}{\\cos(\\theta/2)} - 1\\right),

and the largest distance of the blend from the programmed lines (at the same point, the
fillet's middle) is :math:`\\delta\\cos(\\theta/2) = r(1 - \\cos(\\theta/2)) \\le \\delta`.
The planner takes :math:`r = \\varepsilon / (1/\\cos(\\theta/2) - 1)` for the tolerance
:math:`\\varepsilon`, so :math:`\\delta = \\varepsilon`, unless :math:`\\ell_t` would
exceed half of either line (two blends must not overlap): then
:math:`r = \\min(L_1, L_2) / (2\\tan(\\theta/2))` and :math:`\\delta < \\varepsilon`.
A corner next to an arc is not blended (it stops; the summary counts it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from trajectory.errors import TrajectoryParameterError, check_nonnegative, check_positive
from trajectory.limited import LimitedProfile, Motion, plan_limited
from trajectory.path import Arc, Line, Path

#: Tangent-direction change [rad] above which a junction is a corner (below it the
#: junction is smooth: the tangents agree to round-off of the reader's arithmetic).
CORNER_ANGLE = 1e-6

CORNER_MODES = ("stop", "blend")
#: A curve whose tangent still turns by more than TURN_STEP within this arc length [m] has
#: a *kink* (a thin ellipse's vertex): a corner for the planner, below any resolution.
KINK_LENGTH = 1e-9


@dataclass(frozen=True)
class CornerPolicy:
    """What the planner does at one junction.

    Attributes
    ----------
    mode : {"stop", "blend"}
        ``"stop"``: come to rest at the programmed corner (G61); ``"blend"``: round it
        within ``tolerance`` (G64 P).
    tolerance : float or None
        Largest distance [m] of the blend from the programmed corner (``"blend"`` only;
        None with ``"stop"``).
    """

    mode: Literal["stop", "blend"]
    tolerance: float | None = None

    def __post_init__(self) -> None:
        if self.mode not in CORNER_MODES:
            raise TrajectoryParameterError(
                f"corner mode must be one of {', '.join(CORNER_MODES)}; got {self.mode!r}",
                parameter="mode", requirement=f"must be one of {', '.join(CORNER_MODES)}")
        if self.mode == "blend":
            check_positive("tolerance", self.tolerance, "m")
        elif self.tolerance is not None:
            raise TrajectoryParameterError(
                f"a stop corner takes no tolerance; got {self.tolerance!r}",
                parameter="tolerance", requirement="must be None with mode 'stop'")


STOP = CornerPolicy("stop")


def plan_program(path: Path, feeds: Sequence[float], junctions: Sequence[CornerPolicy],
                 dwells: Mapping[int, float], *, axis_accel: tuple[float, float],
                 axis_jerk: tuple[float, float], sample_time: float, closed: bool):
    """Plan a program's feed: per-segment feeds, corners stopped or blended, dwells.

    Parameters
    ----------
    path : Path
        The programmed path (lines and arcs, metres).
    feeds : sequence of float
        Feed [m/s] of each segment of ``path`` (its own speed limit).
    junctions : sequence of CornerPolicy
        One per junction between segment i and i+1 (and between the last and the first
        of a closed path).
    dwells : mapping of int to float
        Junction index -> seconds at rest there (the planner stops at a dwell).
    axis_accel, axis_jerk : tuple of float
        :math:`A_x, A_y` [m/s2] and :math:`J_x, J_y` [m/s3].
    sample_time : float
        :math:`T_s` [s].
    closed : bool
        Whether the path is closed (the end joins the start).

    Returns
    -------
    path_blended : Path
        The path as driven: each blended corner replaced by its blend.
    profile
        The arc-length profile along ``path_blended`` (``FeedProfile`` interface).
    """
    feeds = [check_positive(f"feeds[{i}]", f, "m/s") for i, f in enumerate(feeds)]
    n = len(path.segments)
    if len(feeds) != n:
        raise TrajectoryParameterError(f"feeds has {len(feeds)} values for {n} segments",
                                       parameter="feeds", requirement=f"must have {n} values")
    joints = n if closed else n - 1
    if len(junctions) != joints:
        raise TrajectoryParameterError(
            f"junctions has {len(junctions)} policies for {joints} junctions",
            parameter="junctions", requirement=f"must have {joints} policies")
    for j, seconds in dwells.items():
        check_nonnegative(f"dwells[{j}]", seconds, "s")
        if not 0 <= j < max(joints, 1):
            raise TrajectoryParameterError(f"dwells names junction {j} of {joints}",
                                           parameter="dwells", requirement="junction indices")
    path = replace(path, closed=closed)
    tolerances = {j: p.tolerance for j, p in enumerate(junctions)
                  if p.mode == "blend" and j not in dwells}
    blended, seg_feeds, seg_of = blend_path(path, tolerances, feeds)
    # a dwell stops at its junction: the end of the blended path's segment of that junction
    stop_at = {seg_of[j]: float(t) for j, t in dwells.items()}
    motion = motion_of(blended, 1, seg_feeds, stop_after=stop_at)
    profile = plan_limited(blended, 1, max(seg_feeds), axis_accel, axis_jerk, sample_time,
                           motion=motion)
    return blended, profile


def _tangents(seg) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Unit tangents at the start and end of ``seg`` and its curvature there."""
    _, t, kappa = seg.local(np.array([0.0, seg.length]))
    return t[0], t[1], float(kappa[0]), float(kappa[1])


def turn_angle(t_in: np.ndarray, t_out: np.ndarray) -> float:
    """Signed turn [rad] from tangent ``t_in`` to ``t_out`` (left positive)."""
    return math.atan2(t_in[0] * t_out[1] - t_in[1] * t_out[0], float(np.dot(t_in, t_out)))


def junctions(path: Path) -> dict[str, np.ndarray]:
    """The junctions of ``path`` as driven (its transformation and direction applied).

    Returns ``{"s", "angle", "dkappa", "normal", "index"}``: arc length [m] of each
    junction in one lap (0 for a closed path's end joining its start), the tangent's turn
    there [rad, unsigned], the curvature jump [1/m], the unit normal after it and the
    junction's index in the segments' order (junction i joins segment i and i + 1).
    """
    segs = path.segments
    n = len(segs)
    starts = path.starts
    m = np.asarray(path.matrix).reshape(2, 2)
    count = n if path.closed else n - 1
    rows = []
    for i in range(count):
        _, t_in, _, k_in = _tangents(segs[i])
        t_out, _, k_out, _ = _tangents(segs[(i + 1) % n])
        t_in, t_out = m @ t_in, m @ t_out
        pos = starts[i + 1] if i + 1 < n else 0.0
        if path.backwards:
            t_in, t_out, k_in, k_out = -t_out, -t_in, -k_out, -k_in
            pos = (starts[-1] - pos) % starts[-1] if starts[-1] > 0 else 0.0
        angle = abs(turn_angle(t_in, t_out))
        rows.append((pos * path.scale, angle, abs(k_out - k_in) / path.scale,
                     -t_out[1], t_out[0], i))
    if not rows:
        return {"s": np.zeros(0), "angle": np.zeros(0), "dkappa": np.zeros(0),
                "normal": np.zeros((0, 2)), "index": np.zeros(0, int)}
    a = np.array(sorted(rows))
    return {"s": a[:, 0], "angle": a[:, 1], "dkappa": a[:, 2], "normal": a[:, 3:5],
            "index": a[:, 5].astype(int)}


def motion_of(path: Path, laps: int, feeds: float | Sequence[float],
              stop_after: Mapping[int, float] | None = None) -> Motion:
    """The :class:`~trajectory.limited.Motion` of ``laps`` laps of ``path``: the feed of
    each segment (one for all, or one per segment in the segments' order), a stop at
    every corner (the corner rule, module docstring) and at the junctions of
    ``stop_after`` (junction index -> dwell seconds)."""
    n = len(path.segments)
    per_segment = np.broadcast_to(np.asarray(feeds, float), (n,))
    stop_after = dict(stop_after or {})
    lap = path.length
    j = junctions(path)
    corner = (j["angle"] > CORNER_ANGLE) | np.isin(j["index"], list(stop_after))
    dwell = np.array([stop_after.get(int(i), 0.0) for i in j["index"]])
    kink = kinks(path)
    positions, stops, dwells, jump_s, jump_k, jump_n = [], [], [], [], [], []
    for k in range(laps):
        s = j["s"] + k * lap
        if path.closed:
            s = np.where(j["s"] == 0.0, k * lap, s)
        inner = (s > 0.0) & (s < laps * lap)
        positions.append(s[inner])
        stops.append(np.r_[s[inner & corner], kink + k * lap])
        dwells.append(np.r_[dwell[inner & corner], np.zeros(len(kink))])
        smooth = inner & ~corner & (j["dkappa"] > 1e-6 / lap)
        jump_s.append(s[smooth])
        jump_k.append(j["dkappa"][smooth])
        jump_n.append(j["normal"][smooth])
    breaks = np.unique(np.concatenate([[0.0, laps * lap], *positions]))
    mid = 0.5 * (breaks[:-1] + breaks[1:]) % lap / path.scale
    raw = path.starts[-1] - mid if path.backwards else mid
    seg = np.clip(np.searchsorted(path.starts, raw, side="right") - 1, 0, n - 1)
    s_stop = np.concatenate(stops)
    order = np.argsort(s_stop)
    s_jump = np.concatenate(jump_s)
    jorder = np.argsort(s_jump)
    return Motion(length=laps * lap, breaks=breaks, feeds=per_segment[seg],
                  jumps=(s_jump[jorder], np.concatenate(jump_k)[jorder],
                         np.concatenate(jump_n)[jorder]),
                  stops=s_stop[order], dwells=np.concatenate(dwells)[order])


def kinks(path: Path) -> np.ndarray:
    """Arc lengths [m, one lap, as driven] of the kinks of ``path``'s curves: where the
    tangent turns by more than :data:`~trajectory.limited.TURN_STEP` within less than
    :data:`KINK_LENGTH` (found by bisecting where the tangent turns)."""
    from trajectory.limited import TURN_STEP
    from trajectory.path import Curve

    found = []
    starts = path.starts
    least = KINK_LENGTH / path.scale
    for i, seg in enumerate(path.segments):
        if not isinstance(seg, Curve):
            continue
        grid = np.linspace(0.0, seg.length, 2049)
        tangent = seg.local(grid)[1]
        for _ in range(80):
            cross = tangent[:-1, 0] * tangent[1:, 1] - tangent[:-1, 1] * tangent[1:, 0]
            turn = np.abs(np.arctan2(cross, np.sum(tangent[:-1] * tangent[1:], axis=1)))
            split = (turn > TURN_STEP) & (np.diff(grid) > least)
            if not split.any():
                break
            mid = 0.5 * (grid[:-1] + grid[1:])[split]
            order = np.argsort(np.concatenate([grid, mid]), kind="stable")
            grid = np.concatenate([grid, mid])[order]
            tangent = np.concatenate([tangent, seg.local(mid)[1]])[order]
        cross = tangent[:-1, 0] * tangent[1:, 1] - tangent[:-1, 1] * tangent[1:, 0]
        turn = np.abs(np.arctan2(cross, np.sum(tangent[:-1] * tangent[1:], axis=1)))
        sharp = np.flatnonzero((turn > TURN_STEP) & (np.diff(grid) <= least))
        if len(sharp):  # adjacent sharp intervals are one kink: its middle
            groups = np.split(sharp, np.flatnonzero(np.diff(sharp) > 1) + 1)
            found.extend(starts[i] + 0.5 * (grid[g[0]] + grid[g[-1] + 1]) for g in groups)
    s = np.asarray(found, float)
    s = s[(s > least) & (s < starts[-1] - least)]  # at the start or end: a stop already
    if path.backwards:
        s = starts[-1] - s
    return np.sort(s * path.scale)


def fillet(line_in: Line, line_out: Line, tolerance: float) -> tuple[Line, Arc, Line, float]:
    """The two lines meeting at a corner, trimmed, and the circular fillet between them
    whose deviation from the corner is at most ``tolerance`` [m] (module docstring).

    Returns the trimmed lines, the fillet and its deviation :math:`\\delta` from the
    corner [m]. ``line_out`` is trimmed at its start and ``line_in`` at its end, by at
    most half of each.
    """
    p = np.asarray(line_in.b, float)
    t1 = (p - np.asarray(line_in.a)) / line_in.length
    t2 = (np.asarray(line_out.b) - p) / line_out.length
    turn = turn_angle(t1, t2)
    theta = abs(turn)
    half = 0.5 * theta
    r = tolerance / (1.0 / math.cos(half) - 1.0)
    tangent_length = r * math.tan(half)
    room = 0.5 * min(line_in.length, line_out.length)
    if tangent_length > room:
        r, tangent_length = room / math.tan(half), room
    u = (t2 - t1) / np.linalg.norm(t2 - t1)
    centre = p + u * r / math.cos(half)
    p1, p2 = p - t1 * tangent_length, p + t2 * tangent_length
    start = math.atan2(p1[1] - centre[1], p1[0] - centre[0])
    arc = Arc(tuple(centre.tolist()), r, start, turn)
    deviation = r * (1.0 / math.cos(half) - 1.0)
    return (Line(line_in.a, tuple(p1.tolist())), arc, Line(tuple(p2.tolist()), line_out.b),
            deviation)


def blend_path(path: Path, tolerances: Mapping[int, float], feeds: Sequence[float]
               ) -> tuple[Path, list[float], dict[int, int]]:
    """``path`` with each corner of ``tolerances`` (junction index -> tolerance [m] in the
    path's world units) between two lines replaced by its :func:`fillet`.

    Returns the blended path, the feed of each of its segments (a fillet takes the
    smaller of its neighbours') and, for each junction of ``path``, the index of the
    blended path's junction that ends the same programmed segment.
    """
    segs = list(path.segments)
    n = len(segs)
    j = junctions(replace(path, backwards=False))
    angle = dict(zip(j["index"].tolist(), j["angle"].tolist(), strict=True))
    fillets: dict[int, Arc] = {}
    for i, tol in sorted(tolerances.items()):
        k = (i + 1) % n
        if angle.get(i, 0.0) <= CORNER_ANGLE or not (
                isinstance(segs[i], Line) and isinstance(segs[k], Line)):
            continue
        if abs(angle[i]) >= math.pi - 1e-9:
            continue  # a reversal: no fillet within a tolerance, it stops
        line_in, arc, line_out, _ = fillet(segs[i], segs[k], tol / path.scale)
        segs[i], segs[k] = line_in, line_out
        fillets[i] = arc
    out, out_feeds, seg_of = [], [], {}
    for i in range(n):
        out.append(segs[i])
        out_feeds.append(feeds[i])
        if i in fillets:
            out.append(fillets[i])
            out_feeds.append(min(feeds[i], feeds[(i + 1) % n]))
        seg_of[i] = len(out) - 1
    return replace(path, segments=tuple(out)), out_feeds, seg_of


def program_reference(path: Path, feeds: Sequence[float], junctions_: Sequence[CornerPolicy],
                      dwells: Mapping[int, float], *, axis_accel: tuple[float, float],
                      axis_jerk: tuple[float, float], sample_time: float, closed: bool,
                      source: str = ""):
    """:func:`plan_program`, sampled exactly into a
    :class:`~trajectory.exact.PathGeneration` (its ``table`` the reference): the
    program's own coordinates (not centred, not scaled)."""
    from trajectory.exact import sample_path

    blended, profile = plan_program(path, feeds, junctions_, dwells, axis_accel=axis_accel,
                                    axis_jerk=axis_jerk, sample_time=sample_time,
                                    closed=closed)
    parameters = {"feeds": list(map(float, feeds)),
                  "junctions": [[p.mode, p.tolerance] for p in junctions_],
                  "dwells": {str(k): float(v) for k, v in dwells.items()},
                  "axis_accel": list(axis_accel), "axis_jerk": list(axis_jerk),
                  "sample_time": sample_time, "closed": closed,
                  "units": {"feeds": "m/s", "junctions": "tolerance m", "dwells": "s",
                            "axis_accel": "m/s2", "axis_jerk": "m/s3", "sample_time": "s"}}
    return sample_path(replace(blended, source=source or path.source), profile, sample_time,
                       parameters, feed_profile="limited")


__all__ = ["CORNER_ANGLE", "STOP", "CornerPolicy", "LimitedProfile", "blend_path", "fillet",
           "junctions", "motion_of", "plan_program", "program_reference", "turn_angle"]
