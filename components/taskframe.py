"""Task-frame contour controller after the paper's refs. [9] and [10] (Chiu and Tomizuka).

The tracking errors are rotated into the path's normal/tangent frame, the frame of Eq. 15
(first row of J the unit normal :math:`n` right of travel, second the tangent :math:`t`),
exactly as Eqs. 24-25 do:

.. math::

    \\begin{bmatrix} e_n \\\\ e_t \\end{bmatrix} = \\mathbf J\\, (q - q_{ref}), \\qquad
    \\begin{bmatrix} \\dot e_n \\\\ \\dot e_t \\end{bmatrix} = \\mathbf J\\, (\\dot q - \\dot q_{ref}),

and each direction gets its own law, a PID (a PD with ``Ki_* = 0``), so the contour
(normal) and the feed (tangential) dynamics are assigned separately, the point of [9]
and [10]:

.. math::

    u_n = K_{p,n} e_n + K_{i,n} I_n + K_{d,n} \\dot e_n, \\qquad
    u_t = K_{p,t} e_t + K_{i,t} I_t + K_{d,t} \\dot e_t \\qquad
    (I_k = I_{k-1} + h\\, e_k, \\text{ backward Euler}),

    i_c = \\mathbf J^T \\begin{bmatrix} -u_n + K_{ff}\\, a_n \\\\ -u_t \\end{bmatrix},
    \\qquad a_n = n \\cdot \\ddot q_{ref} = -\\|v\\|^2 \\kappa,

with :math:`\\kappa` the signed curvature (positive turning left), so :math:`a_n` is the
path's normal (centripetal) acceleration :math:`v^2\\kappa` towards the centre of
curvature, written along :math:`n`.  :math:`K_{ff}` [A.s2/m] is the curvature
feed-forward of [10]: the current that gives the normal acceleration the path needs.
Its default is **0** in this loop because the acceleration controller already feeds the
whole reference acceleration forward (Eq. 23, :math:`M_n/K_{tn}\\, \\ddot q_{ref}`, of which
:math:`a_n` is the normal part): a non-zero value adds to it, which is right only for an
axis controller without acceleration feed-forward (``docs/controllers.md``).

Signs: :math:`e_n`, :math:`e_t` are the paper's (Eq. 24: :math:`e_n > 0` right of travel,
outside a counter-clockwise contour; :math:`e_t > 0` ahead of the reference); every
gain acts as negative feedback on them.  With equal gains in both directions and
:math:`K_{ff} = 0`, :math:`J^T \\mathrm{diag}(u) J` is the same PID on each axis (the
frame drops out, as for the sliding-mode block with Table 1).

Defaults (``docs/controllers.md``): both directions the PD of Table 1's loop
(:math:`K_p = k C = 7000` A/m, :math:`K_d = k = 10` A.s/m, :math:`K_i = 0`), so with its
defaults the block *is* the paper's controller with Table 1 (Eqs. 24-28 at equal gains: the
same per-axis PD, a test checks it on the circle); it differs once the gains of the two
directions differ.  No anti-windup (the reason is the cross-coupled block's:
:mod:`components.crosscoupled`).  Below ``v_min`` the last frame is
held; before any frame the outputs are zero and nothing is integrated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from components.arrays import SCALAR
from components.contour import enabled_param, frame_array_state, frame_errors, v_min_param
from components.crosscoupled import (
    DEFAULT_KD,
    DEFAULT_KI,
    DEFAULT_KP,
    path_frame,
    pid_gain,
    pid_step,
    where_all,
)
from components.parameters import SignalError, check_step, param, validate
from components.ports import Port, xy


def task_frame_step(xp: Any, p: Any, h: Any, has_frame: Any, nx: Any, ny: Any, integral_n: Any,
                    integral_t: Any, qrx: Any, qry: Any, vx: Any, vy: Any, ax: Any, ay: Any,
                    qx: Any, qy: Any, vax: Any, vay: Any, i_cx: Any, i_cy: Any, e_n: Any,
                    e_t: Any) -> tuple[Any, ...]:
    """One sample of the task-frame law in the array namespace ``xp``.

    ``p`` holds the :class:`TaskFrameParams` fields (or arrays of them); ``has_frame, nx,
    ny`` the frame held so far, ``integral_*`` the PID sums [m.s], ``i_c*, e_*`` the
    outputs of the last step, kept while there is no frame.  Returns ``(has_frame, nx,
    ny, integral_n, integral_t, i_cx, i_cy, e_n, e_t, speed, rates)``; the caller checks
    ``speed`` and ``rates`` (the sum of the error rates and the feed-forward) for NaN.
    """
    _, has_frame, nx, ny, speed = path_frame(xp, p.v_min, has_frame, nx, ny, vx, vy)
    ex = qx - qrx  # Eq. 19
    ey = qy - qry
    evx = vax - vx  # Eq. 20
    evy = vay - vy
    en, et = frame_errors(nx, ny, ex, ey)  # Eq. 24
    ev_n, ev_t = frame_errors(nx, ny, evx, evy)  # Eq. 25
    u_n, sum_n = pid_step(xp, p.Kp_n, p.Ki_n, p.Kd_n, integral_n, en, ev_n, h)
    u_t, sum_t = pid_step(xp, p.Kp_t, p.Ki_t, p.Kd_t, integral_t, et, ev_t, h)
    a_n = nx * ax + ny * ay  # the reference's normal acceleration, -v^2 kappa along n
    ic_n = p.Kff * a_n - u_n
    ic_t = -u_t
    act = has_frame & p.enabled
    i_cx = where_all(xp, act, nx * ic_n - ny * ic_t, i_cx)  # J^T
    i_cy = where_all(xp, act, ny * ic_n + nx * ic_t, i_cy)
    # no frame yet: nothing integrated, the outputs of the last step kept
    integral_n = where_all(xp, has_frame, sum_n, integral_n)
    integral_t = where_all(xp, has_frame, sum_t, integral_t)
    e_n, e_t = where_all(xp, has_frame, en, e_n), where_all(xp, has_frame, et, e_t)
    return (has_frame, nx, ny, integral_n, integral_t, i_cx, i_cy, e_n, e_t, speed,
            ev_n + ev_t + a_n)


@dataclass(frozen=True)
class TaskFrameParams:
    """Task-frame controller parameters (defaults: ``docs/controllers.md``)."""

    Kp_n: float = pid_gain(DEFAULT_KP, "proportional", "e_n (Eq. 24)")
    Ki_n: float = pid_gain(DEFAULT_KI, "integral", "e_n (Eq. 24)")
    Kd_n: float = pid_gain(DEFAULT_KD, "derivative", "e_n (Eq. 24)")
    Kp_t: float = pid_gain(DEFAULT_KP, "proportional", "e_t (Eq. 24)")
    Ki_t: float = pid_gain(DEFAULT_KI, "integral", "e_t (Eq. 24)")
    Kd_t: float = pid_gain(DEFAULT_KD, "derivative", "e_t (Eq. 24)")
    Kff: float = param(0.0, "A.s2/m", "curvature feed-forward: current per m/s2 of the "
                       "reference's normal acceleration v^2 kappa (0: the acceleration "
                       "controller feeds it, Eq. 23)")
    enabled: bool = enabled_param()
    v_min: float = v_min_param()

    def __post_init__(self) -> None:
        validate(self)


class TaskFrameContour:
    """Task-frame contour controller ([9], [10]), a sampled controller.

    Ports: inputs ``q_ref.*``, ``v_ref.*``, ``a_ref.*`` (the feed-forward), ``q.*``, ``v.*``;
    outputs ``i_c.*``, ``e_n``, ``e_t`` (Eq. 24, the paper's signs).
    """

    INPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position"),
        *xy("v_ref", "m/s", "reference velocity"),
        *xy("a_ref", "m/s2", "reference acceleration"),
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i_c", "A", "task-frame correction current J^T (Kff a_n - u_n, -u_t)"),
        Port("e_n", "m", "contour error estimate along the path normal, Eq. 24"),
        Port("e_t", "m", "tracking error estimate along the path tangent, Eq. 24"),
    )

    def __init__(self, params: TaskFrameParams | None = None) -> None:
        self.params = params if params is not None else TaskFrameParams()
        self.reset()

    def reset(self) -> None:
        """No frame yet, empty integrators, zero outputs."""
        self.frame: tuple[float, float] | None = None  # unit normal (nx, ny) of Eq. 15
        self.integral = (0.0, 0.0)  # (normal, tangential)
        self.i_c = (0.0, 0.0)
        self.e_n = self.e_t = 0.0

    def step(self, q_ref: tuple[float, float], v_ref: tuple[float, float],
             a_ref: tuple[float, float], q: tuple[float, float], v: tuple[float, float],
             h: float) -> tuple[float, float]:
        """Correction current ``(i_cx, i_cy)`` [A] for the inputs at t (held over ``h``)."""
        if not h > 0.0:
            check_step(h)
        frame = self.frame
        out = task_frame_step(
            SCALAR, self.params, h, frame is not None,
            *(frame if frame is not None else (0.0, 0.0)), *self.integral,
            q_ref[0], q_ref[1], v_ref[0], v_ref[1], a_ref[0], a_ref[1], q[0], q[1], v[0], v[1],
            self.i_c[0], self.i_c[1], self.e_n, self.e_t)
        has_frame, nx, ny, int_n, int_t, i_cx, i_cy, e_n, e_t, speed, rates = out
        if speed != speed:
            raise SignalError("input 'v_ref' is NaN")
        if has_frame:
            if e_n != e_n or e_t != e_t or rates != rates:
                raise SignalError("contour controller input is NaN (q, v, q_ref or a_ref)")
            self.frame = (nx, ny)
        self.integral = (int_n, int_t)
        self.i_c = (i_cx, i_cy)
        self.e_n, self.e_t = e_n, e_t
        return self.i_c

    def output_values(self) -> list[float]:
        """Outputs in :attr:`OUTPUTS` order."""
        return [self.i_c[0], self.i_c[1], self.e_n, self.e_t]

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Port view: inputs in :attr:`INPUTS` order, outputs held over the step."""
        self.step((u[0], u[1]), (u[2], u[3]), (u[4], u[5]), (u[6], u[7]), (u[8], u[9]), h)
        return self.output_values()

    # the array protocol (components.arrays): N controllers, :func:`task_frame_step`

    @staticmethod
    def array_state(xp: Any, blocks: Any, h: float) -> Any:
        """The state of N controllers (``blocks``, scalar, reset): the stacked
        :class:`TaskFrameParams`, the frame held, the two integrators and the outputs."""
        n = len(blocks)
        return frame_array_state(xp, blocks, TaskFrameParams, len(TaskFrameContour.OUTPUTS),
                                 integral=[xp.zeros(n), xp.zeros(n)])

    @staticmethod
    def array_outputs(xp: Any, state: Any) -> list[Any]:
        return list(state["y"])

    @staticmethod
    def array_step(xp: Any, state: Any, u: Any, h: float) -> tuple[list[Any], list[Any]]:
        has_frame, nx, ny, int_n, int_t, i_cx, i_cy, e_n, e_t, speed, rates = task_frame_step(
            xp, state["p"], h, *state["frame"], *state["integral"], *u, *state["y"])
        state["frame"], state["integral"] = [has_frame, nx, ny], [int_n, int_t]
        state["y"] = [i_cx, i_cy, e_n, e_t]
        faults = [(xp.isnan(speed), lambda r: "input 'v_ref' is NaN"),
                  (has_frame & xp.isnan(e_n + e_t + rates),
                   lambda r: "contour controller input is NaN (q, v, q_ref or a_ref)")]
        return list(state["y"]), faults
