"""The standard test contours as exact paths: ``NAME[:key=value,...]``.

The contours machine-tool people test a contouring controller on (the ISO 230-4 circle,
squares and diamonds with corners, stars, figure-eights) as analytic curves, arc-length
parametrised (:mod:`trajectory.path`): position, tangent and curvature from the formula.

=================  ==========================================================================
circle             :math:`R(\\cos\\varphi, \\sin\\varphi)`, :math:`\\kappa = 1/R`
rounded-square     a square of side ``side`` with its corners filleted by arcs of ``corner``
diamond            the rounded square turned 45 degrees
star               ``points`` tips on ``outer``, notches on ``inner``, every vertex filleted
                   by an arc of ``tip`` (the tips convex, the notches concave)
figure-eight       lemniscate of Bernoulli :math:`(x^2 + y^2)^2 = a^2 (x^2 - y^2)`,
                   :math:`\\mathbf{f}(u) = a(\\cos u, \\sin u \\cos u)/(1 + \\sin^2 u)`,
                   :math:`\\kappa = 3 |\\mathbf{r}| / a^2`; it crosses itself at the centre by
                   design, so it is marked ``self_intersecting`` and the self-intersection
                   refusal of CAD paths (:meth:`trajectory.path.Path.check`) is not applied
ellipse            :math:`(a\\cos u, b\\sin u)`, :math:`\\kappa = a/b^2` at (a, 0), :math:`b/a^2` at (0, b)
square             a square of side ``side`` with sharp (programmed) corners: four 90 degree
                   tangent discontinuities, the corner planner's test (G61 stop, G64 blend)
circle-diamond-square
                   the NAS 979 / ISO 10791-7 style test part as one path: the square of side
                   ``side`` from the middle of its bottom edge, a lead-in up the y axis to the
                   diamond (a square of side ``diamond`` turned 45 degrees, sharp corners,
                   from its bottom vertex), a lead-in to the circle of ``radius`` (one full
                   turn from its bottom point) and back down the y axis to the start; the
                   lead-ins retrace one another, so it is marked ``self_intersecting`` like
                   the figure-eight
=================  ==========================================================================

Values in a spec are in mm and degrees (the user's edge); :func:`standard_path` returns a
path in metres. Every shape starts on a straight part or an axis crossing and runs
counter-clockwise (``--direction cw`` or the circle's ``direction=cw`` reverse it).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from trajectory.errors import TrajectoryParameterError
from trajectory.path import Arc, Curve, Line, Path, Segment, chain

#: Unit of each kind of shape parameter, as it is typed, and its factor to SI.
UNITS = {"mm": 1e-3, "deg": math.pi / 180.0, "1": 1.0}


@dataclass(frozen=True)
class ShapeParameter:
    """One ``key=value`` of a shape: default, unit (``mm``, ``deg``, ``1`` for a count) or
    choices, and what it is."""

    key: str
    default: float | str
    unit: str
    description: str
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Shape:
    name: str
    description: str
    parameters: tuple[ShapeParameter, ...]


SHAPES: dict[str, Shape] = {s.name: s for s in (
    Shape("circle", "circle (the ISO 230-4 circular test)", (
        ShapeParameter("radius", 5.0, "mm", "radius"),
        ShapeParameter("start", 0.0, "deg", "start angle from +x"),
        ShapeParameter("direction", "ccw", "", "sense of travel", ("ccw", "cw")))),
    Shape("rounded-square", "square with filleted corners", (
        ShapeParameter("side", 10.0, "mm", "side length"),
        ShapeParameter("corner", 0.5, "mm", "corner radius (0 < corner <= side/2)"))),
    Shape("diamond", "the rounded square turned 45 degrees", (
        ShapeParameter("side", 7.0, "mm", "side length"),
        ShapeParameter("corner", 0.5, "mm", "corner radius (0 < corner <= side/2)"))),
    Shape("star", "star with rounded tips and notches", (
        ShapeParameter("points", 5, "1", "number of tips (>= 3)"),
        ShapeParameter("outer", 5.0, "mm", "radius of the tips"),
        ShapeParameter("inner", 2.0, "mm", "radius of the notches (< outer)"),
        ShapeParameter("tip", 0.2, "mm", "fillet radius of every tip and notch"))),
    Shape("figure-eight", "lemniscate of Bernoulli (crosses itself at the centre)", (
        ShapeParameter("a", 5.0, "mm", "half width (centre to each end)"),)),
    Shape("ellipse", "ellipse", (
        ShapeParameter("a", 5.0, "mm", "semi-axis along x"),
        ShapeParameter("b", 3.0, "mm", "semi-axis along y"))),
    Shape("square", "square with sharp (programmed) corners", (
        ShapeParameter("side", 10.0, "mm", "side length"),)),
    Shape("circle-diamond-square", "NAS 979 / ISO 10791-7 style test part: a square, a "
          "diamond and a circle inside, one path", (
        ShapeParameter("side", 10.0, "mm", "side of the square"),
        ShapeParameter("diamond", 7.0, "mm", "side of the diamond (diagonal < side)"),
        ShapeParameter("radius", 2.0, "mm", "radius of the circle (< diamond/2)"))),
)}


def parse_standard(spec: str) -> tuple[str, dict[str, float | str]]:
    """``"star:points=6,tip=0.1"`` -> ``("star", {"points": 6, "outer": 0.005, ...})`` (SI).

    Every parameter the spec leaves out takes its default; lengths come back in m,
    angles in rad.

    Raises
    ------
    TrajectoryParameterError
        Unknown shape or key, a key given twice, a value that is not a number (or not one
        of the choices), out of range; ``parameter`` is ``"standard"``.
    """
    text = str(spec).strip()
    name, _, rest = text.partition(":")
    name = name.strip()
    if name not in SHAPES:
        raise _bad(f"unknown shape {name!r} in {text!r}; expected one of {', '.join(SHAPES)}")
    shape = SHAPES[name]
    known = {p.key: p for p in shape.parameters}
    given: dict[str, str] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))) if rest.strip() else ():
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not value:
            raise _bad(f"{item!r} in {text!r} is not key=value")
        if key not in known:
            raise _bad(f"{name} has no parameter {key!r}; expected one of {', '.join(known)}")
        if key in given:
            raise _bad(f"{key} is given twice in {text!r}")
        given[key] = value
    if rest.strip() == "" and text.endswith(":"):
        raise _bad(f"{text!r} has nothing after ':'; expected key=value,...")
    out: dict[str, float | str] = {}
    for p in shape.parameters:
        raw = given.get(p.key)
        if p.choices:
            value = p.default if raw is None else raw
            if value not in p.choices:
                raise _bad(f"{name}: {p.key} must be one of {', '.join(p.choices)}, got {raw!r}")
            out[p.key] = value
            continue
        if raw is None:
            number = float(p.default)
        else:
            try:
                number = float(raw)
            except ValueError:
                raise _bad(f"{name}: {p.key} must be a number in {p.unit}, got {raw!r}") from None
        if not math.isfinite(number):
            raise _bad(f"{name}: {p.key} must be a finite number in {p.unit}, got {raw!r}")
        if p.unit == "1":
            if number != int(number):
                raise _bad(f"{name}: {p.key} must be an integer, got {raw!r}")
            out[p.key] = int(number)
        else:
            out[p.key] = number * UNITS[p.unit]
    _check_ranges(name, out)
    return name, out


def _bad(message: str) -> TrajectoryParameterError:
    return TrajectoryParameterError(message, parameter="standard", requirement=message)


def _check_ranges(name: str, v: dict) -> None:
    for key, value in v.items():
        if key not in ("start", "direction") and not value > 0:
            raise _bad(f"{name}: {key} must be > 0, got {value!r}")
    if name in ("rounded-square", "diamond") and not v["corner"] <= 0.5 * v["side"]:
        raise _bad(f"{name}: corner ({v['corner'] * 1e3:g} mm) must be at most side/2 "
                   f"({v['side'] * 0.5e3:g} mm)")
    if name == "circle-diamond-square":
        if not v["diamond"] * math.sqrt(2.0) < v["side"]:
            raise _bad(f"{name}: the diamond's diagonal ({v['diamond'] * math.sqrt(2) * 1e3:g} mm)"
                       f" must be less than side ({v['side'] * 1e3:g} mm)")
        if not v["radius"] < 0.5 * v["diamond"]:
            raise _bad(f"{name}: radius ({v['radius'] * 1e3:g} mm) must be less than "
                       f"diamond/2 ({v['diamond'] * 0.5e3:g} mm)")
    if name == "star":
        if v["points"] < 3:
            raise _bad(f"star: points must be >= 3, got {v['points']}")
        if not v["inner"] < v["outer"]:
            raise _bad(f"star: inner ({v['inner'] * 1e3:g} mm) must be less than outer "
                       f"({v['outer'] * 1e3:g} mm)")


def filleted_polygon(vertices: np.ndarray, radius: float, source: str) -> list[Segment]:
    """Lines and arcs of the closed polygon ``vertices`` (counter-clockwise) with every
    corner rounded by an arc of ``radius`` tangent to both edges, starting at the middle
    of the first edge (from vertex 0 to vertex 1).

    A corner turning by :math:`\\theta` loses :math:`r\\tan(|\\theta|/2)` of each edge; a
    radius too large for an edge is refused.
    """
    v = np.asarray(vertices, float)
    n = len(v)
    arcs: list[tuple[np.ndarray, np.ndarray, Arc]] = []
    for i in range(n):
        d_in = v[i] - v[i - 1]
        d_out = v[(i + 1) % n] - v[i]
        d_in /= np.hypot(*d_in)
        d_out /= np.hypot(*d_out)
        theta = math.atan2(d_in[0] * d_out[1] - d_in[1] * d_out[0], float(d_in @ d_out))
        cut = radius * math.tan(abs(theta) / 2.0)
        p1, p2 = v[i] - cut * d_in, v[i] + cut * d_out
        left = np.array([-d_in[1], d_in[0]])
        centre = p1 + math.copysign(radius, theta) * left
        start = math.atan2(p1[1] - centre[1], p1[0] - centre[0])
        arcs.append((p1, p2, Arc(tuple(centre), radius, start, theta)))
    segments: list[Segment] = []
    for i in range(n):
        a = arcs[i][1]
        b = arcs[(i + 1) % n][0]
        if (b - a) @ (v[(i + 1) % n] - v[i]) < -1e-12 * radius:
            raise _bad(f"{source}: the fillet radius {radius * 1e3:g} mm is too large for "
                       "the edges")
        segments.append(Line(tuple(a), tuple(b)))
        segments.append(arcs[(i + 1) % n][2])
    first = segments.pop(0)
    mid = tuple(0.5 * (np.asarray(first.a) + np.asarray(first.b)))
    return [Line(mid, first.b), *segments, Line(first.a, mid)]


def standard_path(spec: str) -> tuple[Path, str | None]:
    """The exact path of a standard contour, in metres, centred at the origin.

    Returns
    -------
    path : Path
    direction : str or None
        ``"cw"``/``"ccw"`` when the spec says (the circle's ``direction``), else None.
    """
    name, v = parse_standard(spec)
    source = f"--standard {spec}"
    direction = None
    if name == "circle":
        r = v["radius"]
        start = float(v["start"])
        segments: list[Segment] = [Arc((0.0, 0.0), r, start, 2.0 * math.pi)]
        direction = str(v["direction"])
    elif name in ("rounded-square", "diamond"):
        h = 0.5 * v["side"]
        square = np.array([[h, -h], [h, h], [-h, h], [-h, -h]])
        segments = filleted_polygon(square, v["corner"], source)
    elif name == "star":
        k = int(v["points"])
        angles = math.pi / 2 + np.arange(2 * k) * math.pi / k
        radii = np.where(np.arange(2 * k) % 2 == 0, v["outer"], v["inner"])
        star = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        segments = filleted_polygon(star, v["tip"], source)
    elif name == "figure-eight":
        segments = [lemniscate(v["a"])]
    elif name == "square":
        segments = sharp_polygon(_square(0.5 * v["side"]))
    elif name == "circle-diamond-square":
        segments = circle_diamond_square(v["side"], v["diamond"], v["radius"])
    else:  # ellipse
        segments = [ellipse(v["a"], v["b"])]
    path = chain(segments, source,
                 self_intersecting=name in ("figure-eight", "circle-diamond-square"))
    if name == "diamond":
        path = path.rotated(math.pi / 4)
    return (path if name in ("circle", *EXACT_ORIGIN) else path.centred()), direction


#: Shapes built about the origin exactly: not re-centred by their sampled bounding box, so
#: their G-code has round coordinates.
EXACT_ORIGIN = ("square", "circle-diamond-square")


def _square(h: float) -> np.ndarray:
    """The vertices of the square of half side ``h`` about the origin, counter-clockwise
    from the bottom-right."""
    return np.array([[h, -h], [h, h], [-h, h], [-h, -h]])


def sharp_polygon(vertices: np.ndarray) -> list[Segment]:
    """The lines of the closed polygon ``vertices`` with sharp corners, from the middle of
    the edge from the last vertex to the first, round to it."""
    v = np.asarray(vertices, float)
    mid = 0.5 * (v[-1] + v[0])
    return polyline([mid, *v, mid])


def polyline(points) -> list[Segment]:
    """The lines from each point to the next."""
    return [Line(tuple(map(float, a)), tuple(map(float, b))) for a, b in itertools.pairwise(points)]


def circle_diamond_square(side: float, diamond: float, radius: float) -> list[Segment]:
    """The circle-diamond-square test part (module table) as one closed chain of lines and
    one full arc, about the origin, counter-clockwise.

    From :math:`(0, -s/2)`: the square; up to the diamond's bottom vertex
    :math:`(0, -d/\\sqrt 2)`; the diamond (vertices on the axes); up to
    :math:`(0, -R)`; the circle once round; back down to the start. Length
    :math:`4s + 4d + 2\\pi R + 2(s/2 - R)`.
    """
    h, d = 0.5 * side, diamond / math.sqrt(2.0)
    square = sharp_polygon(_square(h))
    rhombus = np.array([[d, 0.0], [0.0, d], [-d, 0.0], [0.0, -d]])
    return [*square, Line((0.0, -h), (0.0, -d)), *polyline([(0.0, -d), *rhombus]),
            Line((0.0, -d), (0.0, -radius)), Arc((0.0, 0.0), radius, -0.5 * math.pi, 2.0 * math.pi),
            Line((0.0, -radius), (0.0, -h))]


def ellipse(a: float, b: float) -> Curve:
    """The ellipse :math:`(a\\cos u, b\\sin u)`, from (a, 0), counter-clockwise."""
    return Curve(
        f=lambda u: np.column_stack([a * np.cos(u), b * np.sin(u)]),
        df=lambda u: np.column_stack([-a * np.sin(u), b * np.cos(u)]),
        ddf=lambda u: np.column_stack([-a * np.cos(u), -b * np.sin(u)]),
        breaks=tuple(np.linspace(0.0, 2.0 * math.pi, 5)),
    )


def lemniscate(a: float) -> Curve:
    """Bernoulli's lemniscate :math:`a(\\cos u, \\sin u\\cos u)/(1 + \\sin^2 u)`, from (a, 0)
    up round the right lobe (counter-clockwise), through the centre, round the left."""

    def parts(u):
        g = np.column_stack([a * np.cos(u), 0.5 * a * np.sin(2 * u)])
        dg = np.column_stack([-a * np.sin(u), a * np.cos(2 * u)])
        ddg = np.column_stack([-a * np.cos(u), -2.0 * a * np.sin(2 * u)])
        d = (1.0 + np.sin(u) ** 2)[:, None]
        dd = np.sin(2 * u)[:, None]
        ddd = 2.0 * np.cos(2 * u)[:, None]
        return g, dg, ddg, d, dd, ddd

    def f(u):
        g, _, _, d, _, _ = parts(u)
        return g / d

    def df(u):
        g, dg, _, d, dd, _ = parts(u)
        return (dg * d - g * dd) / d**2

    def ddf(u):
        g, dg, ddg, d, dd, ddd = parts(u)
        return (ddg * d - g * ddd) / d**2 - 2.0 * dd * (dg * d - g * dd) / d**3

    return Curve(f=f, df=df, ddf=ddf, breaks=tuple(np.linspace(0.0, 2.0 * math.pi, 5)))


def describe() -> list[dict]:
    """The shapes and their parameters (what ``contouring shapes`` prints)."""
    return [{"name": s.name, "description": s.description,
             "parameters": [{"key": p.key, "default": p.default, "unit": p.unit,
                             "description": p.description, "choices": list(p.choices)}
                            for p in s.parameters]} for s in SHAPES.values()]
