"""LuGre friction of a crossed-roller linear guide (the disturbance ``F_l`` of Eq. 18).

The paper does not give ``F_l``.  A crossed-roller stage shows Coulomb and viscous
friction in gross sliding, a Stribeck dip at low speed and, most visibly in contouring,
a *pre-sliding* regime at velocity reversal where the bearing behaves like a stiff
spring of a few micrometres before it breaks away (the "quadrant glitch" of circle
tests).  The LuGre model [Canudas de Wit et al., IEEE TAC 40(3), 1995] captures all
four with one bristle state :math:`z`:

.. math::

    \\dot z = v - \\frac{\\sigma_0 |v|}{g(v)} z, \\qquad
    g(v) = F_c + (F_s - F_c)\\, e^{-(v/v_s)^2}, \\qquad
    F_f = \\sigma_0 z + \\sigma_1 \\dot z + \\sigma_2 v

Integration: over a sub-step of length :math:`\\Delta t` the velocity is frozen, so the
bristle equation is linear in :math:`z` and is advanced *exactly*,
:math:`z^+ = z_{ss} + (z - z_{ss}) e^{-\\lambda \\Delta t}` with
:math:`\\lambda = \\sigma_0 |v| / g(v)` and :math:`z_{ss} = g(v)\\,\\mathrm{sgn}(v)/\\sigma_0`.
This stays stable at any speed (``lambda * dt`` grows with speed), which an explicit
update would not.
"""

from __future__ import annotations

from typing import Any


def lugre_advance(xp: Any, z0: Any, v: Any, dt: Any, Fc: Any, dF: Any, inv_vs2: Any,
                  s0: Any, s1: Any, s2: Any) -> tuple[Any, Any]:
    """One LuGre sub-step in the array namespace ``xp`` (:mod:`components.arrays`).

    The bristle state ``z0`` is advanced exactly over ``dt`` at the frozen velocity ``v``
    (see the module docstring); returns ``(z1, F_f)`` with the sub-step mean force
    :math:`\\sigma_0 (z_0 + z_1)/2 + \\sigma_1 (z_1 - z_0)/\\Delta t + \\sigma_2 v`.
    ``dF = Fs - Fc`` and ``inv_vs2 = 1 / vs**2``.  At ``v = 0`` the state is kept; where
    ``g(v) <= 0`` (no friction level) the bristles relax to 0.
    """
    g = Fc + dF * xp.exp(-v * v * inv_vs2)
    moving = (g > 0.0) & (v != 0.0)
    if xp.all(moving):  # sliding or pre-sliding: the usual case, straight-line code
        zss = xp.copysign(g / s0, v)  # g sgn(v) / sigma0
        z1 = zss + (z0 - zss) * xp.exp(-(s0 * xp.abs(v) / g) * dt)
    else:
        gs = xp.where(g > 0.0, g, 1.0)  # a safe divisor; the branch below discards it
        zss = xp.copysign(gs / s0, v)
        z1 = xp.where(v == 0.0, z0, xp.where(g > 0.0, zss + (z0 - zss)
                                              * xp.exp(-(s0 * xp.abs(v) / gs) * dt), 0.0))
    return z1, 0.5 * s0 * (z0 + z1) + s1 * (z1 - z0) / dt + s2 * v
