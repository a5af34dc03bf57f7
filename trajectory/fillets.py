"""Blends of a corner within a tolerance: circular fillets (a line and an arc, two arcs) and
the G2 quintic blend of two lines (:func:`g2_blend`).

The fillet of radius r is the circle tangent to both segments on the inner side of the
turn: its centre :math:`C(r)` is where the segments offset by r towards that side meet
(a line shifted by r along its normal; an arc of radius R, centre A, concentric with
radius :math:`R \\mp r`). Its point nearest the corner P lies on CP, so its deviation
from the programmed corner is

.. math::

    \\delta(r) = |C(r) - P| - r,

which is 0 at r = 0 and grows with r; :func:`fillet_any` finds the r with
:math:`\\delta = \\varepsilon` by bisection (to :data:`BISECTION_REL` of the tolerance,
from below: the result never exceeds it). For two lines it is the closed form of
:func:`trajectory.corners.fillet`, :math:`\\delta = r(1/\\cos(\\theta/2) - 1)` (the
tests compare both). Each segment is trimmed by at most half of its length (so the
blends of its two ends never overlap); if the tolerance would need more, r is the
largest that fits and :math:`\\delta < \\varepsilon`.
"""

from __future__ import annotations

import math

import numpy as np

from trajectory.path import Arc, Line, Segment

#: Relative accuracy of the fillet's deviation: within [1 - BISECTION_REL, 1] x tolerance.
BISECTION_REL = 1e-9


def turn_angle(t_in: np.ndarray, t_out: np.ndarray) -> float:
    """Signed turn [rad] from tangent ``t_in`` to ``t_out`` (left positive)."""
    return math.atan2(t_in[0] * t_out[1] - t_in[1] * t_out[0], float(np.dot(t_in, t_out)))


def _ends(seg: Segment) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r, t, _ = seg.local(np.array([0.0, seg.length]))
    return r[0], r[1], t[0], t[1]


def _offset(seg: Segment, side: float, r: float):
    """The segment offset by ``r`` to its ``side`` (+1 left): ``("line", point, direction)``
    or ``("circle", centre, radius)``."""
    if isinstance(seg, Line):
        a, b = np.asarray(seg.a, float), np.asarray(seg.b, float)
        d = (b - a) / seg.length
        return "line", a + side * r * np.array([-d[1], d[0]]), d
    sense = 1.0 if seg.sweep >= 0 else -1.0  # the left normal of a ccw arc points inwards
    return "circle", np.asarray(seg.center, float), seg.radius - side * sense * r


def _meet(one, two, near: np.ndarray) -> np.ndarray | None:
    """The intersection of two offset curves nearest ``near``, or None."""
    if one[0] == "circle" and two[0] == "line":
        one, two = two, one
    if one[0] == "line" and two[0] == "line":
        (_, p, d), (_, q, e) = one, two
        den = d[0] * e[1] - d[1] * e[0]
        if abs(den) < 1e-15:
            return None
        w = q - p
        return p + d * (w[0] * e[1] - w[1] * e[0]) / den
    if one[0] == "line":
        (_, p, d), (_, c, rad) = one, two
        if rad <= 0:
            return None
        w = p - c
        b = float(w @ d)
        disc = b * b - (float(w @ w) - rad * rad)
        if disc < 0:
            return None
        roots = [p + d * (-b + sg * math.sqrt(disc)) for sg in (1.0, -1.0)]
    else:
        (_, c1, r1), (_, c2, r2) = one, two
        if r1 <= 0 or r2 <= 0:
            return None
        w = c2 - c1
        dist = float(np.hypot(*w))
        if dist < 1e-15 or dist > r1 + r2 or dist < abs(r1 - r2):
            return None
        along = (r1 * r1 - r2 * r2 + dist * dist) / (2 * dist)
        h = math.sqrt(max(r1 * r1 - along * along, 0.0))
        base, perp = c1 + w * along / dist, np.array([-w[1], w[0]]) / dist
        roots = [base + perp * h, base - perp * h]
    return min(roots, key=lambda x: float(np.hypot(*(x - near))))


def _foot(seg: Segment, c: np.ndarray) -> np.ndarray:
    """The point of ``seg``'s line or circle nearest ``c``."""
    if isinstance(seg, Line):
        a, b = np.asarray(seg.a, float), np.asarray(seg.b, float)
        d = (b - a) / seg.length
        return a + d * float((c - a) @ d)
    centre = np.asarray(seg.center, float)
    u = c - centre
    return centre + seg.radius * u / np.hypot(*u)


def _angle_on(seg: Arc, point: np.ndarray) -> float:
    return math.atan2(point[1] - seg.center[1], point[0] - seg.center[0])


def _trimmed(seg: Segment, point: np.ndarray, at_end: bool) -> tuple[Segment, float]:
    """``seg`` cut at ``point`` (its end part removed if ``at_end``, else its start part),
    and the length removed [m]."""
    if isinstance(seg, Line):
        a, b = np.asarray(seg.a, float), np.asarray(seg.b, float)
        cut = Line(seg.a, tuple(point.tolist())) if at_end else Line(tuple(point.tolist()), seg.b)
        return cut, float(np.hypot(*((b if at_end else a) - point)))
    sense = 1.0 if seg.sweep >= 0 else -1.0
    phi = _angle_on(seg, point)
    if at_end:
        sweep = sense * ((sense * (phi - seg.start)) % (2 * math.pi))
        if abs(sweep) > abs(seg.sweep):  # round-off at the start: nothing of it kept
            sweep = 0.0
        return Arc(seg.center, seg.radius, seg.start, sweep), (abs(seg.sweep) - abs(sweep)) * seg.radius
    removed = (sense * (phi - seg.start)) % (2 * math.pi)
    if removed > abs(seg.sweep):  # the point is not on the arc
        return seg, math.inf
    return (Arc(seg.center, seg.radius, phi, seg.sweep - sense * removed), removed * seg.radius)


def _try(seg_in: Segment, seg_out: Segment, p: np.ndarray, side: float, r: float):
    """The fillet of radius r, or None if it does not exist or does not fit."""
    c = _meet(_offset(seg_in, side, r), _offset(seg_out, side, r), p)
    if c is None:
        return None
    t1, t2 = _foot(seg_in, c), _foot(seg_out, c)
    a, cut_in = _trimmed(seg_in, t1, at_end=True)
    b, cut_out = _trimmed(seg_out, t2, at_end=False)
    if cut_in > 0.5 * seg_in.length * (1 + 1e-12) or cut_out > 0.5 * seg_out.length * (1 + 1e-12):
        return None
    start = math.atan2(t1[1] - c[1], t1[0] - c[0])
    end = math.atan2(t2[1] - c[1], t2[0] - c[0])
    sweep = side * ((side * (end - start)) % (2 * math.pi))
    return a, Arc(tuple(c.tolist()), r, start, sweep), b, float(np.hypot(*(c - p))) - r


def fillet_any(seg_in: Segment, seg_out: Segment, tolerance: float):
    """``(seg_in trimmed, fillet, seg_out trimmed, deviation)`` for the corner where
    ``seg_in`` (a Line or Arc) ends and ``seg_out`` starts, the deviation [m] from the
    corner at most ``tolerance`` (module docstring), or None if no fillet fits (a
    reversal, or segments too short)."""
    _, p, _, t_in = _ends(seg_in)
    _, _, t_out, _ = _ends(seg_out)
    turn = turn_angle(t_in, t_out)
    if abs(turn) >= math.pi - 1e-9 or turn == 0.0:
        return None
    side = 1.0 if turn > 0 else -1.0
    # bracket: grow r until the deviation reaches the tolerance or the fillet stops fitting
    lo, best, hi = 0.0, None, tolerance
    for _ in range(200):
        got = _try(seg_in, seg_out, p, side, hi)
        if got is None or got[3] >= tolerance:
            break
        lo, best, hi = hi, got, 2.0 * hi
    else:
        return best
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        got = _try(seg_in, seg_out, p, side, mid)
        if got is not None and got[3] <= tolerance:
            lo, best = mid, got
            if got[3] >= tolerance * (1 - BISECTION_REL):
                break
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    return best


#: Where the control points of the G2 blend sit along each line, as fractions of the
#: blend's half-length d from the corner: P0, P1, P2 on the way in, P5, P4, P3 on the way out.
G2_POINTS = (1.0, 2.0 / 3.0, 1.0 / 3.0)


def g2_deviation(theta: float) -> float:
    """Deviation from the corner of the G2 blend of half-length 1 (:func:`g2_blend`):
    :math:`\\delta/d = \\frac{a_0 + 5a_1 + 10a_2}{16}\\sin(\\theta/2)` = (23/48) sin(theta/2)."""
    a0, a1, a2 = G2_POINTS
    return (a0 + 5 * a1 + 10 * a2) / 16.0 * math.sin(0.5 * theta)


def g2_blend(line_in: Line, line_out: Line, tolerance: float):
    """``(line_in trimmed, blend, line_out trimmed, deviation)``: the corner of two lines
    replaced by a quintic Bezier curve with zero curvature at both ends (G2: no curvature
    jump, so the planner need not slow for one), at most ``tolerance`` [m] from the corner.

    Its control points lie on the lines, :math:`P_k = V - a_k d\\,\\mathbf{T}_1` (k = 0, 1, 2)
    and :math:`P_{5-k} = V + a_k d\\,\\mathbf{T}_2` with :math:`a = (1, 2/3, 1/3)`
    (:data:`G2_POINTS`): three collinear, equally spaced points at each end make
    :math:`\\mathbf{B}''` zero there. By symmetry the curve's middle,
    :math:`\\mathbf{B}(1/2) - V = \\frac{d}{32}(a_0 + 5a_1 + 10a_2)(\\mathbf{T}_2 - \\mathbf{T}_1)`,
    is its point nearest the corner, so with :math:`|\\mathbf{T}_2 - \\mathbf{T}_1| =
    2\\sin(\\theta/2)`

    .. math::

        \\delta = \\frac{a_0 + 5a_1 + 10a_2}{16}\\,d\\sin\\frac{\\theta}{2}
               = \\frac{23}{48}\\,d\\sin\\frac{\\theta}{2},

    and :math:`d = \\varepsilon / ((23/48)\\sin(\\theta/2))`, at most half of either line
    (then :math:`\\delta < \\varepsilon`). None for a reversal.
    """
    from trajectory.path import Curve

    p = np.asarray(line_in.b, float)
    t1 = (p - np.asarray(line_in.a)) / line_in.length
    t2 = (np.asarray(line_out.b) - p) / line_out.length
    theta = abs(turn_angle(t1, t2))
    if theta >= math.pi - 1e-9 or theta == 0.0:
        return None
    d = min(tolerance / g2_deviation(theta), 0.5 * min(line_in.length, line_out.length))
    control = np.array([p - a * d * t1 for a in G2_POINTS] + [p + a * d * t2 for a in G2_POINTS[::-1]])
    first, second = np.diff(control, axis=0), np.diff(control, 2, axis=0)

    def bernstein(n: int, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, float)[:, None]
        k = np.arange(n + 1)[None, :]
        return np.array([math.comb(n, i) for i in range(n + 1)])[None, :] * u**k * (1 - u) ** (n - k)

    curve = Curve(f=lambda u: bernstein(5, u) @ control,
                  df=lambda u: 5.0 * bernstein(4, u) @ first,
                  ddf=lambda u: 20.0 * bernstein(3, u) @ second, breaks=(0.0, 1.0))
    return (Line(line_in.a, tuple(control[0].tolist())), curve,
            Line(tuple(control[-1].tolist()), line_out.b), d * g2_deviation(theta))
