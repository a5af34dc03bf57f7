"""Elliptic Fourier descriptors of a closed curve (paper Section 3.2, Eq. 16).

The n-harmonic curve is

.. math::

    x(u) = a_0 + \\sum_{k=1}^{n} a_k \\cos(k u) + b_k \\sin(k u), \\qquad
    y(u) = c_0 + \\sum_{k=1}^{n} c_k \\cos(k u) + d_k \\sin(k u),

with :math:`u \\in [0, 2\\pi)` (the paper calls the parameter :math:`t`; it is written
:math:`u` here so that :math:`t` is always time). The :math:`4n + 2` coefficients are fitted
to the M boundary points by linear least squares, each point's parameter being its
normalised arc length along the boundary polygon (Kuhl & Giardina's parametrisation). The
derivatives with respect to :math:`u` are analytic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from trajectory.errors import ShapeError, TrajectoryParameterError, check_count, check_positive

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class EllipticFourier:
    """An n-harmonic elliptic Fourier curve (Eq. 16).

    Parameters
    ----------
    a0, c0 : float
        Centre of the curve (the constant terms of Eq. 16).
    coefficients : numpy.ndarray
        ``(n, 4)`` array, row ``k - 1`` holding :math:`a_k, b_k, c_k, d_k`.
    unit : str
        Length unit of the coefficients (``"px"`` or ``"m"``).
    """

    a0: float
    c0: float
    coefficients: np.ndarray
    unit: str = "px"

    @property
    def harmonics(self) -> int:
        """Number of harmonics n."""
        return int(self.coefficients.shape[0])

    def derivative(self, u: np.ndarray, order: int = 0) -> np.ndarray:
        """Position (``order=0``) or its ``order``-th derivative with respect to u.

        .. math::

            \\frac{d^m x}{du^m} = \\sum_{k=1}^{n} k^m \\left[a_k \\cos\\left(k u + m\\frac{\\pi}{2}
            \\right) + b_k \\sin\\left(k u + m\\frac{\\pi}{2}\\right)\\right]

        and the same for y with :math:`c_k, d_k`; the constant terms appear in the position
        only.

        Parameters
        ----------
        u : array_like
            Curve parameter(s), radians; any real value (the curve is 2*pi-periodic).
        order : int
            0, 1, 2, ...

        Returns
        -------
        numpy.ndarray
            ``(len(u), 2)`` array of ``(x, y)``.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float))
        k = np.arange(1, self.harmonics + 1, dtype=float)
        phase = np.outer(u, k) + order * np.pi / 2.0
        cos, sin = np.cos(phase), np.sin(phase)
        weight = k**order
        coef = self.coefficients * weight[:, None]
        x = cos @ coef[:, 0] + sin @ coef[:, 1]
        y = cos @ coef[:, 2] + sin @ coef[:, 3]
        if order == 0:
            x, y = x + self.a0, y + self.c0
        return np.column_stack([x, y])

    def position(self, u: np.ndarray) -> np.ndarray:
        """Points of the curve at parameter(s) u, Eq. 16; ``(len(u), 2)``."""
        return self.derivative(u, 0)

    def sample(self, count: int) -> np.ndarray:
        """``count`` points at equally spaced parameters over one period."""
        return self.position(np.linspace(0.0, TWO_PI, count, endpoint=False))

    def extent(self, count: int = 8192) -> tuple[float, float]:
        """Width and height of the curve's bounding box (sampled densely)."""
        xy = self.sample(count)
        return float(np.ptp(xy[:, 0])), float(np.ptp(xy[:, 1]))

    def scaled(self, scale: float, *, flip_y: bool = True, origin: tuple[float, float] | None = None,
               unit: str = "m") -> EllipticFourier:
        """The same curve in another length unit and frame.

        .. math::

            x' = s\\,(x - x_0), \\qquad y' = \\pm s\\,(y - y_0)

        Parameters
        ----------
        scale : float
            Length per pixel, e.g. metres per pixel (> 0).
        flip_y : bool
            Turn the image's downward ``y`` into an upward one, so that the shape looks as
            on screen and counter-clockwise stays counter-clockwise.
        origin : tuple of float, optional
            Point ``(x0, y0)`` (in the current unit) that becomes the origin; the curve's
            centre ``(a0, c0)`` when omitted.
        unit : str
            Name of the new unit.
        """
        scale = check_positive("scale", scale, f"{unit} per {self.unit}")
        x0, y0 = (self.a0, self.c0) if origin is None else origin
        sy = -scale if flip_y else scale
        coef = self.coefficients * np.array([scale, scale, sy, sy])
        return EllipticFourier(scale * (self.a0 - x0), sy * (self.c0 - y0), coef, unit)

    def to_dict(self) -> dict:
        """JSON-ready coefficients (floats written exactly by :mod:`json`)."""
        return {
            "unit": self.unit,
            "harmonics": self.harmonics,
            "a0": float(self.a0),
            "c0": float(self.c0),
            "a": self.coefficients[:, 0].tolist(),
            "b": self.coefficients[:, 1].tolist(),
            "c": self.coefficients[:, 2].tolist(),
            "d": self.coefficients[:, 3].tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> EllipticFourier:
        """Inverse of :meth:`to_dict`."""
        coef = np.column_stack([data["a"], data["b"], data["c"], data["d"]]).astype(float)
        return cls(float(data["a0"]), float(data["c0"]), coef, str(data.get("unit", "px")))


def chord_parameter(points: np.ndarray) -> np.ndarray:
    """Parameter u in [0, 2*pi) of each point: its normalised arc length along the polygon."""
    seg = np.hypot(*np.diff(np.vstack([points, points[:1]]), axis=0).T)
    total = float(seg.sum())
    if total <= 0.0:
        raise ShapeError("the boundary points all coincide; expected a closed curve")
    return TWO_PI * np.concatenate([[0.0], np.cumsum(seg[:-1])]) / total


def fit_efd(points: np.ndarray, harmonics: int, unit: str = "px") -> EllipticFourier:
    """Least-squares fit of the n-harmonic EFD (Eq. 16) to M ordered boundary points.

    With :math:`u_i` the normalised arc length of point i and the design matrix
    :math:`A_{i} = [1, \\cos u_i, \\sin u_i, \\ldots, \\cos n u_i, \\sin n u_i]`, the
    coefficients minimise :math:`\\|A [a_0, a_1, b_1, \\ldots]^T - x\\|^2` and the same for y:
    2M data for 4n + 2 unknowns (Section 3.2).

    Parameters
    ----------
    points : numpy.ndarray
        ``(M, 2)`` ordered points of a closed curve (first point not repeated).
    harmonics : int
        n >= 1.
    unit : str
        Unit of the points.

    Raises
    ------
    ShapeError
        If there are fewer than 2n + 1 distinct points (the fit would be under-determined).
    """
    n = check_count("harmonics", harmonics, 1)
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or not np.all(np.isfinite(points)):
        raise ShapeError(f"boundary points must be a finite (M, 2) array, got shape {points.shape}")
    if len(points) < 2 * n + 1:
        raise ShapeError(
            f"{len(points)} boundary points are too few for {n} harmonics: the least-squares "
            f"fit of Eq. 16 needs at least 2n + 1 = {2 * n + 1}; use a larger image or fewer "
            "harmonics"
        )
    u = chord_parameter(points)
    k = np.arange(1, n + 1)
    design = np.empty((len(u), 2 * n + 1))
    design[:, 0] = 1.0
    design[:, 1::2] = np.cos(np.outer(u, k))
    design[:, 2::2] = np.sin(np.outer(u, k))
    solution, _, rank, _ = np.linalg.lstsq(design, points, rcond=None)
    if rank < 2 * n + 1:
        raise ShapeError(
            f"the boundary points do not determine {n} harmonics (rank {rank} < {2 * n + 1}); "
            "use fewer harmonics"
        )
    coef = np.column_stack([solution[1::2, 0], solution[2::2, 0], solution[1::2, 1],
                            solution[2::2, 1]])
    return EllipticFourier(float(solution[0, 0]), float(solution[0, 1]), coef, unit)


def distance_to_curve(efd: EllipticFourier, points: np.ndarray, density: int = 8) -> np.ndarray:
    """Shortest distance from each point to the curve.

    The nearest of ``max(4096, density * M)`` curve samples starts Newton's method on
    :math:`(\\mathbf{r}(u) - \\mathbf{p}) \\cdot \\mathbf{r}'(u) = 0`, which gives the foot
    of the perpendicular on the analytic curve.
    """
    points = np.asarray(points, dtype=float)
    count = max(4096, density * len(points))
    u_grid = np.linspace(0.0, TWO_PI, count, endpoint=False)
    _, nearest = cKDTree(efd.position(u_grid)).query(points)
    u = u_grid[nearest]
    step_limit = TWO_PI / count
    for _ in range(4):
        diff = efd.position(u) - points
        d1, d2 = efd.derivative(u, 1), efd.derivative(u, 2)
        slope = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", diff, d2)
        step = np.einsum("ij,ij->i", diff, d1) / np.where(slope > 0, slope, np.inf)
        u = u - np.clip(step, -step_limit, step_limit)
    return np.hypot(*(efd.position(u) - points).T)


def reconstruction_error(efd: EllipticFourier, points: np.ndarray) -> dict:
    """Maximum and RMS distance of the boundary points from the fitted curve.

    Returns
    -------
    dict
        ``{"max": ..., "rms": ...}`` in the curve's unit.
    """
    d = distance_to_curve(efd, points)
    return {"max": float(d.max()), "rms": float(np.sqrt(np.mean(d**2)))}


class ArcLength:
    """Arc length :math:`s(u)` of an EFD curve and its inverse :math:`u(s)`.

    The speed :math:`|\\mathbf{r}'(u)|` is evaluated analytically on a fine periodic grid,
    interpolated by a periodic cubic spline and integrated exactly, which gives a smooth
    :math:`s(u)`; :meth:`parameter` inverts it by Newton's method, so that the points placed
    along the path are as smooth in time as the feed profile is.

    For a closed curve driven for several laps, ``s`` beyond one perimeter wraps: the
    parameter returned is :math:`2\\pi \\lfloor s/L \\rfloor + u(s \\bmod L)`.

    Parameters
    ----------
    efd : EllipticFourier
    grid : int, optional
        Number of grid intervals over one period (default ``max(4096, 128 n)``).
    """

    def __init__(self, efd: EllipticFourier, grid: int | None = None) -> None:
        count = max(4096, 128 * efd.harmonics) if grid is None else check_count("grid", grid, 16)
        self.efd = efd
        u = np.linspace(0.0, TWO_PI, count + 1)
        speed = np.hypot(*efd.derivative(u, 1).T)
        speed[-1] = speed[0]
        if float(speed.min()) <= 0.0:
            raise ShapeError("the fitted curve has a cusp (zero speed); use fewer harmonics")
        self._s = CubicSpline(u, speed, bc_type="periodic").antiderivative()
        self.length = float(self._s(TWO_PI))
        self._u_grid = u
        self._s_grid = self._s(u)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Arc length from u = 0 to u (one period; u in [0, 2*pi])."""
        return self._s(u)

    def parameter(self, s: np.ndarray, iterations: int = 4) -> np.ndarray:
        """Curve parameter u at arc length(s) s (wrapping for s beyond one lap)."""
        s = np.asarray(s, dtype=float)
        if np.any(s < 0) or not np.all(np.isfinite(s)):
            raise TrajectoryParameterError("arc length s must be finite and >= 0")
        lap = np.floor(s / self.length)
        rest = s - lap * self.length
        u = np.interp(rest, self._s_grid, self._u_grid)
        for _ in range(iterations):
            speed = np.hypot(*self.efd.derivative(u, 1).T)
            u = u - (self._s(u) - rest) / speed
        return TWO_PI * lap + u
