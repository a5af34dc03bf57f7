"""DXF drawings (ezdxf): every contour of the modelspace, as exact segments in metres.

The entities read, each a candidate contour (:func:`trajectory.cad.pick` takes one):

- LWPOLYLINE and 2-D POLYLINE, with bulges (arcs exactly); a 3-D POLYLINE whose
  vertices share one z;
- CIRCLE (one full :class:`~trajectory.path.Arc`), ELLIPSE (an elliptic arc, or an arc
  when its axes are equal);
- SPLINE (non-rational B-spline, scipy);
- LINE and ARC entities, joined end to end into chains (each reversed as needed) within
  :data:`trajectory.cad.GAP_TOLERANCE`; a drawing of several chains gives several
  candidates.

Units: ``$INSUNITS`` (inch, mm, cm, m, um); unitless drawings are taken as mm. Only the
XY plane: an entity whose extrusion is not +z is refused; a contour whose z varies is
refused as not planar, one at a constant z other than 0 is taken with a note.
"""

from __future__ import annotations

import math

import numpy as np

from trajectory.cad import (
    Candidate,
    bspline_curve,
    bulge_segment,
    elliptic_arc,
    reverse_segment,
    scaled_segment,
)
from trajectory.errors import ShapeError
from trajectory.path import Arc, Line, Segment

#: DXF $INSUNITS codes: mm per drawing unit (0, unitless: taken as mm).
DXF_UNITS = {0: 1.0, 1: 25.4, 4: 1.0, 5: 10.0, 6: 1000.0, 13: 1e-3}


def read_dxf_candidates(file, gap: float) -> list[Candidate]:
    """Every contour of the DXF ``file`` (module docstring), in metres; ``gap`` [m] joins
    LINE and ARC entities."""
    import ezdxf

    source = str(file)
    try:
        doc = ezdxf.readfile(source)
    except OSError as exc:
        raise ShapeError(f"{source}: cannot read the DXF ({exc})") from None
    except Exception as exc:  # ezdxf raises DXFError, StopIteration, ... on a cut file
        raise ShapeError(f"{source}: cannot read the DXF ({type(exc).__name__}: "
                         f"{exc or 'the file ends early'}); expected a whole DXF file") from None
    code = doc.header.get("$INSUNITS", 0)
    mm = DXF_UNITS.get(int(code)) if isinstance(code, int | float) else None
    if mm is None:
        raise ShapeError(f"{source}: drawing units $INSUNITS = {code} not supported; expected "
                         "inch, mm, cm, m or um")
    k = mm * 1e-3
    out: list[Candidate] = []
    pieces: list[tuple[Segment, str, float]] = []
    for e in doc.modelspace():
        kind = e.dxftype()
        if kind not in ("LWPOLYLINE", "POLYLINE", "CIRCLE", "ELLIPSE", "SPLINE", "LINE", "ARC"):
            continue
        extrusion = tuple(getattr(e.dxf, "extrusion", (0.0, 0.0, 1.0)) or (0.0, 0.0, 1.0))
        if not np.allclose(extrusion, (0.0, 0.0, 1.0)):
            raise ShapeError(f"{source}: {kind} #{e.dxf.handle} lies in a plane with extrusion "
                             f"{tuple(round(v, 6) for v in extrusion)}, not the XY plane")
        name = f"{kind} #{e.dxf.handle}"
        if kind == "LWPOLYLINE":
            pts = [(x, y, b) for x, y, b in e.get_points("xyb")]
            out.append(Candidate(name, _scaled(_bulged(pts, e.closed), k),
                                 (float(e.dxf.elevation) * k,)))
        elif kind == "POLYLINE":
            if not (e.is_2d_polyline or e.is_3d_polyline):
                raise ShapeError(f"{source}: {name} is a mesh, not a contour")
            verts = [(*v.dxf.location.xyz, float(v.dxf.bulge) if e.is_2d_polyline else 0.0)
                     for v in e.vertices]
            z = tuple(float(v[2]) * k for v in verts) if e.is_3d_polyline else (
                float(e.dxf.elevation.z) * k,)
            out.append(Candidate(name, _scaled(_bulged([(x, y, b) for x, y, _, b in verts],
                                                       e.is_closed), k), z))
        elif kind == "CIRCLE":
            c = e.dxf.center
            out.append(Candidate(name, [Arc((c.x * k, c.y * k), float(e.dxf.radius) * k, 0.0,
                                            2.0 * math.pi)], (c.z * k,)))
        elif kind == "ELLIPSE":
            out.append(Candidate(name, [_ellipse(e, k)], (e.dxf.center.z * k,)))
        elif kind == "SPLINE":
            sp = e.construction_tool()
            weights = np.asarray(sp.weights()) if sp.is_rational else np.ones(1)
            if not np.allclose(weights, weights[0]):
                raise ShapeError(f"{source}: {name} is a rational SPLINE (NURBS weights): not "
                                 "supported")
            ctrl = np.array(sp.control_points, float)
            out.append(Candidate(name, [bspline_curve(sp.knots(), ctrl[:, :2] * k, sp.degree)],
                                 tuple(ctrl[:, 2] * k)))
        elif kind == "LINE":
            a, b = e.dxf.start, e.dxf.end
            pieces.append((Line((a.x * k, a.y * k), (b.x * k, b.y * k)), name,
                           a.z * k if a.z == b.z else math.nan))
        else:  # ARC
            c = e.dxf.center
            start = math.radians(e.dxf.start_angle)
            sweep = math.radians(e.dxf.end_angle - e.dxf.start_angle) % (2 * math.pi) or 2 * math.pi
            pieces.append((Arc((c.x * k, c.y * k), float(e.dxf.radius) * k, start, sweep), name,
                           c.z * k))
    out.extend(_chains(pieces, gap))
    out = [c for c in out if c.segments]
    if not out:
        raise ShapeError(f"{source}: no LWPOLYLINE, POLYLINE, CIRCLE, ELLIPSE, SPLINE or "
                         "LINE/ARC contour in the modelspace")
    return out


def _scaled(segments: list[Segment], k: float) -> list[Segment]:
    return [scaled_segment(s, k) for s in segments]


def _bulged(points: list[tuple[float, float, float]], closed: bool) -> list[Segment]:
    """The segments of a polyline's ``(x, y, bulge)`` vertices (zero-length ones left out)."""
    pts = np.array([(x, y) for x, y, _ in points], float)
    n = len(pts)
    last = n if closed else n - 1
    segments = [bulge_segment(pts[i], pts[(i + 1) % n], points[i][2]) for i in range(last)
                if np.any(pts[i] != pts[(i + 1) % n])]
    return segments


def _ellipse(e, k: float) -> Segment:
    """An ELLIPSE entity: :math:`c + \\cos u\\,\\mathbf{a} + \\sin u\\,\\rho\\,\\mathbf{a}_\\perp`,
    ``u`` from ``start_param`` to ``end_param`` (an :class:`Arc` when the ratio is 1)."""
    c, major = e.dxf.center, e.dxf.major_axis
    rx = math.hypot(major.x, major.y) * k
    ry = float(e.dxf.ratio) * rx
    phi = math.atan2(major.y, major.x)
    theta = float(e.dxf.start_param)
    delta = (float(e.dxf.end_param) - theta) % (2 * math.pi) or 2 * math.pi
    if ry == rx:
        return Arc((c.x * k, c.y * k), rx, phi + theta, delta)
    return elliptic_arc(complex(c.x * k, c.y * k), rx, ry, phi, theta, delta)


def _chains(pieces: list[tuple[Segment, str, float]], gap: float) -> list[Candidate]:
    """LINE/ARC entities joined into chains within ``gap`` [m], greedily: each chain grows
    from its end, then from its start, while some entity starts or ends within ``gap``."""
    left = list(range(len(pieces)))
    chains: list[Candidate] = []

    def nearest(tip: np.ndarray, at_end: bool):
        """The entity nearest ``tip`` and whether it must be reversed to follow (at_end) or
        precede the chain there."""
        best, flip, dist = None, False, math.inf
        for j in left:
            a, b = pieces[j][0].ends()
            for end, rev in ((a, False), (b, True)) if at_end else ((b, False), (a, True)):
                d = float(np.hypot(*(end - tip)))
                if d < dist:
                    best, flip, dist = j, rev, d
        return best, flip, dist

    while left:
        first = left.pop(0)
        ordered, z = [pieces[first][0]], [pieces[first][2]]
        for at_end in (True, False):
            while left:
                tip = ordered[-1].ends()[1] if at_end else ordered[0].ends()[0]
                best, flip, dist = nearest(tip, at_end)
                if dist > gap:
                    break
                seg = reverse_segment(pieces[best][0]) if flip else pieces[best][0]
                if at_end:
                    ordered.append(seg)
                else:
                    ordered.insert(0, seg)
                z.append(pieces[best][2])
                left.remove(best)
        chains.append(Candidate(f"a LINE/ARC chain of {len(ordered)} entities (with "
                                f"{pieces[first][1]})", ordered, tuple(z)))
    return chains
