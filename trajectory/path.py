"""Exact planar paths, parametrised by arc length: lines, circular arcs and smooth curves.

A reference drawn from a formula or a CAD file needs no image and no EFD fit: its position
:math:`\\mathbf{r}(s)`, unit tangent :math:`\\mathbf{T}(s) = \\mathbf{r}'(s)` and signed
curvature :math:`\\kappa(s)` (left turn positive) are known at every arc length ``s``, so a
point moving along it with the feed :math:`\\dot s, \\ddot s` has

.. math::

    \\dot{\\mathbf{q}} = \\mathbf{T}\\,\\dot s, \\qquad
    \\ddot{\\mathbf{q}} = \\mathbf{T}\\,\\ddot s + \\kappa\\,\\mathbf{N}\\,\\dot s^2,
    \\qquad \\mathbf{N} = (-T_y, T_x),

the Frenet form of what :func:`trajectory.spline.curve_kinematics` computes for the EFD
curve. :func:`sample_path` turns a :class:`Path` and an arc-length profile into the
references of the table from these formulas, without the spline of Eq. 17.

Segments: :class:`Line`, :class:`Arc` (closed form), :class:`Curve` (any smooth
parametric curve with its first two derivatives: an ellipse, a lemniscate, a Bezier, a
B-spline; its arc length by composite 16-point Gauss-Legendre quadrature, inverted by
Newton's method, both to round-off).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from trajectory.errors import ShapeError

#: Gauss-Legendre nodes and weights on [0, 1] for the arc-length quadrature of a Curve.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def _rot90(v: np.ndarray) -> np.ndarray:
    """Vectors turned +90 degrees (the left normal)."""
    return np.column_stack([-v[:, 1], v[:, 0]])


class Segment:
    """One piece of a path: :meth:`local` gives position, tangent and curvature at arc length s."""

    length: float

    def local(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, T, kappa)`` at arc lengths ``s`` in ``[0, length]``: ``(N, 2)``, ``(N, 2)``, ``(N,)``."""
        raise NotImplementedError

    def ends(self) -> np.ndarray:
        """Start and end points, ``(2, 2)``."""
        return self.local(np.array([0.0, self.length]))[0]


@dataclass(frozen=True)
class Line(Segment):
    """The straight line from ``a`` to ``b`` [m]."""

    a: tuple[float, float]
    b: tuple[float, float]

    @property
    def length(self) -> float:
        return math.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1])

    def local(self, s):
        s = np.asarray(s, float)
        a, b = np.asarray(self.a), np.asarray(self.b)
        t = (b - a) / self.length
        return a + s[:, None] * t, np.broadcast_to(t, (len(s), 2)).copy(), np.zeros(len(s))


@dataclass(frozen=True)
class Arc(Segment):
    """The circular arc about ``center`` [m] of ``radius`` [m] from angle ``start`` through
    ``sweep`` [rad] (positive: counter-clockwise); curvature :math:`\\pm 1/R`."""

    center: tuple[float, float]
    radius: float
    start: float
    sweep: float

    @property
    def length(self) -> float:
        return abs(self.sweep) * self.radius

    def local(self, s):
        s = np.asarray(s, float)
        sense = 1.0 if self.sweep >= 0 else -1.0
        phi = self.start + sense * s / self.radius
        c, si = np.cos(phi), np.sin(phi)
        r = np.column_stack([self.center[0] + self.radius * c, self.center[1] + self.radius * si])
        return r, sense * np.column_stack([-si, c]), np.full(len(s), sense / self.radius)


@dataclass(frozen=True, eq=False)
class Curve(Segment):
    """A smooth parametric curve :math:`\\mathbf{f}(u)`, ``u`` in ``[u0, u1]``, with its
    derivatives ``df`` and ``ddf`` (each ``u -> (N, 2)``, vectorised).

    Tangent and curvature come from the derivatives,
    :math:`\\mathbf{T} = \\mathbf{f}'/|\\mathbf{f}'|`,
    :math:`\\kappa = (\\mathbf{f}' \\times \\mathbf{f}'')/|\\mathbf{f}'|^3`; the arc length
    :math:`s(u) = \\int |\\mathbf{f}'|\\,du` by 16-point Gauss-Legendre on ``panels``
    (break points where the curve is only piecewise smooth, e.g. a spline's knots),
    each split until the length no longer changes, and ``u(s)`` by Newton's method.
    """

    f: Callable[[np.ndarray], np.ndarray]
    df: Callable[[np.ndarray], np.ndarray]
    ddf: Callable[[np.ndarray], np.ndarray]
    breaks: tuple[float, ...]
    _u: np.ndarray = field(init=False, repr=False)
    _s: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        edges = np.asarray(self.breaks, float)
        edges = np.unique(np.concatenate([np.linspace(a, b, 9) for a, b in
                                          itertools.pairwise(edges)]))
        for _ in range(10):  # halve the panels until the length stops changing
            fine = np.sort(np.concatenate([edges, 0.5 * (edges[:-1] + edges[1:])]))
            coarse_length = self._panel_lengths(edges).sum()
            fine_length = self._panel_lengths(fine).sum()
            edges = fine
            if abs(fine_length - coarse_length) <= 1e-15 * fine_length:
                break
        object.__setattr__(self, "_u", edges)
        object.__setattr__(self, "_s", np.concatenate([[0.0], np.cumsum(self._panel_lengths(edges))]))

    def _speed(self, u: np.ndarray) -> np.ndarray:
        d = self.df(u)
        return np.hypot(d[:, 0], d[:, 1])

    def _panel_lengths(self, edges: np.ndarray) -> np.ndarray:
        a, b = edges[:-1], edges[1:]
        nodes = a[:, None] + (b - a)[:, None] * _GL_X[None, :]
        return (b - a) * (self._speed(nodes.ravel()).reshape(nodes.shape) @ _GL_W)

    @property
    def length(self) -> float:
        return float(self._s[-1])

    def arc_length(self, u: np.ndarray) -> np.ndarray:
        """:math:`s(u)`, m."""
        u = np.asarray(u, float)
        k = np.clip(np.searchsorted(self._u, u, side="right") - 1, 0, len(self._u) - 2)
        a = self._u[k]
        nodes = a[:, None] + (u - a)[:, None] * _GL_X[None, :]
        return self._s[k] + (u - a) * (self._speed(nodes.ravel()).reshape(nodes.shape) @ _GL_W)

    def parameter(self, s: np.ndarray) -> np.ndarray:
        """:math:`u(s)` by Newton's method from the panel table (to round-off)."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        u = np.interp(s, self._s, self._u)
        lo, hi = self._u[0], self._u[-1]
        for _ in range(50):
            step = (self.arc_length(u) - s) / self._speed(u)
            u = np.clip(u - step, lo, hi)
            if np.all(np.abs(step) <= 1e-15 * (hi - lo)):
                break
        return u

    def local(self, s):
        u = self.parameter(s)
        d1, d2 = self.df(u), self.ddf(u)
        speed = np.hypot(d1[:, 0], d1[:, 1])
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
        return self.f(u), d1 / speed[:, None], kappa


@dataclass(frozen=True)
class Path:
    """A chain of segments, closed or open, parametrised by arc length from its start.

    Transformations (:meth:`scaled`, :meth:`rotated`, :meth:`translated`, :meth:`reversed`,
    :meth:`mirrored`) return new paths; the segments stay as they are and the similarity
    is applied when the path is evaluated.

    Attributes
    ----------
    segments : tuple of Segment
    closed : bool
    source : str
        What the path was made from (a shape spec, a file name), for messages and metadata.
    self_intersecting : bool
        The path crosses itself by design (the figure-eight): :meth:`check` does not
        refuse it.
    """

    segments: tuple[Segment, ...]
    closed: bool = True
    source: str = ""
    self_intersecting: bool = False
    scale: float = 1.0
    matrix: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 1.0)
    offset: tuple[float, float] = (0.0, 0.0)
    backwards: bool = False

    @property
    def starts(self) -> np.ndarray:
        """Arc length at the start of each segment, and the total at the end."""
        return np.concatenate([[0.0], np.cumsum([seg.length for seg in self.segments])])

    @property
    def length(self) -> float:
        """Length of one lap, m."""
        return float(self.scale * self.starts[-1])

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], unit tangent and signed curvature [1/m] at arc lengths ``s`` [m].

        ``s`` beyond one lap wraps (closed paths; several laps), and is clipped to the
        ends of an open path.
        """
        s = np.atleast_1d(np.asarray(s, float)) / self.scale
        total = self.starts[-1]
        if self.closed:
            laps = np.floor(s / total)
            s = s - laps * total
            s = np.where(s >= total, s - total, s)
        s = np.clip(s, 0.0, total)
        if self.backwards:
            s = total - s
        starts = self.starts
        k = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(self.segments) - 1)
        r = np.empty((len(s), 2))
        t = np.empty((len(s), 2))
        kappa = np.empty(len(s))
        for j in np.unique(k):
            pick = k == j
            seg = self.segments[j]
            r[pick], t[pick], kappa[pick] = seg.local(np.clip(s[pick] - starts[j], 0.0, seg.length))
        if self.backwards:
            t, kappa = -t, -kappa
        m = np.asarray(self.matrix).reshape(2, 2)
        det = float(np.linalg.det(m))
        r = self.scale * r @ m.T + np.asarray(self.offset)
        return r, t @ m.T, kappa * math.copysign(1.0, det) / self.scale

    # -- transformations ----------------------------------------------------------------
    def _compose(self, scale: float, m: np.ndarray, offset: np.ndarray) -> Path:
        mine = np.asarray(self.matrix).reshape(2, 2)
        return replace(self, scale=self.scale * scale, matrix=tuple((m @ mine).ravel()),
                       offset=tuple(scale * (m @ np.asarray(self.offset)) + offset))

    def scaled(self, factor: float) -> Path:
        """The path scaled about the origin by ``factor``."""
        return self._compose(float(factor), np.eye(2), np.zeros(2))

    def rotated(self, angle: float) -> Path:
        """The path turned by ``angle`` [rad] about the origin."""
        c, s = math.cos(angle), math.sin(angle)
        return self._compose(1.0, np.array([[c, -s], [s, c]]), np.zeros(2))

    def mirrored(self) -> Path:
        """The path mirrored in the x axis (y -> -y: a drawing's y-down frame to y up)."""
        return self._compose(1.0, np.diag([1.0, -1.0]), np.zeros(2))

    def translated(self, dx: float, dy: float) -> Path:
        """The path moved by ``(dx, dy)`` [m]."""
        return self._compose(1.0, np.eye(2), np.array([dx, dy], float))

    def reversed(self) -> Path:
        """The same path driven the other way round (from the same start point)."""
        return replace(self, backwards=not self.backwards)

    # -- geometry ----------------------------------------------------------------------
    def polyline(self, points_per_segment: int = 256) -> np.ndarray:
        """Points along the path, ``(N, 2)`` [m], every segment's ends included."""
        total = self.starts[-1] * self.scale
        s = np.unique(np.concatenate([
            np.linspace(a, b, points_per_segment) for a, b in
            zip(self.starts[:-1] * self.scale, self.starts[1:] * self.scale, strict=True)]))
        if self.backwards:
            s = np.unique(total - s)
        return self.evaluate(np.clip(s, 0.0, total * (1 - 1e-15)) if self.closed else s)[0]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower-left and upper-right corners of the bounding box [m] (dense sampling,
        refined near each extreme: exact to about 1e-12 of the extent)."""
        s = np.linspace(0.0, self.length, 40001)
        r = self.evaluate(s)[0]
        lo, hi = r.min(axis=0), r.max(axis=0)
        step = s[1] - s[0]
        for axis in (0, 1):
            for k, better in ((np.argmin(r[:, axis]), np.minimum), (np.argmax(r[:, axis]), np.maximum)):
                fine = np.linspace(s[k] - step, s[k] + step, 2001)
                value = self.evaluate(fine)[0][:, axis]
                if better is np.minimum:
                    lo[axis] = min(lo[axis], value.min())
                else:
                    hi[axis] = max(hi[axis], value.max())
        return lo, hi

    def extent(self) -> float:
        """Largest extent (the longer side of the bounding box), m."""
        lo, hi = self.bounds()
        return float(max(hi - lo))

    def centred(self) -> Path:
        """The path moved so that the centre of its bounding box is at the origin."""
        lo, hi = self.bounds()
        mid = 0.5 * (lo + hi)
        return self.translated(-mid[0], -mid[1])

    def check(self, tolerance: float | None = None) -> Path:
        """Refuse, with where in mm, a chain with a gap, an open path meant to be closed,
        or one that crosses itself (unless it does by design).

        ``tolerance`` [m] defaults to 1e-6 of the largest extent.
        """
        ends = [seg.ends() for seg in self.segments]
        scale = self.scale
        m = np.asarray(self.matrix).reshape(2, 2)
        world = [scale * e @ m.T + np.asarray(self.offset) for e in ends]
        outline = self.polyline()
        tol = tolerance if tolerance is not None else 1e-6 * float(np.ptp(outline, axis=0).max())
        name = self.source or "the path"
        for j in range(1, len(world)):
            gap = float(np.hypot(*(world[j][0] - world[j - 1][1])))
            if gap > tol:
                raise ShapeError(f"{name}: the path has a gap of {gap * 1e3:.4g} mm between "
                                 f"{_mm(world[j - 1][1])} and {_mm(world[j][0])}")
        if self.closed:
            gap = float(np.hypot(*(world[0][0] - world[-1][1])))
            if gap > tol:
                raise ShapeError(f"{name}: the path is open: it ends at {_mm(world[-1][1])}, "
                                 f"{gap * 1e3:.4g} mm from its start {_mm(world[0][0])}; "
                                 "expected a closed contour")
        if not self.self_intersecting:
            crossing = self_intersection(outline, closed=self.closed)
            if crossing is not None:
                raise ShapeError(f"{name}: the path crosses itself at {_mm(crossing)}; "
                                 f"expected a simple {'closed contour' if self.closed else 'path'}")
        return self


def _mm(point: np.ndarray) -> str:
    return f"({point[0] * 1e3:.4g}, {point[1] * 1e3:.4g}) mm"


def self_intersection(points: np.ndarray, closed: bool = True) -> np.ndarray | None:
    """The first point where the polyline ``points`` (closed: its last point joins its
    first) crosses itself, or None.

    Segments that share a vertex (neighbours, and the last with the first) are not
    compared; the others by the standard orientation test, in chunks of rows.
    """
    p = np.asarray(points, float)
    if closed and np.allclose(p[0], p[-1]):
        p = p[:-1]
    a, b = (p, np.roll(p, -1, axis=0)) if closed else (p[:-1], p[1:])
    n = len(a)
    d = b - a

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    for lo in range(0, n, 256):
        i = np.arange(lo, min(lo + 256, n))
        ai, di = a[i][:, None, :], d[i][:, None, :]
        r = a[None, :, :] - ai
        den = cross(di, d[None, :, :])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = cross(r, d[None, :, :]) / den
            u = cross(r, di) / den
        j = np.arange(n)[None, :]
        gap = np.abs(i[:, None] - j)
        near = (gap <= 1) | ((gap >= n - 1) & closed)
        hit = (~near) & (den != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        if hit.any():
            r0, c0 = np.argwhere(hit)[0]
            return a[i[r0]] + t[r0, c0] * d[i[r0]]
    return None


def chain(segments: Sequence[Segment], source: str, closed: bool = True,
          self_intersecting: bool = False) -> Path:
    """A :class:`Path` of ``segments`` in order (no checks: see :meth:`Path.check`)."""
    if not segments:
        raise ShapeError(f"{source}: no path found (no lines, arcs or curves)")
    return Path(tuple(segments), closed=closed, source=source,
                self_intersecting=self_intersecting)


@dataclass(frozen=True)
class PathSamples:
    """References at the sample times (SI units), as :class:`trajectory.spline.SampledReference`."""

    t: np.ndarray
    s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def path_kinematics(path: Path, s: np.ndarray, s_dot: np.ndarray,
                    s_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration along ``path`` for the arc-length motion
    :math:`s, \\dot s, \\ddot s`: :math:`\\mathbf{T}\\dot s` and
    :math:`\\mathbf{T}\\ddot s + \\kappa\\mathbf{N}\\dot s^2` (module docstring)."""
    r, t, kappa = path.evaluate(s)
    n = _rot90(t)
    v = t * s_dot[:, None]
    a = t * s_ddot[:, None] + n * (kappa * s_dot**2)[:, None]
    return r, v, a
