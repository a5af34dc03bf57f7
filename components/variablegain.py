"""Variable-gain cross-coupled contour controller of Koren and Lo (1991).

Koren's cross-coupled controller (:mod:`components.crosscoupled`, the paper's ref. [4])
estimates the contour error with the path direction alone, exact on a straight line.  Koren
and Lo add the path's curvature to the coefficients, so the estimate is right to second
order in the error on a circle.  For a circle of radius :math:`R` they give, with their
errors :math:`E = q_{ref} - q`,

.. math::

    C_x = \\sin\\theta - \\frac{E_x}{2R}, \\qquad C_y = \\cos\\theta + \\frac{E_y}{2R},
    \\qquad \\varepsilon = -C_x E_x + C_y E_y = e_n + \\frac{|e|^2}{2R}

(counter-clockwise circle; :math:`e_n` of Eq. 24, outward there), which is the radial
error :math:`r - R = e_n + e_t^2 / 2R + O(e^3/R^2)` but for the term :math:`e_n^2 / 2R`
(``docs/paper-notes.md``).  With the project's errors :math:`e = q - q_{ref} = -E` and the
*signed* curvature :math:`\\kappa` of the reference (positive where the path turns left,
so the formula holds for either sense of travel) the same coefficients read

.. math::

    C_x = \\sin\\theta + \\frac{\\kappa e_x}{2}, \\qquad
    C_y = \\cos\\theta - \\frac{\\kappa e_y}{2}, \\qquad
    \\varepsilon = -C_x e_x + C_y e_y = -e_n - \\frac{\\kappa |e|^2}{2},

with :math:`\\varepsilon` positive to the left of travel like the cross-coupled block's
(:math:`-` the signed distance to the right of the path, to second order).  Substituting
the project's :math:`e` into Koren and Lo's printed coefficients instead would flip the
sign of the curvature term against the first-order term; the test of a circle at a known
phase checks the sign.  The PID on :math:`\\varepsilon` and the distribution
:math:`i_c = u\\,(C_x, -C_y)` are the cross-coupled block's
(:func:`components.crosscoupled.cross_coupled_step`, same parameters and defaults).

For a general path the local curvature comes from the reference's velocity and
acceleration (Eqs. 4-5),

.. math::

    \\kappa = \\frac{\\dot q_x^{ref} \\ddot q_y^{ref} - \\dot q_y^{ref} \\ddot q_x^{ref}}
                   {\\|v\\|^3}, \\qquad R = \\frac{\\|v\\|^3}{|v \\times a|} = \\frac{1}{|\\kappa|},

renewed with the direction where the reference speed is at least ``v_min`` and held with
it below (an undefined curvature at rest is never formed).  On a straight line
:math:`\\kappa = 0` and the block is Koren's cross-coupled controller.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from components.arrays import where_all
from components.block import Element, State
from components.contour import frame_faults
from components.crosscoupled import CrossCoupledContour, cross_coupled_step
from components.ports import Port, xy


def path_curvature(xp: Any, v_min: Any, kappa: Any, vx: Any, vy: Any, ax: Any,
                   ay: Any) -> Any:
    """Signed curvature [1/m] of the reference, :math:`(v \\times a)/\\|v\\|^3`.

    Positive where the path turns left; ``kappa`` (the value held so far) is kept where the
    reference speed is below ``v_min``.
    """
    speed = xp.hypot(vx, vy)
    fresh = speed >= v_min
    safe = where_all(xp, fresh, speed, 1.0)
    return where_all(xp, fresh, (vx * ay - vy * ax) / (safe * safe * safe), kappa)


def variable_gain_step(xp: Any, p: Any, h: Any, has_frame: Any, nx: Any, ny: Any, kappa: Any,
                       integral: Any, qrx: Any, qry: Any, vx: Any, vy: Any, ax: Any, ay: Any,
                       qx: Any, qy: Any, vax: Any, vay: Any, i_cx: Any, i_cy: Any,
                       eps: Any) -> tuple[Any, ...]:
    """One sample of Koren and Lo's law in the array namespace ``xp``.

    :func:`path_curvature` from the reference velocity and acceleration ``(ax, ay)``, then
    :func:`components.crosscoupled.cross_coupled_step` with it.  Returns that function's
    result followed by the curvature.
    """
    kappa = path_curvature(xp, p.v_min, kappa, vx, vy, ax, ay)
    return (*cross_coupled_step(xp, p, h, has_frame, nx, ny, kappa, integral, qrx, qry, vx, vy,
                                qx, qy, vax, vay, i_cx, i_cy, eps), kappa)


def variable_gain_update(xp: Any, p: Any, x: Sequence[Any], u: Sequence[Any], h: float
                         ) -> tuple[Any, ...]:
    """The law of :class:`VariableGainCrossCoupled`: :func:`variable_gain_step` over the
    cross-coupled state and the curvature held."""
    has_frame, nx, ny, integral, i_cx, i_cy, eps, _, _, kappa = x
    qrx, qry, vx, vy, ax, ay, qx, qy, vax, vay = u
    return variable_gain_step(xp, p, h, has_frame, nx, ny, kappa, integral, qrx, qry, vx, vy,
                              ax, ay, qx, qy, vax, vay, i_cx, i_cy, eps)


class VariableGainCrossCoupled(CrossCoupledContour):
    """Koren and Lo's variable-gain cross-coupled controller, a sampled controller.

    Ports: inputs ``q_ref.*``, ``v_ref.*``, ``a_ref.*`` (the curvature), ``q.*``, ``v.*``;
    outputs ``i_c.*``, ``eps`` (:math:`-e_n - \\kappa|e|^2/2`, positive left of travel) and
    ``kappa``, the curvature it used.  Parameters: :class:`components.crosscoupled.CrossCoupledParams`.
    """

    INPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position"),
        *xy("v_ref", "m/s", "reference velocity"),
        *xy("a_ref", "m/s2", "reference acceleration"),
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i_c", "A", "cross-coupled correction current u (Cx, -Cy)"),
        Port("eps", "m", "contour error estimate -Cx e_x + Cy e_y (= -e_n - kappa |e|^2 / 2: "
             "positive left of travel)"),
        Port("kappa", "1/m", "signed path curvature (v x a) / |v|^3 used (positive turning "
             "left)"),
    )
    # the cross-coupled state first (the native core's CrossCoupledState), then the curvature
    STATE = State((*CrossCoupledContour.STATE.elements,
                   Element("kappa", "1/m", "signed curvature held (renewed at a speed >= v_min); "
                           "output kappa")),
                  outputs=("i_c", "eps", "kappa"),
                  faults=frame_faults(INPUTS, "eps", "rate", "kappa"))
    update = staticmethod(variable_gain_update)
