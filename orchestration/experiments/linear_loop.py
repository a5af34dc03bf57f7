"""The paper's loop linearized per axis: its sampled stability and its error transfer.

With Table 1's gains (``k1 = k2``, ``C11 = C22``) and the orthonormal J of Eq. 15,
:math:`J^T \\mathrm{diag}(k, k) J = k I`, so Eqs. 24-28 are, on each axis, the PD law

.. math::

    i_c = -k\\,(C\\,\\varepsilon_p + \\varepsilon_v)

added to the acceleration controller of Eq. 21 (``docs/reproduction.md``).  In the
parallel reading the contour controller therefore only raises the gains of Eq. 21 to
:math:`K_v + K_t k / M_n` and :math:`K_p + K_t k C / M_n`, and with the disturbance
observer compensating the rest the error is a residual force over

.. math::

    D_1(s) = M s^2 + (M_n K_v + K_t k) s + (M_n K_p + K_t k C)
    \\quad\\text{against}\\quad D_0(s) = M s^2 + M_n K_v s + M_n K_p

without it: the contour controller divides the error at frequency ω by
:math:`|D_1(j\\omega)| / |D_0(j\\omega)|` (:func:`reduction_ratio`).

:func:`closed_loop_matrix` is the exact sampled loop of one axis as the blocks compute
it (Gauss-Seidel order: both controllers read the measurements at t_k, the plant holds
their current over the step), without friction and quantization: plant (q, v) with a
held current, the filtered encoder velocity, the observer state w of Eq. 22.  The loop
is stable when its eigenvalues lie inside the unit circle (:func:`spectral_radius`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from components import ContourParams, DOBParams, StageParams
from components.dob import observer_coefficients
from components.parameters import with_values
from components.roles import AXES, CONTOUR, CONTROLLER, PLANT


@dataclass(frozen=True)
class AxisLoop:
    """The numbers of one axis's linear loop (SI units)."""

    M: float
    Kt: float
    Mn: float
    Ktn: float
    Kp: float
    Kv: float
    g: float
    cascaded: bool
    dob: bool
    ideal_velocity: bool
    velocity_cutoff: float  # Hz
    h: float
    #: The observer's ``(e^{-g h}, L)`` as the block computes them for its
    #: ``discretization`` (:func:`components.dob.observer_coefficients`).
    observer: tuple[float, float] = (math.nan, math.nan)


def _split(parameters: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {PLANT: {}, CONTROLLER: {}, CONTOUR: {}}
    for name, value in parameters.items():
        component, _, flat = name.partition(".")
        if component in out:
            out[component][flat] = value
    return out


def loop_parameters(
    parameters: Mapping[str, Any] | None = None, h: float = 1e-4
) -> tuple[dict[str, AxisLoop], ContourParams]:
    """Per-axis :class:`AxisLoop` and the contour parameters for flat ``Component.name`` values."""
    split = _split(parameters or {})
    stage = with_values(StageParams(), split[PLANT])
    dob = with_values(DOBParams(), split[CONTROLLER])
    contour = with_values(ContourParams(), split[CONTOUR])
    loops = {}
    for axis in AXES:
        s, d = getattr(stage, axis), getattr(dob, axis)
        loops[axis] = AxisLoop(M=s.M, Kt=s.Kt, Mn=d.Mn, Ktn=d.Ktn, Kp=d.Kp, Kv=d.Kv, g=dob.g,
                               cascaded=dob.feedback == "cascaded", dob=dob.dob,
                               ideal_velocity=stage.velocity_mode == "ideal",
                               velocity_cutoff=stage.velocity_cutoff, h=h,
                               observer=observer_coefficients(dob, h))
    return loops, contour


def closed_loop_matrix(loop: AxisLoop, k: float, C: float) -> np.ndarray:
    """State matrix of one axis's sampled loop, state ``(q, v, v_meas, w)``.

    ``k`` [A.s/m] and ``C`` [1/s] are the contour controller's gain and surface gain
    along this axis (``k = 0``: contour controller off).  The map is the blocks' step
    (linear without friction and quantization) applied to the unit vectors, with the
    observer coefficients the block computes for its ``discretization``;
    ``tests/orchestration/test_linear_loop.py`` steps the blocks themselves against it for
    every discretization, reading of Eq. 21, velocity mode and observer setting.
    """
    h = loop.h
    c = loop.Mn / loop.Ktn
    decay, L = loop.observer  # the block's own, for its discretization (Eq. 22)
    alpha = 1.0 - math.exp(-2.0 * math.pi * loop.velocity_cutoff * h)

    def step(x: np.ndarray) -> np.ndarray:
        q, v, vf, w = x
        vm = v if loop.ideal_velocity else vf
        a_des = (-loop.Kv * (vm + loop.Kp * q) if loop.cascaded  # Eq. 21
                 else -loop.Kv * vm - loop.Kp * q)
        i_dis = w - L * c * vm if loop.dob else 0.0  # Eq. 22
        i = c * a_des + i_dis - k * (C * q + vm)  # Eqs. 23, 27-29
        a = loop.Kt * i / loop.M  # Eq. 18, held current
        q1 = q + v * h + 0.5 * a * h * h
        v1 = v + a * h
        vf1 = v1 if loop.ideal_velocity else vf + alpha * ((q1 - q) / h - vf)
        w1 = decay * w + (1.0 - decay) * (i + L * c * vm)
        return np.array([q1, v1, vf1, w1])

    return np.column_stack([step(e) for e in np.eye(4)])


def spectral_radius(matrix: np.ndarray) -> float:
    """Largest eigenvalue magnitude: below 1 the sampled loop is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def critical_gain(loop: AxisLoop, C: float, k_max: float = 1e9, rel_tol: float = 1e-6) -> float:
    """The contour gain k [A.s/m] at which the sampled loop leaves the unit circle.

    Found by bisection from a stable ``k = 0``; ``inf`` if still stable at ``k_max``.
    """
    if spectral_radius(closed_loop_matrix(loop, 0.0, C)) >= 1.0:
        return 0.0
    if spectral_radius(closed_loop_matrix(loop, k_max, C)) < 1.0:
        return math.inf
    lo, hi = 0.0, k_max
    while hi - lo > rel_tol * hi:
        mid = math.sqrt(lo * hi) if lo > 0 else hi * 1e-6
        if spectral_radius(closed_loop_matrix(loop, mid, C)) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class Stability:
    """Stability of a reading's sampled linear loop (both axes, both contour directions).

    ``stable`` is for the loop as linearized at s = 0; with ``alpha < 1`` the reaching
    law has no linearization there (its gain ``k |s|^(alpha-1)`` is unbounded), so
    ``stable`` is False and ``chatter_band`` is the largest |s| [m/s] below which the
    secant gain exceeds the critical gain: the sampled loop cannot settle inside it.
    """

    spectral_radius: float  # largest over axes and directions, at alpha = 1
    critical_gain: float  # smallest over axes and directions [A.s/m, SI]
    stable: bool
    chatter_band: float  # [m/s], 0 when the law is linear and stable


def stability(parameters: Mapping[str, Any] | None = None, h: float = 1e-4) -> Stability:
    """:class:`Stability` of the loop with flat parameter values (Table 1 by default)."""
    loops, contour = loop_parameters(parameters, h)
    unit, alpha = contour.length_unit, contour.alpha
    on = contour.enabled
    radius, crit, band = 0.0, math.inf, 0.0
    for loop in loops.values():
        for k_unit, C in ((contour.k1, contour.C11), (contour.k2, contour.C22)):
            k_si = k_unit / unit if on else 0.0  # the SI gain at alpha = 1
            kc = critical_gain(loop, C)
            crit = min(crit, kc)
            if alpha == 1.0 or not on:
                radius = max(radius, spectral_radius(closed_loop_matrix(loop, k_si, C)))
            else:
                # secant gain k |s_u|^(alpha-1) / unit exceeds kc for |s_u| below this
                band = max(band, unit * (k_unit / (unit * kc)) ** (1.0 / (1.0 - alpha))
                           if alpha < 1.0 else 0.0)
                radius = math.inf
    return Stability(spectral_radius=radius, critical_gain=crit,
                     stable=radius < 1.0, chatter_band=band)


def pd_equivalent_gains(loop: AxisLoop, k: float, C: float) -> tuple[float, float]:
    """``(Kv, Kp)`` of Eq. 21 that act as the contour controller on (parallel reading).

    ``Kv + Kt k / Mn`` and ``Kp + Kt k C / Mn`` (exact when Kt = Ktn).
    """
    return loop.Kv + loop.Kt * k / loop.Mn, loop.Kp + loop.Kt * k * C / loop.Mn


def error_polynomials(loop: AxisLoop, k: float, C: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (highest power first) of D0 (contour off) and D1 (on), parallel reading."""
    d0 = np.array([loop.M, loop.Mn * loop.Kv, loop.Mn * loop.Kp])
    d1 = d0 + np.array([0.0, loop.Kt * k, loop.Kt * k * C])
    return d0, d1


def reduction_ratio(loop: AxisLoop, k: float, C: float, omega: np.ndarray | float) -> np.ndarray:
    """``|D1(jw)| / |D0(jw)|``: how much the contour controller divides an error at ``omega``."""
    d0, d1 = error_polynomials(loop, k, C)
    s = 1j * np.asarray(omega, float)
    return np.abs(np.polyval(d1, s)) / np.abs(np.polyval(d0, s))
