"""Contour transform (Eq. 15) and sliding-mode contour controller (Eqs. 24-28).

The Jacobian of Eq. 15 is built from the reference velocity alone:

.. math::

    \\mathbf J = \\frac{1}{\\|v\\|}
    \\begin{bmatrix} \\dot q_y^{ref} & -\\dot q_x^{ref} \\\\
                     \\dot q_x^{ref} & \\dot q_y^{ref} \\end{bmatrix},
    \\qquad \\|v\\| = \\sqrt{(\\dot q_x^{ref})^2 + (\\dot q_y^{ref})^2} \\quad \\text{(Eq. 7)}

Its first row is the unit normal to the path (pointing to the right of the direction of
travel: outward on a counter-clockwise contour), its second row the unit tangent; J is a
rotation, so :math:`\\mathbf J^{-1} = \\mathbf J^T`.  The tracking errors are mapped into
this frame (Eqs. 24-25), a sliding surface is formed (Eq. 26), the control is
:math:`-\\mathrm{diag}(k_1, k_2)\\, |s|^\\alpha \\mathrm{sgn}(s)` (Eq. 27, and
:math:`[k_1\\; k_2]` acts as a diagonal gain) and mapped back to the axes with
:math:`\\mathbf J^T` (Eq. 28).

Two readings of Eq. 27 are parameters (``docs/paper-notes.md``):

- ``alpha``: the printed law is :math:`|s|\\mathrm{sgn}(s)`, which is :math:`s` itself;
  ``alpha = 1`` (default) reads it literally (a linear law), ``alpha < 1`` as the
  power-rate reaching law :math:`|s|^\\alpha \\mathrm{sgn}(s)` whose exponent may have been
  lost in typesetting;
- ``length_unit``: Table 1 gives k1, k2 without a length unit.  The sliding variable is
  expressed in ``length_unit``/s before the reaching law (``1`` m: SI, the default;
  ``0.001``: k1, k2 in A per mm/s, 1000 times the SI gain at ``alpha = 1``).  C11 and
  C22 are 1/s in every unit.

Eq. 15 is undefined where the reference speed vanishes (start and end of a motion).
Below ``v_min`` the controller *holds the last valid frame*; before any valid frame
exists (the stage has not started) it has no frame and outputs zero current and zero
errors.  Holding is continuous in time, needs no knowledge of the path, and is what the
frame converges to as the speed goes to zero along a smooth path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

from components.arrays import SCALAR, stack
from components.parameters import SignalError, check_step, param, validate
from components.ports import Port, xy


def jacobian(v_ref_x: float, v_ref_y: float) -> tuple[float, float, float, float]:
    """Entries ``(J11, J12, J21, J22)`` of Eq. 15 for a reference velocity [m/s].

    Raises
    ------
    ValueError
        If the reference speed is zero (Eq. 15 is undefined there).
    """
    speed = math.hypot(v_ref_x, v_ref_y)  # Eq. 7
    if not speed > 0.0:
        raise ValueError(
            f"Eq. 15 is undefined for a zero reference velocity ({v_ref_x!r}, {v_ref_y!r})"
        )
    nx, ny = unit_normal(v_ref_x, v_ref_y, speed)
    return nx, ny, -ny, nx


def enabled_param() -> Any:
    """The ``enabled`` field of every contour block: false keeps the block in the loop with
    its current off, its estimates recorded (``--no-contour``)."""
    return param(True, "1", "apply the contour current (false: estimate only)")


def frame_array_state(xp: Any, blocks: Any, params_type: type, n_outputs: int,
                      **own: Any) -> dict[str, Any]:
    """The array state (:mod:`components.arrays`) every contour block starts from: the
    stacked parameters of N blocks (``"p"``, the fields of ``params_type``), the frame held
    (``"frame"``: none yet, the directions zero), the block's ``own`` state (an integrator)
    and the outputs of the last step (``"y"``, zero)."""
    n = len(blocks)
    p = stack(xp, [b.params for b in blocks], [f.name for f in fields(params_type)])
    return {"p": p, "frame": [xp.zeros(n) > 0.0, xp.zeros(n), xp.zeros(n)], **own,
            "y": [xp.zeros(n) for _ in range(n_outputs)]}


def v_min_param(held: str = "frame") -> Any:
    """The ``v_min`` field of every contour block that holds its frame (or ``held``) below a
    reference speed, where Eq. 15 is undefined."""
    return param(1.0e-5, "m/s", f"reference speed below which the last {held} is held",
                 positive=True)


def unit_normal(v_ref_x: Any, v_ref_y: Any, speed: Any) -> tuple[Any, Any]:
    """First row of Eq. 15 (the second is its rotation): the unit normal right of travel.

    Floats or arrays; ``speed`` is :math:`\\|v\\|` (Eq. 7), nonzero.
    """
    return v_ref_y / speed, -v_ref_x / speed


def frame_errors(nx: Any, ny: Any, e_x: Any, e_y: Any) -> tuple[Any, Any]:
    """Eq. 24: the axis errors ``(e_x, e_y)`` in the path frame of normal ``(nx, ny)``.

    .. math:: [e_n\\; e_t]^T = \\mathbf J\\, [e_x\\; e_y]^T, \\quad
              \\mathbf J = \\begin{bmatrix} n_x & n_y \\\\ -n_y & n_x \\end{bmatrix}
    """
    return nx * e_x + ny * e_y, -ny * e_x + nx * e_y


def _reaching(xp: Any, s: Any, alpha: Any, unit: Any) -> Any:
    """The reaching law of Eq. 27, :math:`|s|^\\alpha \\mathrm{sgn}(s)`, of s [m/s] in ``unit``/s.

    Where ``alpha = 1`` and ``unit = 1`` it is the printed law, ``s`` itself:
    :func:`contour_step` calls it only when some run's law is not.
    """
    scaled, powered = unit != 1.0, alpha != 1.0
    if xp.any(scaled):
        s = xp.where(scaled, s / unit, s)
    if xp.any(powered):
        s = xp.where(powered, xp.copysign(xp.abs(s) ** alpha, s), s)
    return s


def contour_step(xp: Any, p: Any, has_frame: Any, nx: Any, ny: Any, qrx: Any, qry: Any,
                 vx: Any, vy: Any, qx: Any, qy: Any, vax: Any, vay: Any, i_cx: Any, i_cy: Any,
                 e_n: Any, e_t: Any, s_n: Any, s_t: Any) -> tuple[Any, ...]:
    """Eqs. 15 and 24-28 in the array namespace ``xp`` (floats, or arrays of N runs).

    ``p`` holds the :class:`ContourParams` fields (or arrays of them); ``has_frame, nx,
    ny`` the frame held so far (Eq. 15's unit normal), ``i_c*, e_*, s_*`` the outputs of
    the last step, kept while there is no frame.  The frame is renewed where the
    reference speed is at least ``v_min``.  Returns ``(has_frame, nx, ny, i_cx, i_cy,
    e_n, e_t, s_n, s_t, speed)``; the caller checks ``speed`` and ``s_*`` for NaN.
    """
    speed = xp.hypot(vx, vy)  # Eq. 7
    fresh = speed >= p.v_min
    if xp.all(fresh):
        nx, ny = vy / speed, -vx / speed  # Eq. 15
    else:
        safe = xp.where(fresh, speed, 1.0)
        nx, ny = xp.where(fresh, vy / safe, nx), xp.where(fresh, -vx / safe, ny)
    has_frame = has_frame | fresh
    ex = qx - qrx  # Eq. 19
    ey = qy - qry
    evx = vax - vx  # Eq. 20
    evy = vay - vy
    en = nx * ex + ny * ey  # Eq. 24, J = [[nx, ny], [-ny, nx]]
    et = -ny * ex + nx * ey
    ev_n = nx * evx + ny * evy  # Eq. 25
    ev_t = -ny * evx + nx * evy
    sn = p.C11 * en + ev_n  # Eq. 26
    st = p.C22 * et + ev_t
    if xp.all((p.alpha == 1.0) & (p.length_unit == 1.0)):  # Eq. 27 as printed: s itself
        ic_n, ic_t = -p.k1 * sn, -p.k2 * st
    else:
        ic_n = -p.k1 * _reaching(xp, sn, p.alpha, p.length_unit)  # Eq. 27
        ic_t = -p.k2 * _reaching(xp, st, p.alpha, p.length_unit)
    act = has_frame & p.enabled
    if xp.all(act):
        i_cx, i_cy = nx * ic_n - ny * ic_t, ny * ic_n + nx * ic_t  # Eq. 28, J^T
    else:
        i_cx = xp.where(act, nx * ic_n - ny * ic_t, i_cx)
        i_cy = xp.where(act, ny * ic_n + nx * ic_t, i_cy)
    if not xp.all(has_frame):  # no frame yet: the outputs of the last step are kept
        en, et = xp.where(has_frame, en, e_n), xp.where(has_frame, et, e_t)
        sn, st = xp.where(has_frame, sn, s_n), xp.where(has_frame, st, s_t)
    return has_frame, nx, ny, i_cx, i_cy, en, et, sn, st, speed


@dataclass(frozen=True)
class ContourParams:
    """Sliding-mode contour controller parameters (Table 1)."""

    C11: float = param(700.0, "1/s", "sliding surface gain, normal direction (Eq. 26)",
                       nonnegative=True)
    C22: float = param(700.0, "1/s", "sliding surface gain, tangential direction (Eq. 26)",
                       nonnegative=True)
    k1: float = param(10.0, "A.s/m", "control gain, normal direction (Eq. 27)", nonnegative=True)
    k2: float = param(10.0, "A.s/m", "control gain, tangential direction (Eq. 27)",
                      nonnegative=True)
    alpha: float = param(1.0, "1", "exponent of the reaching law |s|^alpha sgn(s), Eq. 27 "
                         "(1: the printed law, linear)", positive=True)
    length_unit: float = param(1.0, "m", "length unit of s in Eq. 27, so k1, k2 are in A per "
                               "(length_unit/s)^alpha (1: SI, 0.001: A per mm/s)",
                               positive=True)
    enabled: bool = enabled_param()
    v_min: float = v_min_param()

    def __post_init__(self) -> None:
        validate(self)


class SlidingModeContour:
    """Sliding-mode contour controller, Eqs. 24-28, a sampled controller.

    With ``enabled = False`` it still estimates the contour errors (Eq. 24) and the
    sliding variables (Eq. 26) but outputs zero current, so runs with and without the
    contour controller record the same estimate.

    Ports (DESIGN.md): inputs ``q_ref.*``, ``v_ref.*``, ``q.*``, ``v.*``; outputs
    ``i_c.*`` (Eq. 28), ``e_n``, ``e_t`` (Eq. 24), ``s_n``, ``s_t`` (Eq. 26).
    """

    INPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position"),
        *xy("v_ref", "m/s", "reference velocity"),
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i_c", "A", "contour correction current, Eq. 28"),
        Port("e_n", "m", "contour error estimate along the path normal, Eq. 24"),
        Port("e_t", "m", "tracking error estimate along the path tangent, Eq. 24"),
        Port("s_n", "m/s", "sliding variable, normal direction, Eq. 26"),
        Port("s_t", "m/s", "sliding variable, tangential direction, Eq. 26"),
    )

    def __init__(self, params: ContourParams | None = None) -> None:
        self.params = params if params is not None else ContourParams()
        self.reset()

    def reset(self) -> None:
        """No frame yet, zero outputs."""
        self.frame: tuple[float, float] | None = None  # unit normal (nx, ny)
        self.i_c = (0.0, 0.0)
        self.e_n = self.e_t = self.s_n = self.s_t = 0.0

    def step(
        self,
        q_ref: tuple[float, float],
        v_ref: tuple[float, float],
        q: tuple[float, float],
        v: tuple[float, float],
        h: float,
    ) -> tuple[float, float]:
        """Contour current ``(i_cx, i_cy)`` [A] for the inputs at t (held over ``h``)."""
        self.step_values((*q_ref, *v_ref, *q, *v), h)
        return self.i_c

    def output_values(self) -> list[float]:
        """Outputs in :attr:`OUTPUTS` order."""
        return [self.i_c[0], self.i_c[1], self.e_n, self.e_t, self.s_n, self.s_t]

    def step_values(self, u: Sequence[float], h: float) -> list[float]:
        """Port view: inputs in :attr:`INPUTS` order, outputs held over the step."""
        if not h > 0.0:
            check_step(h)
        frame = self.frame
        has_frame = frame is not None
        nx, ny = frame if has_frame else (0.0, 0.0)
        i_cx, i_cy = self.i_c
        has_frame, nx, ny, i_cx, i_cy, e_n, e_t, s_n, s_t, speed = contour_step(
            SCALAR, self.params, has_frame, nx, ny, u[0], u[1], u[2], u[3], u[4], u[5], u[6],
            u[7], i_cx, i_cy, self.e_n, self.e_t, self.s_n, self.s_t)
        if speed != speed:
            raise SignalError("input 'v_ref' is NaN")
        if has_frame:
            self.frame = (nx, ny)
            if s_n != s_n or s_t != s_t:
                raise SignalError("contour controller input is NaN (q, v or q_ref)")
        self.i_c = (i_cx, i_cy)
        self.e_n, self.e_t, self.s_n, self.s_t = e_n, e_t, s_n, s_t
        return self.output_values()

    # the array protocol (components.arrays): N controllers, :func:`contour_step`

    @staticmethod
    def array_state(xp: Any, blocks: Any, h: float) -> Any:
        """The state of N controllers (``blocks``, scalar, reset): the stacked
        :class:`ContourParams`, the frame held and the outputs of the last step."""
        return frame_array_state(xp, blocks, ContourParams, len(SlidingModeContour.OUTPUTS))

    @staticmethod
    def array_outputs(xp: Any, state: Any) -> list[Any]:
        return list(state["y"])

    @staticmethod
    def array_step(xp: Any, state: Any, u: Any, h: float) -> tuple[list[Any], list[Any]]:
        *frame, i_cx, i_cy, e_n, e_t, s_n, s_t, speed = contour_step(
            xp, state["p"], *state["frame"], *u, *state["y"])
        has_frame = frame[0]
        state["frame"], state["y"] = frame, [i_cx, i_cy, e_n, e_t, s_n, s_t]
        faults = [(xp.isnan(speed), lambda r: "input 'v_ref' is NaN"),
                  (has_frame & (xp.isnan(s_n) | xp.isnan(s_t)),
                   lambda r: "contour controller input is NaN (q, v or q_ref)")]
        return list(state["y"]), faults
