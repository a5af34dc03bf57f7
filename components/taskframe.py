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

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from components.arrays import where_all
from components.block import Block, Element, State
from components.contour import (
    SPEED,
    enabled_param,
    frame_errors,
    frame_faults,
    frame_state,
    frame_to_axes,
    held_outputs,
    hold_frame,
    probe,
    v_min_param,
)
from components.crosscoupled import DEFAULT_KD, DEFAULT_KI, DEFAULT_KP, pid_gain, pid_step
from components.parameters import param, validate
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
    _, has_frame, nx, ny, speed = hold_frame(xp, p.v_min, has_frame, nx, ny, vx, vy)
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
    jx, jy = frame_to_axes(nx, ny, ic_n, ic_t)  # J^T
    i_cx, i_cy = where_all(xp, act, jx, i_cx), where_all(xp, act, jy, i_cy)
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


def task_frame_update(xp: Any, p: Any, x: Sequence[Any], u: Sequence[Any], h: float
                      ) -> tuple[Any, ...]:
    """The law of :class:`TaskFrameContour`: :func:`task_frame_step` over the state
    ``(has_frame, n.x, n.y, integral_n, integral_t, i_c.x, i_c.y, e_n, e_t, speed, rates)``."""
    return task_frame_step(xp, p, h, *x[:5], *u, *x[5:9])


class TaskFrameContour(Block):
    """Task-frame contour controller ([9], [10]), a sampled controller.

    Ports: inputs ``q_ref.*``, ``v_ref.*``, ``a_ref.*`` (the feed-forward), ``q.*``, ``v.*``;
    outputs ``i_c.*``, ``e_n``, ``e_t`` (Eq. 24, the paper's signs).
    """

    PARAMS = TaskFrameParams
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
    STATE = State((*frame_state()[:2],
                   Element("integral_n", "m.s", "the normal PID's sum of e_n"),
                   Element("integral_t", "m.s", "the tangential PID's sum of e_t"),
                   *held_outputs(OUTPUTS), SPEED,
                   probe("rates", "m/s", "the error rates and the normal acceleration, summed")),
                  outputs=("i_c", "e_n", "e_t"), faults=frame_faults(INPUTS, "e_n", "e_t", "rates"))
    update = staticmethod(task_frame_update)
