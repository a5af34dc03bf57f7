"""Time-based spline approximation of the path (paper Section 3.3, Eq. 17).

Following the paper's three steps:

1. the displacement covered in each sampling interval is given by the feed profile:
   sample k lies at arc length :math:`s_k = s(k T_s)` (:mod:`trajectory.feed`);
2. the curve is divided into the points :math:`\\mathbf{p}_k = \\mathbf{r}(u(s_k))`, one
   sample's displacement apart, :math:`u(s)` being the inverse arc length of the EFD curve
   (:class:`trajectory.efd.ArcLength`; for several laps the parameter wraps);
3. a cubic spline in time is passed through :math:`(t_k, \\mathbf{p}_k)` for x and y,

.. math::

    q^{ref}_{x,n}(t) = \\alpha_n t^3 + \\beta_n t^2 + \\gamma_n t + \\delta_n, \\quad
    \\dot q^{ref}_{x,n}(t) = 3\\alpha_n t^2 + 2\\beta_n t + \\gamma_n, \\quad
    \\ddot q^{ref}_{x,n}(t) = 6\\alpha_n t + 2\\beta_n

(Eq. 17, likewise for y), with zero end velocities since the stage starts and stops at
rest (clamped end conditions). The references are the spline and its two derivatives at
the sample times, so :math:`q^{ref}(t_k) = \\mathbf{p}_k` exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from trajectory.efd import ArcLength, EllipticFourier
from trajectory.errors import TrajectoryParameterError, check_positive
from trajectory.feed import FeedProfile


@dataclass(frozen=True)
class SampledReference:
    """References at the sample times (SI units).

    Attributes
    ----------
    t : numpy.ndarray
        Sample times :math:`k T_s`, s.
    s : numpy.ndarray
        Arc length along the path (all laps), m.
    u : numpy.ndarray
        EFD parameter (unwrapped over laps), rad.
    q, v, a : numpy.ndarray
        ``(N, 2)`` position, velocity and acceleration references (Eq. 17).
    """

    t: np.ndarray
    s: np.ndarray
    u: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def sample_times(duration: float, sample_time: float) -> np.ndarray:
    """Times :math:`k T_s`, k = 0..N, N the first step at or after ``duration``."""
    ts = check_positive("sample_time", sample_time, "s")
    steps = int(np.ceil(duration / ts - 1e-6))
    if steps < 3:
        raise TrajectoryParameterError(
            f"the motion lasts {duration:.3g} s, fewer than 3 samples of {ts} s; "
            "expected a longer path, a lower feed or a shorter sample time"
        )
    return np.arange(steps + 1) * ts


def time_based_spline(
    efd: EllipticFourier,
    arc: ArcLength,
    profile: FeedProfile,
    sample_time: float,
) -> SampledReference:
    """Sample the path at the feed profile and fit the time-based cubic splines (Eq. 17).

    Parameters
    ----------
    efd : EllipticFourier
        The curve in metres.
    arc : ArcLength
        Its arc-length map.
    profile : FeedProfile
        Arc-length profile over the whole motion (``laps * arc.length``).
    sample_time : float
        :math:`T_s`, s.

    Returns
    -------
    SampledReference
    """
    t = sample_times(profile.duration, sample_time)
    s, _, _ = profile.sample(t)
    s = np.clip(s, 0.0, profile.length)
    u = arc.parameter(s)
    points = efd.position(u)
    spline = CubicSpline(t, points, axis=0, bc_type=((1, np.zeros(2)), (1, np.zeros(2))))
    velocity = spline(t, 1)
    velocity[[0, -1]] = 0.0  # the clamped end conditions, without round-off
    return SampledReference(t=t, s=s, u=u, q=points, v=velocity, a=spline(t, 2))


def curve_kinematics(
    efd: EllipticFourier,
    u: np.ndarray,
    s_dot: np.ndarray,
    s_ddot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of a point moving along the EFD curve, analytically.

    With :math:`\\mathbf{r}(u)` of Eq. 16 and the feed :math:`\\dot s, \\ddot s`,
    :math:`\\dot u = \\dot s / |\\mathbf{r}'|` and

    .. math::

        \\dot{\\mathbf{q}} = \\mathbf{r}'\\,\\dot u, \\qquad
        \\ddot{\\mathbf{q}} = \\mathbf{r}''\\,\\dot u^2 + \\mathbf{r}'\\,\\ddot u, \\qquad
        \\ddot u = \\frac{\\ddot s}{|\\mathbf{r}'|}
                   - \\frac{\\dot s^2\\,(\\mathbf{r}'\\cdot\\mathbf{r}'')}{|\\mathbf{r}'|^4}.

    This is what the splines of Eq. 17 approximate; it serves as their check.

    Returns
    -------
    v, a : numpy.ndarray
        ``(N, 2)`` arrays, m/s and m/s2.
    """
    d1 = efd.derivative(u, 1)
    d2 = efd.derivative(u, 2)
    speed2 = np.einsum("ij,ij->i", d1, d1)
    speed = np.sqrt(speed2)
    u_dot = s_dot / speed
    u_ddot = s_ddot / speed - s_dot**2 * np.einsum("ij,ij->i", d1, d2) / speed2**2
    return d1 * u_dot[:, None], d2 * (u_dot**2)[:, None] + d1 * u_ddot[:, None]
