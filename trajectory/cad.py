"""CAD paths: an SVG path, a DXF contour, a CSV of points, as exact paths in metres.

- **SVG** (svgpathtools): every ``<path>`` (and shape element) of the file with its
  transforms applied; lines, circular arcs exactly (:class:`~trajectory.path.Arc`),
  elliptic arcs and quadratic and cubic Beziers as :class:`~trajectory.path.Curve`.
  Units: the root's ``width``/``height`` with a unit and its ``viewBox`` give mm per user
  unit; without them a user unit is a CSS pixel, 25.4/96 mm. SVG's y axis points down:
  the path is mirrored to y up.
- **DXF** (ezdxf, :mod:`trajectory.dxf`): LWPOLYLINE and POLYLINE (with bulges: arcs),
  CIRCLE, ELLIPSE, SPLINE, and chains of LINE and ARC entities joined end to end.
- **CSV of points**: a header naming the columns and their unit, ``x [mm], y [mm]`` (or
  ``x_mm,y_mm``; m, mm, um or in), then one point a line (a UTF-8 byte-order mark is
  accepted); closed (last point = first) or not, the points are joined by a periodic
  cubic spline in chord length (scipy).

A drawing with several contours is read alike in SVG and DXF (:func:`pick`): the closed
ones are the candidates (every one with ``open_path``), the longest is taken and a note
names it and the others. One gap tolerance, :data:`GAP_TOLERANCE` (0.1 um), decides for
both whether pieces join and whether a contour is closed. A DXF contour whose z varies is
refused (not planar), one at a constant z other than 0 is taken with a note.

Every path is checked (:meth:`trajectory.path.Path.check`): a gap, an open path (unless
``open_path``) or a path crossing itself is refused with where it happens, in mm. Whether
``size`` (``--size-mm``) or the drawing's units set the scale is decided by the caller:
``size`` wins when given.
"""

from __future__ import annotations

import csv
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from trajectory.defaults import DRAWING_SUFFIXES
from trajectory.errors import ShapeError, TrajectoryWarning
from trajectory.path import Arc, Curve, Line, Path, Segment, chain

#: Millimetres per unit of a length unit as drawings name them.
MM_PER = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "um": 1e-3, "in": 25.4, "px": 25.4 / 96.0,
          "pt": 25.4 / 72.0, "pc": 25.4 / 6.0, "": 25.4 / 96.0}
#: The one gap tolerance of drawings [m]: pieces closer than this join, a contour whose
#: end is this close to its start is closed (SVG and DXF alike).
GAP_TOLERANCE = 1e-7


def read_path(file: str | FilePath, *, open_path: bool = False) -> Path:
    """The checked path of an SVG, DXF or CSV file, in metres, as the drawing gives it.

    ``open_path``: an SVG or DXF contour may be open (driven once, end to end).
    """
    file = FilePath(file)
    suffix = file.suffix.lower()
    if not file.is_file():
        raise ShapeError(f"{file}: no such file")
    if suffix == ".csv":
        return read_points(file).check(GAP_TOLERANCE)
    reader = {".svg": read_svg, ".dxf": read_dxf}.get(suffix)
    if reader is None:
        raise ShapeError(f"{file}: expected a drawing ending in {', '.join(DRAWING_SUFFIXES)}")
    return reader(file, open_path=open_path).check(GAP_TOLERANCE)


@dataclass
class Candidate:
    """One contour of a drawing: its name for messages, its segments [m], its z values [m]."""

    name: str
    segments: list[Segment]
    z: tuple[float, ...] = (0.0,)


def contour_length(segments: list[Segment]) -> float:
    return float(sum(s.length for s in segments))


def end_gap(segments: list[Segment]) -> float:
    """Distance [m] from the end of a chain of segments to its start."""
    return float(np.hypot(*(segments[-1].ends()[1] - segments[0].ends()[0])))


def pick(candidates: list[Candidate], source: str, open_path: bool,
         y_down: bool = False) -> Candidate:
    """The contour of a drawing among ``candidates`` (``.name``, ``.segments`` [m], ``.z``
    [m]): the closed ones (every one with ``open_path``), the longest; a note names it and
    the others; a non-planar one refused. ``y_down``: the segments are in SVG's frame
    (points in messages are given y up, as the path will be).

    Raises
    ------
    ShapeError
        No closed contour (naming the longest open one and its gap), or the one taken is
        not planar.
    """
    closed = [c for c in candidates if end_gap(c.segments) <= GAP_TOLERANCE]
    usable = candidates if open_path else closed
    if not usable:
        worst = max(candidates, key=lambda c: contour_length(c.segments))
        flip = np.array([1.0, -1.0 if y_down else 1.0])
        a, b = worst.segments[0].ends()[0] * flip, worst.segments[-1].ends()[1] * flip
        raise ShapeError(f"{source}: no closed contour: {worst.name} "
                         f"({contour_length(worst.segments) * 1e3:.4g} mm) is open: it ends at "
                         f"{_mm_point(b)}, {end_gap(worst.segments) * 1e3:.4g} mm from its start "
                         f"{_mm_point(a)} (gap tolerance {GAP_TOLERANCE * 1e6:g} um); pass "
                         "open_path to drive an open path", parameters=("open_path",))
    best = max(usable, key=lambda c: contour_length(c.segments))
    if len(usable) > 1:
        others = ", ".join(f"{c.name} ({contour_length(c.segments) * 1e3:.4g} mm)"
                           for c in usable if c is not best)
        warnings.warn(f"{source}: {len(usable)} {'contours' if open_path else 'closed contours'}"
                      f"; the longest, {best.name} ({contour_length(best.segments) * 1e3:.4g} mm),"
                      f" is taken; the others: {others}", TrajectoryWarning, stacklevel=4)
    z = np.asarray(best.z, float)
    if not np.all(np.isfinite(z)) or np.ptp(z) > GAP_TOLERANCE:
        raise ShapeError(f"{source}: {best.name} is not planar: z from {np.nanmin(z) * 1e3:.4g} to "
                         f"{np.nanmax(z) * 1e3:.4g} mm; expected a contour in one XY plane")
    if abs(z[0]) > GAP_TOLERANCE:
        warnings.warn(f"{source}: {best.name} lies at z = {z[0] * 1e3:.4g} mm; taken in the XY "
                      "plane", TrajectoryWarning, stacklevel=4)
    return best


def _mm_point(p) -> str:
    return f"({p[0] * 1e3:.4g}, {p[1] * 1e3:.4g}) mm"


def scaled_segment(seg: Segment, k: float) -> Segment:
    """A segment in drawing units -> metres (``k`` m per unit)."""
    if isinstance(seg, Line):
        return Line((seg.a[0] * k, seg.a[1] * k), (seg.b[0] * k, seg.b[1] * k))
    if isinstance(seg, Arc):
        return Arc((seg.center[0] * k, seg.center[1] * k), seg.radius * k, seg.start, seg.sweep)
    return Curve(f=lambda w: k * seg.f(w), df=lambda w: k * seg.df(w), ddf=lambda w: k * seg.ddf(w),
                 breaks=seg.breaks)


def _curve01(f, df, ddf, breaks=(0.0, 1.0)) -> Curve:
    return Curve(f=f, df=df, ddf=ddf, breaks=tuple(breaks))


def bezier(points: np.ndarray) -> Curve:
    """The Bezier curve of control points ``points`` ``(n + 1, 2)``, w in [0, 1]."""
    p = np.asarray(points, float)

    def bernstein(ctrl: np.ndarray, w: np.ndarray) -> np.ndarray:
        n = len(ctrl) - 1
        if n < 0:
            return np.zeros((len(w), 2))
        k = np.arange(n + 1)
        coeff = np.array([math.comb(n, i) for i in k], float)
        basis = coeff * w[:, None] ** k * (1.0 - w[:, None]) ** (n - k)
        return basis @ ctrl

    d1 = (len(p) - 1) * np.diff(p, axis=0)
    d2 = (len(p) - 2) * np.diff(d1, axis=0) if len(p) > 2 else np.zeros((1, 2))
    return _curve01(lambda w: bernstein(p, np.asarray(w, float)),
                    lambda w: bernstein(d1, np.asarray(w, float)),
                    lambda w: bernstein(d2, np.asarray(w, float)) if len(p) > 2
                    else np.zeros((len(np.atleast_1d(w)), 2)))


def elliptic_arc(center: complex, rx: float, ry: float, phi: float, theta: float,
                 delta: float) -> Curve:
    """The elliptic arc :math:`c + R(\\phi)(r_x\\cos u, r_y\\sin u)`, u from theta through delta."""
    c, s = math.cos(phi), math.sin(phi)
    m = np.array([[c, -s], [s, c]])
    c0 = np.array([center.real, center.imag])

    def at(w, order):
        u = theta + delta * np.asarray(w, float)
        base = [(np.cos(u), np.sin(u)), (-np.sin(u), np.cos(u)), (-np.cos(u), -np.sin(u))][order]
        local = np.column_stack([rx * base[0], ry * base[1]]) * delta**order
        return local @ m.T + (c0 if order == 0 else 0.0)

    return _curve01(lambda w: at(w, 0), lambda w: at(w, 1), lambda w: at(w, 2))


def _svg_scale(attributes: dict, source: str) -> float:
    """mm per user unit: the root's ``width`` (with its unit) over the ``viewBox`` width;
    without both (or with a width in %), a user unit is a CSS pixel."""
    width = str(attributes.get("width", "")).strip()
    view = str(attributes.get("viewBox", "")).replace(",", " ").split()
    match = re.fullmatch(r"([0-9.eE+-]+)\s*([a-z%]*)", width)
    if not (match and match.group(2) != "%" and len(view) == 4):
        return MM_PER["px"]
    unit = match.group(2)
    try:
        view_width, number = float(view[2]), float(match.group(1))
    except ValueError:
        raise ShapeError(f"{source}: width {width!r} or viewBox {' '.join(view)!r} is not a "
                         "number") from None
    if unit not in MM_PER:
        raise ShapeError(f"{source}: width {width!r} has the unknown unit {unit!r}; expected "
                         f"one of {', '.join(u for u in MM_PER if u)}")
    if not view_width > 0:
        raise ShapeError(f"{source}: viewBox {' '.join(view)!r} has no positive width")
    return number * MM_PER[unit] / view_width


def read_svg(file: str | FilePath, *, open_path: bool = False) -> Path:
    """The contour of an SVG file (module docstring, :func:`pick`), in metres, y up."""
    import svgpathtools

    source = str(file)
    try:
        doc = svgpathtools.Document(source)
        paths = doc.paths()
        root = doc.tree.getroot().attrib
    except Exception as exc:  # svgpathtools raises anything for a broken file
        raise ShapeError(f"{source}: cannot read the SVG ({exc})") from None
    paths = [p for p in paths if len(p) and p.length() > 0]
    if not paths:
        raise ShapeError(f"{source}: no path in the SVG")
    k = _svg_scale(root, source) * 1e-3
    candidates = [Candidate(f"path {i + 1} of {len(paths)}", [scaled_segment(s, k) for s in
                                                                _svg_segments(svg)])
                  for i, svg in enumerate(paths)]
    best = pick(candidates, source, open_path, y_down=True)
    return chain(best.segments, source, closed=end_gap(best.segments) <= GAP_TOLERANCE).mirrored()


def _svg_segments(svg) -> list[Segment]:
    """The exact segments of one svgpathtools path, in user units."""
    import svgpathtools

    segments: list[Segment] = []
    for seg in svg:
        a, b = seg.start, seg.end
        if isinstance(seg, svgpathtools.Line):
            if abs(b - a) > 0:
                segments.append(Line((a.real, a.imag), (b.real, b.imag)))
        elif isinstance(seg, svgpathtools.Arc):
            rx, ry = abs(seg.radius.real), abs(seg.radius.imag)
            delta = math.radians(seg.delta)
            if abs(rx - ry) <= 1e-12 * max(rx, ry):
                c = seg.center
                segments.append(Arc((c.real, c.imag), rx, math.atan2(a.imag - c.imag, a.real - c.real),
                                    delta))
            else:
                segments.append(elliptic_arc(seg.center, rx, ry, math.radians(seg.rotation),
                                             math.radians(seg.theta), delta))
        else:  # QuadraticBezier, CubicBezier
            ctrl = np.array([[z.real, z.imag] for z in seg.bpoints()])
            segments.append(bezier(ctrl))
    return segments


def bulge_segment(p1: np.ndarray, p2: np.ndarray, bulge: float) -> Segment:
    """LWPOLYLINE segment: a line (bulge 0) or the arc of included angle 4 atan(bulge)."""
    if bulge == 0.0:
        return Line(tuple(p1), tuple(p2))
    theta = 4.0 * math.atan(bulge)
    chord = p2 - p1
    c = float(np.hypot(*chord))
    left = np.array([-chord[1], chord[0]]) / c
    centre = 0.5 * (p1 + p2) + left * (0.5 * c / math.tan(0.5 * theta))
    radius = 0.5 * c / abs(math.sin(0.5 * theta))
    return Arc(tuple(centre), radius, math.atan2(p1[1] - centre[1], p1[0] - centre[0]), theta)


def reverse_segment(seg: Segment) -> Segment:
    """The same segment from its end to its start."""
    if isinstance(seg, Line):
        return Line(seg.b, seg.a)
    if isinstance(seg, Arc):
        return Arc(seg.center, seg.radius, seg.start + seg.sweep, -seg.sweep)
    lo, hi = seg.breaks[0], seg.breaks[-1]
    return Curve(f=lambda w: seg.f(lo + hi - np.asarray(w)), df=lambda w: -seg.df(lo + hi - np.asarray(w)),
                 ddf=lambda w: seg.ddf(lo + hi - np.asarray(w)),
                 breaks=tuple(lo + hi - np.asarray(seg.breaks[::-1])))


def bspline_curve(knots, control, degree: int) -> Curve:
    from scipy.interpolate import BSpline

    t = np.asarray(knots, float)
    spline = BSpline(t, np.asarray(control, float)[:, :2], degree)
    lo, hi = t[degree], t[len(t) - degree - 1]
    breaks = np.unique(t[(t >= lo) & (t <= hi)])
    return Curve(f=lambda u: spline(u), df=lambda u: spline(u, 1), ddf=lambda u: spline(u, 2),
                 breaks=tuple(breaks))


def read_dxf(file: str | FilePath, *, open_path: bool = False) -> Path:
    """The contour of a DXF drawing (module docstring, :mod:`trajectory.dxf`, :func:`pick`),
    in metres."""
    from trajectory.dxf import read_dxf_candidates

    source = str(file)
    best = pick(read_dxf_candidates(file, GAP_TOLERANCE), source, open_path)
    return chain(best.segments, source, closed=end_gap(best.segments) <= GAP_TOLERANCE)


#: A CSV header cell: ``x [mm]``, ``x (mm)``, ``x_mm``.
_HEADER = re.compile(r"\s*([xy])\s*(?:\[\s*(\w+)\s*\]|\(\s*(\w+)\s*\)|_(\w+))\s*", re.IGNORECASE)
POINT_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "in": 0.0254}


def parse_points(text: str, source: str) -> np.ndarray:
    """The points ``(N, 2)`` [m] of a point CSV's text (module docstring).

    Raises
    ------
    ShapeError
        A header without x and y and their unit, a line that is not two numbers (its
        number given), fewer than 4 distinct points, repeated consecutive points.
    """
    rows = list(csv.reader(text.splitlines()))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise ShapeError(f"{source}: empty; expected a header 'x [mm],y [mm]' and points")
    head = [_HEADER.fullmatch(cell) for cell in rows[0]]
    if len(head) != 2 or not all(head) or [h.group(1).lower() for h in head] != ["x", "y"]:
        raise ShapeError(f"{source}: line 1 must name the columns and their unit, e.g. "
                         f"'x [mm],y [mm]' (m, mm, um or in); got {','.join(rows[0])!r}")
    units = {next(g for g in h.groups()[1:] if g) for h in head}
    if len(units) != 1 or (unit := units.pop().lower()) not in POINT_UNITS:
        raise ShapeError(f"{source}: x and y need the same unit, one of "
                         f"{', '.join(POINT_UNITS)}; got {','.join(rows[0])!r}")
    points = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            if len(row) != 2:
                raise ValueError
            x, y = float(row[0]), float(row[1])
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError
        except ValueError:
            raise ShapeError(f"{source}: line {line} is not two finite numbers: "
                             f"{','.join(row)!r}") from None
        points.append((x, y))
    p = np.asarray(points, float).reshape(-1, 2) * POINT_UNITS[unit]
    if len(p) >= 2 and np.array_equal(p[0], p[-1]):
        p = p[:-1]  # closed by repeating the first point
    step = np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)
    if np.any(step == 0):
        line = int(np.flatnonzero(step == 0)[0]) + 3
        raise ShapeError(f"{source}: line {line} repeats the point before it; expected "
                         "distinct consecutive points")
    if len(p) < 4:
        raise ShapeError(f"{source}: {len(p)} distinct points; expected at least 4")
    return p


def points_curve(points: np.ndarray) -> Curve:
    """The closed periodic cubic spline through ``points`` in chord length (scipy)."""
    from scipy.interpolate import CubicSpline

    closed = np.vstack([points, points[:1]])
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    spline = CubicSpline(u, closed, bc_type="periodic", axis=0)
    return Curve(f=lambda w: spline(w), df=lambda w: spline(w, 1), ddf=lambda w: spline(w, 2),
                 breaks=tuple(u))


def read_points(file: str | FilePath) -> Path:
    """The closed spline path of a point CSV (module docstring), in metres."""
    source = str(file)
    try:
        text = FilePath(file).read_text(encoding="utf-8-sig")  # a byte-order mark is no header
    except (OSError, UnicodeDecodeError) as exc:
        raise ShapeError(f"{source}: cannot read ({exc})") from None
    return chain([points_curve(parse_points(text, source))], source)
