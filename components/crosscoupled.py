"""Cross-coupled contour controller (CCC) of Koren (1980), the paper's ref. [4].

Koren's cross-coupled controller estimates the contour error from the tracking errors of
both axes and the local path direction, applies one compensator to that estimate and
distributes its output back to the axes with the same coefficients.  With the angle
:math:`\\theta` of the reference velocity (the local path direction),

.. math::

    \\theta = \\operatorname{atan2}(\\dot q_y^{ref}, \\dot q_x^{ref}), \\qquad
    C_x = \\sin\\theta, \\qquad C_y = \\cos\\theta,

    \\varepsilon = -C_x\\, e_x + C_y\\, e_y,
    \\qquad e = q - q_{ref} \\quad \\text{(Eq. 19)},

a PID acts on :math:`\\varepsilon` and its output :math:`u` is distributed back with the
same coefficients, as negative feedback:

.. math::

    u_k = K_p\\,\\varepsilon_k + K_i\\, I_k + K_d\\, \\dot\\varepsilon_k, \\qquad
    I_k = I_{k-1} + h\\, \\varepsilon_k, \\qquad
    \\dot\\varepsilon_k = -C_x\\, \\dot e_x + C_y\\, \\dot e_y,

    i_c = -u \\begin{bmatrix} -C_x \\\\ C_y \\end{bmatrix}
        = u \\begin{bmatrix} C_x \\\\ -C_y \\end{bmatrix}.

**Signs.**  The unit normal of Eq. 15 (first row of J, pointing to the right of the
direction of travel) is :math:`n = (\\sin\\theta, -\\cos\\theta) = (C_x, -C_y)`, so

.. math::

    \\varepsilon = -n \\cdot e = -e_n \\quad \\text{(Eq. 24's } e_n\\text{)}:

:math:`\\varepsilon` is the contour error estimate **positive to the left** of the
direction of travel (inside a counter-clockwise contour, outside a clockwise one), the
opposite of the paper's :math:`e_n`.  Koren writes the errors as :math:`q_{ref} - q`, the
opposite of the project's :math:`e = q - q_{ref}`; with his errors the same formula gives
:math:`+e_n`.  The formula is kept as Koren prints it and applied to the project's errors,
hence :math:`\\varepsilon = -e_n`; the correction :math:`i_c = u\\, n` then pushes a stage
left of the path (:math:`\\varepsilon > 0`, :math:`u > 0`) to the right, back onto it.
The block acts along the normal only: the tangential (feed) error is left to the axis
loops, as in Koren's scheme.

The derivative term uses the velocity error of Eq. 20 with the coefficients of the step
(the rate of :math:`\\varepsilon` at a frozen direction, as Eq. 26 uses the velocity
error), not a difference of :math:`\\varepsilon` (the difference would add the turning of
the direction, :math:`-\\dot\\theta e_t`; measured on the paper's circle it changes mean
:math:`|e_n|` by 1 %, ``docs/paper-notes.md``).  The integrator is backward Euler (the sum
includes the present sample), with no anti-windup: the block's output is a current added
to the acceleration controller's (Eq. 29), the amplifier's limit is in the plant, and the
integral is off by default.

Default gains (``docs/controllers.md``): the normal direction gets the stiffness and
damping of the paper's loop with Table 1 (:math:`i_c = -k(C e_n + \\dot e_n)` along the
normal: :math:`K_p = k\\,C = 7000` A/m, :math:`K_d = k = 10` A.s/m) and, like that loop, no
integral (:math:`K_i = 0`; an integral on the turning normal, :math:`K_i = 4.9 \\cdot 10^5`
A/(m.s), the zero a decade below the PD zero, doubles the circle's contour error in this
loop, whose tangential position is held by the acceleration controller alone).

:func:`cross_coupled_step` is written for the variable-gain controller of Koren and Lo
(:mod:`components.variablegain`) too: with a signed curvature :math:`\\kappa` the
coefficients take its curvature terms; this block passes :math:`\\kappa = 0`.

Eq. 15 is undefined where the reference speed vanishes: below ``v_min`` the block holds
the last valid direction (as :class:`components.contour.SlidingModeContour` does);
before any valid direction exists it outputs zero current and a zero estimate and does
not integrate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from components.arrays import where_all
from components.block import Block, Element, State
from components.contour import (
    SPEED,
    enabled_param,
    frame_faults,
    frame_state,
    held_outputs,
    hold_frame,
    probe,
    v_min_param,
)
from components.parameters import param, validate
from components.ports import Port, xy

#: Table 1's contour loop along the normal: k = 10 A.s/m, C = 700 1/s (docs/controllers.md).
TABLE1_K = 10.0
TABLE1_C = 700.0
#: The default PID of the contour blocks: the PD of Table 1's loop, k C [A/m] and k
#: [A.s/m], and as in that loop no integral.
DEFAULT_KP = TABLE1_K * TABLE1_C
DEFAULT_KI = 0.0
DEFAULT_KD = TABLE1_K
_PID_UNITS = {"proportional": "A/m", "integral": "A/m.s", "derivative": "A.s/m"}


def pid_gain(default: float, term: str, error: str) -> Any:
    """A nonnegative PID gain field: ``term`` proportional, integral or derivative (its
    unit follows), on the error ``error`` (for the description)."""
    return param(default, _PID_UNITS[term], f"{term} gain of the PID on {error}",
                 nonnegative=True)


def pid_step(xp: Any, Kp: Any, Ki: Any, Kd: Any, integral: Any, e: Any, rate: Any,
             h: Any) -> tuple[Any, Any]:
    """The sampled PID of the contour blocks: ``(u, sum)`` for an error ``e`` and its rate.

    .. math::

        I_k = I_{k-1} + h\\, e_k \\quad\\text{(backward Euler)}, \\qquad
        u_k = K_p e_k + K_i I_k + K_d \\dot e_k
    """
    summed = integral + h * e
    return Kp * e + Ki * summed + Kd * rate, summed


def cross_coupled_step(xp: Any, p: Any, h: Any, has_frame: Any, nx: Any, ny: Any, kappa: Any,
                       integral: Any, qrx: Any, qry: Any, vx: Any, vy: Any, qx: Any, qy: Any,
                       vax: Any, vay: Any, i_cx: Any, i_cy: Any,
                       eps: Any) -> tuple[Any, ...]:
    """One sample of the cross-coupled law in the array namespace ``xp``.

    ``p`` holds ``Kp, Ki, Kd, enabled, v_min`` (floats or arrays of N runs); ``has_frame,
    nx, ny`` the frame held so far (:func:`components.contour.hold_frame`), ``kappa`` the signed path
    curvature [1/m] (positive turning left; 0 for Koren's CCC), ``integral`` the PID's
    sum [m.s], ``i_c*, eps`` the outputs of the last step, kept while there is no frame.
    The coefficients, with the project's errors :math:`e = q - q_{ref}`, are

    .. math::

        C_x = \\sin\\theta + \\kappa e_x / 2, \\qquad C_y = \\cos\\theta - \\kappa e_y / 2

    (:math:`\\sin\\theta = n_x`, :math:`\\cos\\theta = -n_y`).  Returns ``(has_frame, nx,
    ny, integral, i_cx, i_cy, eps, speed, eps_rate)``; the caller checks ``speed`` and
    ``eps + eps_rate`` for NaN.
    """
    _, has_frame, nx, ny, speed = hold_frame(xp, p.v_min, has_frame, nx, ny, vx, vy)
    ex = qx - qrx  # Eq. 19
    ey = qy - qry
    cx = nx + 0.5 * kappa * ex  # sin(theta) (+ Koren and Lo's curvature term)
    cy = -ny - 0.5 * kappa * ey  # cos(theta)
    e = -cx * ex + cy * ey
    e_rate = -cx * (vax - vx) + cy * (vay - vy)  # Eq. 20 errors, coefficients frozen
    u, summed = pid_step(xp, p.Kp, p.Ki, p.Kd, integral, e, e_rate, h)
    act = has_frame & p.enabled
    i_cx, i_cy = where_all(xp, act, cx * u, i_cx), where_all(xp, act, -cy * u, i_cy)
    # no frame yet: nothing integrated, the outputs of the last step kept
    integral, eps = where_all(xp, has_frame, summed, integral), where_all(xp, has_frame, e, eps)
    return has_frame, nx, ny, integral, i_cx, i_cy, eps, speed, e_rate


@dataclass(frozen=True)
class CrossCoupledParams:
    """Cross-coupled controller parameters: the PID on eps (defaults: ``docs/controllers.md``)."""

    Kp: float = pid_gain(DEFAULT_KP, "proportional", "eps")
    Ki: float = pid_gain(DEFAULT_KI, "integral", "eps")
    Kd: float = pid_gain(DEFAULT_KD, "derivative", "eps")
    enabled: bool = enabled_param()
    v_min: float = v_min_param("direction")

    def __post_init__(self) -> None:
        validate(self)


def cross_coupled_update(xp: Any, p: Any, x: Sequence[Any], u: Sequence[Any], h: float
                         ) -> tuple[Any, ...]:
    """The law of :class:`CrossCoupledContour`: :func:`cross_coupled_step` with no
    curvature over the state ``(has_frame, n.x, n.y, integral, i_c.x, i_c.y, eps, speed,
    rate)``."""
    has_frame, nx, ny, integral, i_cx, i_cy, eps, _, _ = x
    qrx, qry, vx, vy, qx, qy, vax, vay = u
    return cross_coupled_step(xp, p, h, has_frame, nx, ny, 0.0, integral, qrx, qry, vx, vy, qx,
                              qy, vax, vay, i_cx, i_cy, eps)


#: The state of the cross-coupled blocks before their held outputs.
CROSS_STATE = (Element("integral", "m.s", "the PID's sum of eps"),)
#: What their step computes for the faults: the reference speed, the rate of eps.
CROSS_PROBES = (SPEED, probe("rate", "m/s", "rate of eps at the frozen coefficients"))


class CrossCoupledContour(Block):
    """Koren's cross-coupled contour controller (ref. [4]), a sampled controller.

    Ports: inputs ``q_ref.*``, ``v_ref.*``, ``q.*``, ``v.*``; outputs ``i_c.*`` and
    ``eps``, the contour error estimate :math:`-C_x e_x + C_y e_y = -e_n`, positive to the
    left of the direction of travel (module docstring).
    """

    PARAMS = CrossCoupledParams
    INPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position"),
        *xy("v_ref", "m/s", "reference velocity"),
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i_c", "A", "cross-coupled correction current u (Cx, -Cy)"),
        Port("eps", "m", "contour error estimate -Cx e_x + Cy e_y (= -e_n of Eq. 24: positive "
             "left of travel)"),
    )
    STATE = State((*frame_state()[:2], *CROSS_STATE, *held_outputs(OUTPUTS), *CROSS_PROBES),
                  outputs=("i_c", "eps"), faults=frame_faults(INPUTS, "eps", "rate"))
    update = staticmethod(cross_coupled_update)
