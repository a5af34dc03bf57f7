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

from dataclasses import dataclass
from typing import Any

from components.arrays import SCALAR
from components.contour import enabled_param, frame_array_state, v_min_param
from components.parameters import SignalError, check_step, param, validate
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


def where_all(xp: Any, condition: Any, a: Any, b: Any) -> Any:
    """``a`` where ``condition``, else ``b``; ``a`` itself where every run takes it."""
    return a if xp.all(condition) else xp.where(condition, a, b)


def path_frame(xp: Any, v_min: Any, has_frame: Any, nx: Any, ny: Any, vx: Any,
               vy: Any) -> tuple[Any, Any, Any, Any, Any]:
    """Eq. 15's unit normal :math:`(n_x, n_y) = (\\dot q_y^{ref}, -\\dot q_x^{ref}) / \\|v\\|`.

    Renewed where the reference speed (Eq. 7) is at least ``v_min``, else the frame held
    so far is kept.  Returns ``(fresh, has_frame, nx, ny, speed)``.
    """
    speed = xp.hypot(vx, vy)  # Eq. 7
    fresh = speed >= v_min
    safe = where_all(xp, fresh, speed, 1.0)
    nx, ny = where_all(xp, fresh, vy / safe, nx), where_all(xp, fresh, -vx / safe, ny)  # Eq. 15
    return fresh, has_frame | fresh, nx, ny, speed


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
    nx, ny`` the frame held so far (:func:`path_frame`), ``kappa`` the signed path
    curvature [1/m] (positive turning left; 0 for Koren's CCC), ``integral`` the PID's
    sum [m.s], ``i_c*, eps`` the outputs of the last step, kept while there is no frame.
    The coefficients, with the project's errors :math:`e = q - q_{ref}`, are

    .. math::

        C_x = \\sin\\theta + \\kappa e_x / 2, \\qquad C_y = \\cos\\theta - \\kappa e_y / 2

    (:math:`\\sin\\theta = n_x`, :math:`\\cos\\theta = -n_y`).  Returns ``(has_frame, nx,
    ny, integral, i_cx, i_cy, eps, speed, eps_rate)``; the caller checks ``speed`` and
    ``eps + eps_rate`` for NaN.
    """
    _, has_frame, nx, ny, speed = path_frame(xp, p.v_min, has_frame, nx, ny, vx, vy)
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


class CrossCoupledContour:
    """Koren's cross-coupled contour controller (ref. [4]), a sampled controller.

    Ports: inputs ``q_ref.*``, ``v_ref.*``, ``q.*``, ``v.*``; outputs ``i_c.*`` and
    ``eps``, the contour error estimate :math:`-C_x e_x + C_y e_y = -e_n`, positive to the
    left of the direction of travel (module docstring).
    """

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
    #: The inputs a NaN error names (besides ``v_ref``, named alone).
    NAN_INPUTS = "q, v or q_ref"

    def __init__(self, params: CrossCoupledParams | None = None) -> None:
        self.params = params if params is not None else CrossCoupledParams()
        self.reset()

    def reset(self) -> None:
        """No frame yet, an empty integrator, zero outputs."""
        self.frame: tuple[float, float] | None = None  # unit normal (nx, ny) of Eq. 15
        self.integral = 0.0
        self.i_c = (0.0, 0.0)
        self.eps = 0.0

    def _frame_state(self, h: float) -> tuple[bool, float, float]:
        """``(has_frame, nx, ny)`` for the step functions; refuses a bad step ``h`` first."""
        if not h > 0.0:
            check_step(h)
        frame = self.frame
        return (True, *frame) if frame is not None else (False, 0.0, 0.0)

    def _store(self, out: tuple[Any, ...]) -> None:
        """Check the NaN flags of :func:`cross_coupled_step`'s result, then keep it."""
        has_frame, nx, ny, integral, i_cx, i_cy, eps, speed, rate = out
        if speed != speed:
            raise SignalError("input 'v_ref' is NaN")
        if has_frame:
            if eps != eps or rate != rate:
                raise SignalError(f"contour controller input is NaN ({self.NAN_INPUTS})")
            self.frame = (nx, ny)
        self.integral = integral
        self.i_c = (i_cx, i_cy)
        self.eps = eps

    def step(self, q_ref: tuple[float, float], v_ref: tuple[float, float],
             q: tuple[float, float], v: tuple[float, float], h: float) -> tuple[float, float]:
        """Correction current ``(i_cx, i_cy)`` [A] for the inputs at t (held over ``h``)."""
        self._store(cross_coupled_step(
            SCALAR, self.params, h, *self._frame_state(h), 0.0, self.integral,
            q_ref[0], q_ref[1], v_ref[0], v_ref[1], q[0], q[1], v[0], v[1],
            self.i_c[0], self.i_c[1], self.eps))
        return self.i_c

    def output_values(self) -> list[float]:
        """Outputs in :attr:`OUTPUTS` order."""
        return [self.i_c[0], self.i_c[1], self.eps]

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Port view: inputs in :attr:`INPUTS` order, outputs held over the step."""
        self.step((u[0], u[1]), (u[2], u[3]), (u[4], u[5]), (u[6], u[7]), h)
        return self.output_values()

    # the array protocol (components.arrays): N controllers, :func:`cross_coupled_step`

    @classmethod
    def array_state(cls, xp: Any, blocks: Any, h: float) -> Any:
        """The state of N controllers (``blocks``, scalar, reset): the stacked
        :class:`CrossCoupledParams`, the frame held, the curvature, the integrator and the
        outputs."""
        n = len(blocks)
        return frame_array_state(xp, blocks, CrossCoupledParams, len(cls.OUTPUTS),
                                 kappa=xp.zeros(n), integral=xp.zeros(n))

    @staticmethod
    def array_outputs(xp: Any, state: Any) -> list[Any]:
        return list(state["y"])

    @classmethod
    def array_step(cls, xp: Any, state: Any, u: Any, h: float) -> tuple[list[Any], list[Any]]:
        has_frame, nx, ny, integral, i_cx, i_cy, eps, speed, rate = cross_coupled_step(
            xp, state["p"], h, *state["frame"], state["kappa"], state["integral"], *u,
            *state["y"][:3])
        state["frame"], state["integral"] = [has_frame, nx, ny], integral
        state["y"] = [i_cx, i_cy, eps]
        return list(state["y"]), cls._array_faults(xp, has_frame, speed, eps + rate)

    @classmethod
    def _array_faults(cls, xp: Any, has_frame: Any, speed: Any, checked: Any) -> list[Any]:
        """The scalar block's NaN refusals as ``(mask, message)`` (see :meth:`_store`)."""
        return [(xp.isnan(speed), lambda r: "input 'v_ref' is NaN"),
                (has_frame & xp.isnan(checked),
                 lambda r: f"contour controller input is NaN ({cls.NAN_INPUTS})")]
